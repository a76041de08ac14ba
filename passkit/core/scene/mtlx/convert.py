"""One ``.mtlx`` document -> an anonymous USD layer laid out as ``usdMtlx`` lays it out.

This module imports MaterialX; :mod:`passkit.core.scene.mtlx.compose` imports it only for
a stage whose layers name a ``.mtlx``.

Layout (the prim paths ``usdMtlx``'s file-format plugin gives, so an arc such as
``@./Knight_mat.mtlx@</MaterialX/Materials>`` composes the same):

* ``/MaterialX`` and ``/MaterialX/Materials`` (typeless prims);
* ``/MaterialX/Materials/<material>``: a ``UsdShade.Material`` per
  ``surfacematerial`` node, whose ``outputs:mtlx:surface`` connects to
  ``<material>/<nodedef>`` (the shader, named after its nodedef as usdMtlx
  names it, ``info:id`` = the nodedef name, e.g. ``ND_standard_surface_surfaceshader``);
* each ``nodegraph`` a shader reads: ``<material>/<nodegraph>``, a
  ``UsdShade.NodeGraph`` with one ``Shader`` per node (``info:id`` = the node's
  nodedef name) and the graph's outputs; nodes at document level that a shader
  reads through ``nodename`` go to the graph ``<material>/NodeGraphs``.
* Input values are authored on the shaders (usdMtlx authors them on the
  material interface and connects: the composed values are the same);
  ``filename`` inputs become absolute asset paths (the document's
  ``fileprefix`` applied, relative paths taken from the ``.mtlx``'s folder) and
  carry the input's active MaterialX colour space as ``colorSpace`` metadata.

Documents older than the library are upgraded on read (MaterialX's own
``upgradeVersion``). A document that does not parse raises :class:`MtlxError`
naming the file and line.
"""

from __future__ import annotations

import os
import re

import MaterialX as mx
from pxr import Sdf, Tf, Usd, UsdShade

_SDF_TYPES = {
    "float": Sdf.ValueTypeNames.Float,
    "integer": Sdf.ValueTypeNames.Int,
    "boolean": Sdf.ValueTypeNames.Bool,
    "string": Sdf.ValueTypeNames.String,
    "filename": Sdf.ValueTypeNames.Asset,
    "color3": Sdf.ValueTypeNames.Color3f,
    "color4": Sdf.ValueTypeNames.Color4f,
    "vector2": Sdf.ValueTypeNames.Float2,
    "vector3": Sdf.ValueTypeNames.Float3,
    "vector4": Sdf.ValueTypeNames.Float4,
    "matrix33": Sdf.ValueTypeNames.Matrix3d,
    "matrix44": Sdf.ValueTypeNames.Matrix4d,
    "integerarray": Sdf.ValueTypeNames.IntArray,
    "floatarray": Sdf.ValueTypeNames.FloatArray,
}

_LIBRARY = None


class MtlxError(Exception):
    """A ``.mtlx`` that cannot be read; the text names the file (and line when known)."""


def library() -> mx.Document:
    """MaterialX's standard data libraries (loaded once per process)."""
    global _LIBRARY
    if _LIBRARY is None:
        lib = mx.createDocument()
        mx.loadLibraries(mx.getDefaultDataLibraryFolders(), mx.getDefaultDataSearchPath(), lib)
        _LIBRARY = lib
    return _LIBRARY


def _line_of(path: str, text: str) -> str:
    """``path:line`` for MaterialX's "at character N" parse messages (the character is an offset into the file)."""
    m = re.search(r"at character (\d+)", text)
    if not m:
        return path
    try:
        with open(path, "rb") as f:
            head = f.read(int(m.group(1)))
    except OSError:
        return path
    line = head.count(b"\n") + 1
    return f"{path}:{line}"


def read_document(path: str) -> mx.Document:
    """Parse ``path`` with the standard libraries attached; :class:`MtlxError` when it cannot be read."""
    doc = mx.createDocument()
    try:
        mx.readFromXmlFile(doc, path)
    except mx.ExceptionParseError as err:
        detail = str(err).split("(", 1)[-1].rstrip(")") if "(" in str(err) else str(err)
        raise MtlxError(f"{_line_of(path, str(err))}: not a MaterialX document ({detail})") from None
    except mx.Exception as err:  # missing include, cycle, ...
        raise MtlxError(f"{path}: cannot read the MaterialX document ({err})") from None
    doc.setDataLibrary(library())
    return doc


def _name(element) -> str:
    """A MaterialX name as a USD prim name (MaterialX names are already identifiers; ':' is not)."""
    return Tf.MakeValidIdentifier(element.getName())


def _floats(text: str) -> list[float]:
    return [float(x) for x in re.split(r"[,\s]+", text.strip()) if x]


