"""UsdShade materials -> :class:`~passkit.model.Material` (UsdPreviewSurface inputs and what Storm derives from them).

Reading rules (also in ``docs/attributes.md``):

* The material is the one ``UsdShade.MaterialBindingAPI.ComputeBoundMaterial``
  returns for the ``preview`` purpose (which falls back to all-purpose
  bindings). Its universal ``surface`` output must lead to a
  ``UsdPreviewSurface`` shader, or a MaterialX surface (``ND_standard_surface_surfaceshader``,
  ``open_pbr_surface``, ``gltf_pbr``, ``ND_UsdPreviewSurface_surfaceshader``: the ``mtlx``
  surface output first, :mod:`passkit.core.scene.mtlx.surface`, ``docs/materialx.md``); any other surface shader warns once per shader
  id and is treated as a material without a surface (display colour fallback).
* Each input is read from the source it is connected to (following material
  interface inputs), else its authored value, else the UsdPreviewSurface
  default. Every input the specification lets a texture drive
  (:data:`~passkit.model.TEXTURE_INPUTS`) may be connected to a
  ``UsdUVTexture`` (:mod:`passkit.textures`: decode, scale, bias; its
  ``wrapS``/``wrapT``; its ``st`` from a ``UsdPrimvarReader_float2`` through any
  chain of ``UsdTransform2d``), and ``diffuseColor``/``opacity`` to a
  ``UsdPrimvarReader_float3``/``_float``: a primvar of vertex, varying,
  faceVarying or uniform interpolation is drawn per vertex (interpolated per
  pixel); a constant one, or a missing one (the reader's ``fallback``), is a
  constant.
* A textured input's constant is the texture's mean (what a profile that cannot
  bind the texture draws, see ``docs/attributes.md``); a texture that cannot be
  read warns once naming the file and the material and the input takes the
  UsdUVTexture's ``fallback``.
* Metallic workflow (``useSpecularWorkflow = 0``, the default), as Storm derives it
  (:func:`passkit.preview.workflow`): ``spec = lerp(1, base, metallic)``,
  ``F0 = lerp(R^2 spec, spec, metallic)`` with ``R = (1 - ior) / (1 + ior)``,
  ``F90 = spec``, ``diffuse = base * (1 - metallic)``, per pixel when a texture or
  primvar varies either. Specular workflow: ``F0 = specularColor``, ``F90 = 1``.
* ``glossiness = glossiness_from_roughness(roughness)`` (per pixel with a
  roughness texture): the exponent of the Blinn-Phong model (``surface.model``).
* ``occlusion`` scales every lobe (the ambient only under the Blinn-Phong model);
  ``normal`` is a tangent-space normal (the texture's scale/bias must map it to
  [-1, 1], as the specification says; an 8-bit normal map with none warns).
* ``clearcoat`` and ``clearcoatRoughness`` (constants) are a second specular lobe
  of F0 = R^2; ``displacement`` is not drawn (one warning per material when
  authored away from its default).
* No material (or no usable surface): Storm's fallback surface, its simple
  lighting with usdrecord's default material (``UsdAppUtilsFrameRecorder``):
  ``primvars:displayColor`` and ``primvars:displayOpacity`` (constant, or per
  vertex as above), else Storm's grey 0.5, as the Lambert colour; a white
  Blinn-Phong specular of 0.1 with shininess 32; and a constant ambient of
  0.004 (the scene ambient 0.01 and the camera light's ambient 0.01, each times
  the default material's ambient 0.2), carried as emission; lit by Storm's simple lighting (Lambert without
  1 / pi + Blinn-Phong), whatever ``surface.model`` says.
"""

from __future__ import annotations

import logging
import math

import numpy as np
from pxr import Sdf, Usd, UsdGeom, UsdShade

from passkit.model import TEXTURE_INPUTS, WRAP_MODES, Material, TextureInput
from passkit.core.scene.mtlx import surface as mtlx_surface
from passkit.textures import TextureCache, load_texture, srgb_to_linear
from passkit import preview
from passkit.meshes import read_primvar
from passkit.surface_model import glossiness_from_roughness