def _value(elem, mx_type: str, base_dir: str):
    """The USD value of a MaterialX input's value string (``None`` when it has none or cannot be read)."""
    text = elem.getValueString()
    if mx_type == "filename" and text and not os.path.isabs(text):
        # the fileprefix of the element and its ancestors (getResolvedValueString's rule; it costs ~5 ms a call
        # with the standard libraries attached)
        text = elem.getActiveFilePrefix() + text
    if text == "" and mx_type != "string":
        return None
    try:
        if mx_type == "float":
            return float(text)
        if mx_type == "integer":
            return int(float(text))
        if mx_type == "boolean":
            return text.strip().lower() == "true"
        if mx_type == "string":
            return text
        if mx_type == "filename":
            path = text if os.path.isabs(text) or "<" in text.split("/")[0] else os.path.normpath(os.path.join(base_dir, text))
            return Sdf.AssetPath(path)
        vals = _floats(text)
        if mx_type in ("color3", "color4", "vector2", "vector3", "vector4"):
            return tuple(vals)
        if mx_type == "matrix33" and len(vals) == 9:
            from pxr import Gf

            return Gf.Matrix3d(*vals)
        if mx_type == "matrix44" and len(vals) == 16:
            from pxr import Gf

            return Gf.Matrix4d(*vals)
        if mx_type.endswith("array"):
            return vals
    except ValueError:
        return None
    return None