from .shader_inputs import COLOR_INPUTS, PREVIEW_DEFAULTS, SurfaceInput, authored_value, value_source
from passkit.textures import sample

__all__ = ["MaterialReader", "load_texture", "srgb_to_linear"]

log = logging.getLogger("passkit")

#: Storm's fallback surface (``hdSt`` mesh shader's colour without displayColor, and usdrecord's
#: default material: ``GlfSimpleMaterial`` ambient 0.2, specular 0.1, shininess 32).
FALLBACK_GREY = 0.5
FALLBACK_SPECULAR = 0.1
FALLBACK_SHININESS = 32.0
#: usdrecord's scene ambient (0.01) plus its camera light's ambient (0.01), times the material's 0.2.
FALLBACK_AMBIENT = (0.01 + 0.01) * 0.2

_UNDRAWN = ("displacement",)
#: UsdUVTexture output -> channel index (rgb/rgba: the first three)
_OUTPUT_CHANNEL = {"r": 0, "g": 1, "b": 2, "a": 3}


def _finite(value, default: float) -> float:
    """A scalar input's value, or ``default`` when it is not a finite number."""
    try:
        v = _scalar(value)
    except (TypeError, ValueError):
        return default
    return v if math.isfinite(v) else default


def _vec3(v) -> np.ndarray:
    a = np.asarray(v, np.float32).reshape(-1)
    if a.size == 1:
        return np.repeat(a, 3)
    return a[:3].copy()


def _scalar(v) -> float:
    return float(np.asarray(v, np.float64).reshape(-1)[0])


def transform2d(rotation_deg: float, scale, translation) -> np.ndarray:
    """The (2, 3) affine of ``UsdTransform2d``: ``result = in * scale * rotate + translation``.

    ``rotate`` turns counter-clockwise by ``rotation_deg`` degrees, so with
    column vectors ``result = R(theta) @ diag(scale) @ in + translation``.
    """
    t = math.radians(float(rotation_deg))
    c, s = math.cos(t), math.sin(t)
    sx, sy = (float(x) for x in np.asarray(scale, np.float64).reshape(-1)[:2])
    tx, ty = (float(x) for x in np.asarray(translation, np.float64).reshape(-1)[:2])
    return np.array([[c * sx, -s * sy, tx], [s * sx, c * sy, ty]], np.float32)


def compose_affine(outer: np.ndarray, inner: np.ndarray) -> np.ndarray:
    """``outer(inner(st))`` of two (2, 3) affines."""
    return np.concatenate([outer[:, :2] @ inner[:, :2], outer[:, :2] @ inner[:, 2:] + outer[:, 2:]], axis=1).astype(np.float32)


def primvar_values(prim: Usd.Prim, name: str, time) -> tuple[np.ndarray, str] | None:
    """``(values (N, C) float32, interpolation)`` of a primvar with finite numbers, else ``None``
    (read as the mesh reader reads primvars: :func:`passkit.meshes.read_primvar`)."""
    attr = read_primvar(prim, name, time)
    if attr is None or not np.all(np.isfinite(attr.values)):
        return None
    return attr.values, attr.interpolation


def display_color(prim: Usd.Prim, time) -> np.ndarray | None:
    """The prim's ``primvars:displayColor`` when constant (its first value); ``None`` otherwise or unauthored."""
    found = primvar_values(prim, "displayColor", time)
    if found is None or found[1] != UsdGeom.Tokens.constant:
        return None
    return _vec3(found[0][0])


class MaterialReader:
    """Reads and caches the materials of one extraction; textures come from a session :class:`TextureCache`."""

    def __init__(self, time=Usd.TimeCode.Default(), warn_once=None, textures: TextureCache | None = None):
        self.time = time
        self.textures = textures if textures is not None else TextureCache()
        self._materials: dict = {}
        self._warned: set = set()
        self._warn_once = warn_once or self._default_warn_once

    def _default_warn_once(self, key, msg, *args):
        if key not in self._warned:
            self._warned.add(key)
            log.warning(msg, *args)

    # -- binding -----------------------------------------------------------

    @staticmethod
    def bound_material(prim: Usd.Prim) -> UsdShade.Material | None:
        mat, _rel = UsdShade.MaterialBindingAPI(prim).ComputeBoundMaterial(UsdShade.Tokens.preview)
        return mat if mat else None

    def for_prim(self, prim: Usd.Prim, geom_prim: Usd.Prim | None = None) -> Material:
        """The material bound to ``prim`` (a mesh or GeomSubset); ``geom_prim`` supplies primvars."""
        geom_prim = geom_prim or prim
        return self.read(self.bound_material(prim), geom_prim)

    # -- materials ---------------------------------------------------------

    def _primvar_input(self, geom_prim: Usd.Prim, name: str, fallback, scalar: bool, per_vertex: bool = True) -> SurfaceInput:
        """A primvar read per vertex (non-constant), as a constant (constant), or ``fallback`` (missing).

        Without ``per_vertex`` (inputs other than diffuseColor and opacity) a varying primvar
        is drawn as its mean, with one warning.
        """
        found = primvar_values(geom_prim, name, self.time) if name else None
        if found is None:
            value = fallback
        elif found[1] != UsdGeom.Tokens.constant and per_vertex:  # the constant: its mean, like a texture's
            mean = found[0].astype(np.float64).mean(axis=0)
            return SurfaceInput(_scalar(mean) if scalar else _vec3(mean), primvar=name, key=("primvar", name, tuple(np.round(mean, 6))))
        else:
            values = found[0]
            if found[1] != UsdGeom.Tokens.constant:
                self._warn_once(("pv-mean", str(geom_prim.GetPath()), name), "%s: primvar %s varies over the mesh; passkit draws it per vertex only for diffuseColor and opacity, here as its mean", geom_prim.GetPath(), name)
                values = values.mean(axis=0, keepdims=True)
            value = _scalar(values[0]) if scalar else _vec3(values[0])
        key = round(value, 6) if scalar else tuple(np.round(value, 6))
        return SurfaceInput(value, key=("constant", key))

    def fallback(self, geom_prim: Usd.Prim) -> Material:
        """Storm's fallback surface for ``geom_prim`` (module docstring): display colour, usdrecord's default material."""
        color = self._primvar_input(geom_prim, "displayColor", np.full(3, FALLBACK_GREY, np.float32), scalar=False)
        opacity = self._primvar_input(geom_prim, "displayOpacity", 1.0, scalar=True)
        key = ("<fallback>", color.key, opacity.key)
        if key not in self._materials:
            self._materials[key] = Material(
                path="",
                diffuse_color=np.asarray(color.value, np.float32),
                specular_color=np.full(3, FALLBACK_SPECULAR, np.float32),
                emissive_color=np.full(3, FALLBACK_AMBIENT, np.float32),
                roughness=0.5,
                glossiness=FALLBACK_SHININESS,
                model="simple",
                opacity=float(opacity.value),
                base_color=np.asarray(color.value, np.float32),
                primvars={k: v.primvar for k, v in (("diffuseColor", color), ("opacity", opacity)) if v.primvar},
            )
        return self._materials[key]

    def _surface_shader(self, material: UsdShade.Material) -> UsdShade.Shader | None:
        shader = material.ComputeSurfaceSource("mtlx")[0]  # the mtlx render context first, as Storm, else the universal one
        if not shader:
            return None
        shader_id = shader.GetShaderId()
        if shader_id != "UsdPreviewSurface" and not mtlx_surface.is_surface(shader_id):
            self._warn_once(
                ("shader", shader_id),
                "material %s: surface shader %s is not UsdPreviewSurface; using the display colour",
                material.GetPath(),
                shader_id,
            )
            return None
        return shader

    def read(self, material: UsdShade.Material | None, geom_prim: Usd.Prim) -> Material:
        if material is None:
            return self.fallback(geom_prim)
        shader = self._surface_shader(material)
        if shader is None:
            return self.fallback(geom_prim)
        t = self.time
        path = str(material.GetPath())
        if mtlx_surface.is_surface(shader.GetShaderId()):  # MaterialX ND_* surfaces: docs/materialx.md
            inputs, use_specular, threshold, coat = mtlx_surface.read_inputs(self, shader, geom_prim, path)
        else:
            coat = None
            inputs = {name: self._input(shader, name, geom_prim, path) for name in TEXTURE_INPUTS}
            use_specular = bool(int(authored_value(shader, "useSpecularWorkflow", t, 0) or 0))
            threshold = float(authored_value(shader, "opacityThreshold", t, 0.0) or 0.0)
        threshold = max(threshold, 0.0) if math.isfinite(threshold) else 0.0
        # every value the Material is made of: one object per distinct material, across time codes too
        scalars = (*(authored_value(shader, n, t, None) for n in ("ior", "clearcoat", "clearcoatRoughness")), coat)
        key = (path, use_specular, threshold, scalars, *(inputs[n].key for n in TEXTURE_INPUTS))
        if key in self._materials:
            return self._materials[key]

        for name in _UNDRAWN:
            src = value_source(shader, name, t)
            if src is not None and (src[0] == "output" or not np.isclose(_scalar(src[1]), PREVIEW_DEFAULTS[name])):
                self._warn_once(("undrawn", path, name), "material %s: %s is not drawn (passkit displaces no geometry)", path, name)
        base = _vec3(inputs["diffuseColor"].value)
        metallic = float(np.clip(inputs["metallic"].value, 0.0, 1.0))
        roughness = float(inputs["roughness"].value)
        ior = _finite(authored_value(shader, "ior", t, PREVIEW_DEFAULTS["ior"]), PREVIEW_DEFAULTS["ior"])
        if coat is not None:  # a MaterialX surface's coat (docs/materialx.md)
            clearcoat, coat_roughness = coat
        else:
            clearcoat = _finite(authored_value(shader, "clearcoat", t, 0.0), 0.0)
            coat_roughness = _finite(authored_value(shader, "clearcoatRoughness", t, PREVIEW_DEFAULTS["clearcoatRoughness"]), PREVIEW_DEFAULTS["clearcoatRoughness"])
        diffuse, specular, f90 = (np.asarray(x, np.float32).reshape(3) for x in preview.workflow(
            base, metallic=metallic, specular_color=_vec3(inputs["specularColor"].value) if use_specular else None, ior=ior))
        textures = {n: i.texture for n, i in inputs.items() if i.texture is not None}
        if not use_specular:
            textures.pop("specularColor", None)  # specularColor only counts in the specular workflow
        else:
            textures.pop("metallic", None)
        normal = textures.get("normal")
        if normal is not None and np.all(normal.texture.pixels >= 0) and shader.GetShaderId() in mtlx_surface.PREVIEW_IDS:
            self._warn_once(
                ("normal-range", path),
                "material %s: the normal map %s holds no negative values: UsdPreviewSurface expects a tangent-space normal in "
                "[-1, 1] (set the UsdUVTexture's scale (2, 2, 2, 1) and bias (-1, -1, -1, 0))",
                path,
                normal.texture.path,
            )
        mat = Material(
            path=path,
            diffuse_color=np.asarray(diffuse, np.float32),
            specular_color=np.asarray(specular, np.float32),
            emissive_color=_vec3(inputs["emissiveColor"].value),
            roughness=roughness,
            glossiness=glossiness_from_roughness(roughness),
            opacity=float(np.clip(inputs["opacity"].value, 0.0, 1.0)),
            base_color=base,
            metallic=metallic,
            use_specular_workflow=use_specular,
            opacity_threshold=threshold,
            occlusion=float(np.clip(inputs["occlusion"].value, 0.0, 1.0)),
            f90=f90,
            ior=ior,
            clearcoat=max(clearcoat, 0.0),
            clearcoat_roughness=coat_roughness,
            textures=textures,
            primvars={n: inputs[n].primvar for n in ("diffuseColor", "opacity") if inputs[n].primvar},
            st_primvar=self._st_primvar(textures, shader),
        )
        self._materials[key] = mat
        return mat

    def _st_primvar(self, textures: dict[str, TextureInput], shader: UsdShade.Shader) -> str:
        names = {tex.st_primvar for tex in textures.values()} - {None}
        if len(names) > 1:
            self._warn_once(
                ("st-sets", str(shader.GetPath())),
                "shader %s: textures read several texture-coordinate primvars (%s); passkit draws one set per mesh and uses %s",
                shader.GetPath(),
                ", ".join(sorted(names)),
                sorted(names)[0],
            )
        return sorted(names)[0] if names else "st"

    # -- inputs --------------------------------------------------------------

    def _input(self, shader: UsdShade.Shader, name: str, geom_prim: Usd.Prim, material: str) -> SurfaceInput:
        t = self.time
        scalar = name not in COLOR_INPUTS
        default = PREVIEW_DEFAULTS[name]
        default = float(default) if scalar else np.asarray(default, np.float32)
        src = value_source(shader, name, t)
        if src is None:
            return SurfaceInput(default, key=None)
        if src[0] == "value":
            value = _scalar(src[1]) if scalar else _vec3(src[1])
            if not np.isfinite(value).all():
                self._warn_once(("non-finite", material, name), "material %s: inputs:%s is not finite; the UsdPreviewSurface default is used", material, name)
                return SurfaceInput(default, key=None)
            return SurfaceInput(value, key=("value", value if scalar else tuple(value.tolist())))
        _kind, upstream, output = src
        up_id = upstream.GetShaderId() or ""
        if up_id == "UsdUVTexture":
            return self._texture_input(upstream, output, name, scalar, default, material)
        if up_id.startswith("UsdPrimvarReader"):
            varname = str(authored_value(upstream, "varname", t, "") or "")
            fb = authored_value(upstream, "fallback", t, None)
            fallback = default if fb is None else (_scalar(fb) if scalar else _vec3(fb))
            return self._primvar_input(geom_prim, varname, fallback, scalar, per_vertex=name in ("diffuseColor", "opacity"))
        self._warn_once(
            ("upstream", str(shader.GetPath()), name),
            "shader %s: %s is connected to %s (%s), which passkit does not evaluate; using the default",
            shader.GetPath(),
            name,
            upstream.GetPath(),
            up_id or "no shader id",
        )
        return SurfaceInput(default, key=None)

    def _texture_input(self, tex: UsdShade.Shader, output: str, name: str, scalar: bool, default, material: str) -> SurfaceInput:
        t = self.time
        fb = authored_value(tex, "fallback", t, None)
        fallback = default
        if fb is not None:  # the float4 fallback, through the connected output like a texel
            fb4 = np.asarray(fb, np.float32).reshape(-1)
            picked = fb4[["rgba".index(c) for c in _swizzle(output, len(fb4), scalar) or "r"]]
            fallback = float(picked[0]) if scalar else _vec3(picked)
        file_src = value_source(tex, "file", t)
        if file_src is None or file_src[0] != "value" or not isinstance(file_src[1], Sdf.AssetPath) or not file_src[1].path:
            return SurfaceInput(fallback, key=None)
        asset = file_src[1]
        if "<UDIM>" in asset.path.upper():
            self._warn_once(("udim", asset.path), "texture %s (material %s): UDIM textures are not supported; using the fallback value", asset.path, material)
            return SurfaceInput(fallback, key=None)
        resolved = asset.resolvedPath
        display = resolved or asset.path
        if not resolved:
            self._warn_once(("missing", asset.path), "texture %s (material %s): file not found; using the fallback value", asset.path, material)
            return SurfaceInput(fallback, key=None)
        color_space = str(authored_value(tex, "sourceColorSpace", t, "auto") or "auto")
        scale = authored_value(tex, "scale", t, (1, 1, 1, 1))
        bias = authored_value(tex, "bias", t, (0, 0, 0, 0))
        found = self.textures.texture(resolved, color_space, display, scale, bias, why=f" (material {material}); using the fallback value")
        if found is None:
            return SurfaceInput(fallback, key=None)
        texture, image = found
        channels = _swizzle(output, texture.pixels.shape[2], scalar)
        if channels is None:  # the alpha of an image without alpha: UsdUVTexture gives 1
            return SurfaceInput(1.0 if scalar else np.ones(3, np.float32), key=None)
        wrap = tuple(self._wrap(tex, axis, image.wrap, material) for axis in ("S", "T"))
        if value_source(tex, "st", t) is None or value_source(tex, "st", t)[0] != "output":
            # Storm reads a texture whose st connects to nothing at st = (0, 0) (hdSt's codegen: no sampler
            # coordinates), whatever value is authored: one texel blend through the wrap modes, a constant
            tin = TextureInput(texture=texture, channels=channels, wrap=wrap)
            at_origin = sample(tin, np.zeros((1, 2)))[0].astype(np.float64)
            value = float(at_origin[0]) if scalar else _vec3(at_origin)
            return SurfaceInput(value, key=("st-origin", resolved, channels, wrap, round(value, 6) if scalar else tuple(np.round(value, 6))))
        st_primvar, st = self._st(tex)
        sampled = texture.pixels[..., ["rgba".index(c) for c in channels]]
        mean = sampled.reshape(-1, len(channels)).astype(np.float64).mean(axis=0)
        value = float(mean[0]) if scalar else _vec3(mean)
        tin = TextureInput(texture=texture, channels=channels, wrap=wrap, st=st, st_primvar=st_primvar)
        return SurfaceInput(value, texture=tin, key=None)

    def _wrap(self, tex: UsdShade.Shader, axis: str, metadata: tuple[str, str] | None, material: str) -> str:
        mode = str(authored_value(tex, f"wrap{axis}", self.time, "useMetadata") or "useMetadata")
        if mode == "useMetadata":
            return metadata[0 if axis == "S" else 1] if metadata else "black"
        if mode not in WRAP_MODES:
            self._warn_once(("wrap", str(tex.GetPath()), mode), "shader %s: wrap%s %r is not a UsdUVTexture wrap mode; using black", tex.GetPath(), axis, mode)
            return "black"
        return mode

    def _st(self, tex: UsdShade.Shader) -> tuple[str | None, np.ndarray | None]:
        """(primvar name or None for the mesh's default, affine or None) feeding a UsdUVTexture's ``st``."""
        affine = None
        src = value_source(tex, "st", self.time)
        for _ in range(16):  # a chain of UsdTransform2d ending at a primvar reader
            if src is None or src[0] != "output":
                return None, affine
            node = src[1]
            node_id = node.GetShaderId() or ""
            if node_id.startswith("UsdPrimvarReader"):
                varname = str(authored_value(node, "varname", self.time, "") or "")
                return (varname or None), affine
            if node_id != "UsdTransform2d":
                self._warn_once(("st-node", str(node.GetPath())), "shader %s: st comes from %s (%s), which passkit does not evaluate; using the mesh's st", tex.GetPath(), node.GetPath(), node_id)
                return None, affine
            m = transform2d(
                authored_value(node, "rotation", self.time, 0.0),
                authored_value(node, "scale", self.time, (1.0, 1.0)),
                authored_value(node, "translation", self.time, (0.0, 0.0)),
            )
            affine = m if affine is None else compose_affine(affine, m)
            src = value_source(node, "in", self.time)
        return None, affine


def _swizzle(output: str, channels: int, scalar: bool) -> str | None:
    """The GLSL swizzle of a UsdUVTexture output on an image of ``channels`` channels (None: no such channel).

    A grey image's rgb is its one channel three times; a grey + alpha image keeps alpha second.
    """
    meaning = {1: "r", 2: "ra", 3: "rgb", 4: "rgba"}[channels]  # what each stored channel holds
    if output in ("rgb", "rgba"):
        wanted = "r" if scalar else "rgb"
    else:
        wanted = output if output in _OUTPUT_CHANNEL else "r"
    out = ""
    for c in wanted:
        if c in meaning:
            out += "rgba"[meaning.index(c)]
        elif c in "gb" and channels <= 2:
            out += "r"  # a grey image: every colour channel is the grey one
        else:
            return None
    return out if scalar or len(out) == 3 else out * 3