class _Builder:
    """Writes one document's materials into a stage on an anonymous layer."""

    def __init__(self, doc: mx.Document, path: str, stage: Usd.Stage):
        self.doc = doc
        self.base_dir = os.path.dirname(os.path.abspath(path))
        self.stage = stage
        self.doc_colorspace = doc.getActiveColorSpace()

    def _input(self, connectable: UsdShade.ConnectableAPI, elem, mx_type: str | None = None) -> UsdShade.Input:
        mx_type = mx_type or elem.getType()
        sdf_type = _SDF_TYPES.get(mx_type, Sdf.ValueTypeNames.Token)
        usd_input = connectable.CreateInput(_name(elem), sdf_type)
        value = _value(elem, mx_type, self.base_dir) if elem.hasValueString() else None
        if value is not None:
            usd_input.Set(value)
        if mx_type == "filename":
            cs = elem.getActiveColorSpace()
            if cs:
                usd_input.GetAttr().SetColorSpace(cs)
        return usd_input

    @staticmethod
    def _output_type(node, output_name: str) -> str:
        nd = node.getNodeDef()
        if nd is not None and output_name:
            out = nd.getActiveOutput(output_name)
            if out is not None:
                return out.getType()
        return node.getType()

    def _node_shader(self, node, parent: Sdf.Path) -> UsdShade.Shader:
        """The Shader of a node inside a graph (created once)."""
        path = parent.AppendChild(_name(node))
        shader = UsdShade.Shader.Get(self.stage, path)
        if shader:
            return shader
        shader = UsdShade.Shader.Define(self.stage, path)
        nd = node.getNodeDef()
        shader.CreateIdAttr(nd.getName() if nd is not None else f"ND_{node.getCategory()}_{node.getType()}")
        return shader

    def _connect_graph_input(self, usd_input: UsdShade.Input, elem, graph, graph_path: Sdf.Path, graph_prim) -> None:
        """Connect ``usd_input`` to whatever ``elem`` (a node's input inside ``graph``) reads."""
        node_name = elem.getNodeName()
        interface = elem.getInterfaceName() if hasattr(elem, "getInterfaceName") else ""
        if node_name:
            upstream = graph.getNode(node_name)
            if upstream is None:
                return
            shader = self._build_node(upstream, graph, graph_path, graph_prim)
            out_name = elem.getOutputString() or "out"
            out = shader.GetOutput(out_name) or shader.CreateOutput(out_name, _SDF_TYPES.get(self._output_type(upstream, elem.getOutputString()), Sdf.ValueTypeNames.Token))
            usd_input.ConnectToSource(out)
        elif interface and graph_prim is not None:
            gin = graph_prim.GetInput(interface)
            if not gin:
                decl = graph.getInput(interface) if hasattr(graph, "getInput") else None
                gin = self._input(graph_prim.ConnectableAPI(), decl) if decl is not None else graph_prim.CreateInput(interface, usd_input.GetTypeName())
            usd_input.ConnectToSource(gin)

    def _build_node(self, node, graph, graph_path: Sdf.Path, graph_prim) -> UsdShade.Shader:
        path = graph_path.AppendChild(_name(node))
        existing = UsdShade.Shader.Get(self.stage, path)
        if existing:
            return existing
        shader = self._node_shader(node, graph_path)
        for elem in node.getInputs():
            usd_input = self._input(shader.ConnectableAPI(), elem)
            self._connect_graph_input(usd_input, elem, graph, graph_path, graph_prim)
        nd = node.getNodeDef()
        outs = nd.getActiveOutputs() if nd is not None else []
        for o in outs or []:
            if not shader.GetOutput(o.getName()):
                shader.CreateOutput(o.getName(), _SDF_TYPES.get(o.getType(), Sdf.ValueTypeNames.Token))
        if not outs:
            shader.CreateOutput("out", _SDF_TYPES.get(node.getType(), Sdf.ValueTypeNames.Token))
        return shader

    def _graph_output(self, graph, output_name: str, node_name: str, mat_path: Sdf.Path) -> UsdShade.Output | None:
        """The USD output a shader input connects to, for ``nodegraph=``/``output=`` or a document-level ``nodename=``."""
        if graph is not None:
            gpath = mat_path.AppendChild(_name(graph))
            gprim = UsdShade.NodeGraph.Define(self.stage, gpath)
            out = graph.getOutput(output_name) if output_name else (graph.getOutputs() or [None])[0]
            if out is None:
                return None
            usd_out = gprim.GetOutput(out.getName())
            if usd_out:
                return usd_out
            usd_out = gprim.CreateOutput(out.getName(), _SDF_TYPES.get(out.getType(), Sdf.ValueTypeNames.Token))
            upstream = graph.getNode(out.getNodeName()) if out.getNodeName() else None
            if upstream is not None:
                shader = self._build_node(upstream, graph, gpath, gprim)
                oname = out.getOutputString() or "out"
                src = shader.GetOutput(oname) or shader.CreateOutput(oname, usd_out.GetTypeName())
                usd_out.ConnectToSource(src)
            return usd_out
        node = self.doc.getNode(node_name)
        if node is None:
            return None
        gpath = mat_path.AppendChild("NodeGraphs")
        gprim = UsdShade.NodeGraph.Define(self.stage, gpath)
        shader = self._build_node(node, self.doc, gpath, None)
        oname = output_name or "out"
        return shader.GetOutput(oname) or shader.CreateOutput(oname, _SDF_TYPES.get(self._output_type(node, output_name), Sdf.ValueTypeNames.Token))

    def material(self, mat_node) -> None:
        mat_path = Sdf.Path("/MaterialX/Materials").AppendChild(_name(mat_node))
        material = UsdShade.Material.Define(self.stage, mat_path)
        for shader_node in mx.getShaderNodes(mat_node):
            nd = shader_node.getNodeDef()
            if nd is None:
                continue  # an unknown shader node: the material has no surface (the reader's fallback)
            shader = UsdShade.Shader.Define(self.stage, mat_path.AppendChild(_name(nd)))
            shader.CreateIdAttr(nd.getName())
            for elem in shader_node.getInputs():
                usd_input = self._input(shader.ConnectableAPI(), elem)
                graph_name = elem.getNodeGraphString()
                node_name = elem.getNodeName()
                if graph_name or node_name:
                    graph = self.doc.getNodeGraph(graph_name) if graph_name else None
                    out = self._graph_output(graph, elem.getOutputString(), node_name, mat_path)
                    if out is not None:
                        usd_input.ConnectToSource(out)
            kind = shader_node.getType()
            if kind == "surfaceshader":
                out = shader.CreateOutput("surface", Sdf.ValueTypeNames.Token)
                UsdShade.ConnectableAPI.ConnectToSource(material.CreateSurfaceOutput("mtlx"), out)
            elif kind == "displacementshader":
                out = shader.CreateOutput("displacement", Sdf.ValueTypeNames.Token)
                UsdShade.ConnectableAPI.ConnectToSource(material.CreateDisplacementOutput("mtlx"), out)
            elif kind == "volumeshader":
                out = shader.CreateOutput("volume", Sdf.ValueTypeNames.Token)
                UsdShade.ConnectableAPI.ConnectToSource(material.CreateVolumeOutput("mtlx"), out)


def to_layer(path: str) -> Sdf.Layer:
    """The anonymous layer of ``path``'s materials (never saved); :class:`MtlxError` when it cannot be read."""
    doc = read_document(path)
    layer = Sdf.Layer.CreateAnonymous(os.path.basename(path) + ".usda")
    stage = Usd.Stage.Open(layer)
    stage.DefinePrim("/MaterialX")
    stage.DefinePrim("/MaterialX/Materials")
    builder = _Builder(doc, path, stage)
    for mat_node in doc.getMaterialNodes():
        builder.material(mat_node)
    layer.defaultPrim = "MaterialX"
    return layer
