"""MaterialX ``ND_*`` surface shaders and node graphs -> the inputs of passkit's UsdPreviewSurface surface.

No MaterialX import: this reads ``UsdShade`` shaders whose ``info:id`` is a
MaterialX nodedef name, whether they come from a converted ``.mtlx``
(:mod:`passkit.core.scene.mtlx.convert`) or are authored inline in the stage. The table
:data:`SURFACES` (documented per input in ``docs/materialx.md``) maps each
supported surface nodedef onto :data:`passkit.model.TEXTURE_INPUTS` plus the
workflow and opacity threshold; defaults are the nodedefs' (MaterialX 1.39). The
diffuse colour is scaled by :data:`STORM_DIFFUSE` (1: the surface model divides by pi, as Storm's).

Node graphs are evaluated (:class:`_Graph`) to one of

* a constant (``constant``, and ``multiply``/``add``/``subtract``/``divide``/
  ``mix``/``clamp``/``min``/``max``/``extract``/``combine*``/``convert``/``dot``
  of constants),
* a texture: ``image``/``tiledimage`` (file, colour space, address modes,
  ``default``; ``tiledimage``'s tiling and offset as a texture-coordinate affine),
  ``gltf_image``/``gltf_colorimage``/``gltf_normalmap`` (identity transform only)
  followed by affine arithmetic (multiply/add/subtract/divide by constants, mix
  with a constant, ``extract``/``convert`` channel picks, ``normalmap``'s
  ``2 * in - 1`` with its ``scale`` on x and y) baked as the texture's scale and bias,
* a primvar (``geompropvalue``, ``texcoord`` as an image's coordinates).

Anything else gives one warning naming the node and the input it drives, which
takes the nearest constant (the texture's mean for a texture operand, else the
input's default); never an error.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, replace

import numpy as np
from pxr import Sdf, UsdShade

from passkit.core.scene.shader_inputs import COLOR_INPUTS, PREVIEW_DEFAULTS, SurfaceInput, authored_value, value_source
from passkit.model import TextureInput

log = logging.getLogger("passkit")

_SURFACE_IDS = (
    "ND_standard_surface_surfaceshader",
    "ND_open_pbr_surface_surfaceshader",
    "ND_gltf_pbr_surfaceshader",
    "ND_UsdPreviewSurface_surfaceshader",
)

#: the surfaces whose ``normal`` is a UsdPreviewSurface normal (the texture's own scale and bias map it to [-1, 1]);
#: every other MaterialX surface reads it through a ``normalmap`` node, which always does
PREVIEW_IDS = ("UsdPreviewSurface", "ND_UsdPreviewSurface_surfaceshader")

#: MaterialX colour spaces (and UsdUVTexture's names) read as sRGB-encoded; every other one is linear (``raw``)
_SRGB_SPACES = ("srgb_texture", "sRGB", "g22_rec709", "srgb_displayp3")
#: MaterialX address modes -> passkit wrap modes (``constant`` draws black outside [0, 1], not the node's ``default``)
_ADDRESS = {"periodic": "repeat", "clamp": "clamp", "mirror": "mirror", "constant": "black"}
_CHANNELS = {"float": 1, "integer": 1, "boolean": 1, "vector2": 2, "color3": 3, "vector3": 3, "color4": 4, "vector4": 4}


#: The diffuse response of a MaterialX surface relative to a UsdPreviewSurface's under the same light.
#: Storm hands its light intensities to MaterialX's generated lighting as they are
#: (``hdSt/materialXShaderGen.cpp``), and MaterialX's diffuse BSDFs divide by pi, as Storm's
#: UsdPreviewSurface does (``previewSurface.glslfx``: albedo / pi), which passkit's
#: ``surface.model = preview`` evaluates: the base colour goes through as authored (docs/materialx.md).
STORM_DIFFUSE = 1.0


def is_surface(shader_id: str) -> bool:
    """Whether ``shader_id`` is a MaterialX surface nodedef passkit reads."""
    return shader_id in _SURFACE_IDS


# ---------------------------------------------------------------------------
# Values: what a graph output evaluates to
# ---------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Const:
    """A constant of ``len(v)`` channels."""

    v: np.ndarray


@dataclass(frozen=True, eq=False)
class Tex:
    """An image read through an affine per output channel: ``out[i] = texel[pick[i]] * scale[i] + bias[i]``."""

    node: UsdShade.Shader
    asset: Sdf.AssetPath
    color_space: str  # "sRGB" or "raw"
    pick: tuple[int, ...]  # rgba channel of the image per output channel
    scale: np.ndarray
    bias: np.ndarray
    wrap: tuple[str, str]
    st: np.ndarray | None  # (2, 3) affine of the texture coordinates
    st_primvar: str | None
    default: np.ndarray
    normal_map: bool = False  # went through a normalmap (a tangent-space normal)

    def affine(self, scale, bias) -> Tex:
        s = np.broadcast_to(np.asarray(scale, np.float32), self.scale.shape)
        b = np.broadcast_to(np.asarray(bias, np.float32), self.bias.shape)
        return replace(self, scale=self.scale * s, bias=self.bias * s + b)


@dataclass(frozen=True, eq=False)
class Primvar:
    """A primvar read from the geometry (``geompropvalue``); ``fallback`` when it is missing."""

    name: str
    fallback: np.ndarray


def _channels(v) -> int:
    return len(v.v) if isinstance(v, Const) else len(v.pick) if isinstance(v, Tex) else len(v.fallback)


def _resize(a: np.ndarray, n: int) -> np.ndarray:
    """A float broadcast to ``n`` channels; otherwise the first ``n`` (padded with the last)."""
    a = np.asarray(a, np.float32).reshape(-1)
    if len(a) == n:
        return a
    if len(a) == 1:
        return np.repeat(a, n)
    if len(a) > n:
        return a[:n].copy()
    return np.concatenate([a, np.repeat(a[-1:], n - len(a))])


def _widened(tex: Tex, const: Const, n: int | None) -> tuple[Tex, np.ndarray]:
    """``tex`` and ``const`` at one channel count (``n``, else the texture's): a one-channel texture broadcast,
    a wider one cut to its first channels, the constant resized."""
    m = len(tex.pick) if n is None else n
    t = tex if len(tex.pick) == m else _pick(tex, [0] * m) if len(tex.pick) == 1 else _pick(tex, list(range(m)))
    return t, _resize(const.v, m)


def _pick(v, idx: list[int]):
    """Channels ``idx`` of a value (extract, swizzle, convert)."""
    if isinstance(v, Const):
        return Const(v.v[idx])
    if isinstance(v, Tex):
        return replace(v, pick=tuple(v.pick[i] for i in idx), scale=v.scale[idx], bias=v.bias[idx], default=v.default[idx] if len(v.default) > max(idx) else _resize(v.default, len(idx)))
    return Primvar(v.name, v.fallback[idx])


# ---------------------------------------------------------------------------
# Graph evaluation
# ---------------------------------------------------------------------------

#: node categories evaluated; the nodedef name is ND_<category>_<types>
_CATEGORIES = (
    "gltf_colorimage", "gltf_normalmap", "gltf_image",
    "geompropvalueuniform", "geompropvalue", "tiledimage", "image", "texcoord", "normalmap", "constant",
    "multiply", "add", "subtract", "divide", "mix", "clamp", "min", "max", "extract", "separate2", "separate3",
    "separate4", "combine2", "combine3", "combine4", "convert", "dot", "swizzle",
)


def category(shader_id: str) -> str:
    """The MaterialX node category of a nodedef name (``ND_image_color3`` -> ``image``), ``""`` if not one passkit evaluates."""
    for cat in _CATEGORIES:
        if shader_id.startswith(f"ND_{cat}_") or shader_id == f"ND_{cat}":
            return cat
    return ""


class _Graph:
    """Evaluates the inputs of one MaterialX surface shader (warnings through the MaterialReader)."""

    def __init__(self, reader, shader: UsdShade.Shader, material: str):
        self.reader = reader
        self.shader = shader
        self.material = material
        self.time = reader.time

    def warn(self, key, msg, *args):
        self.reader._warn_once(key, msg, *args)

    # -- inputs of a node --------------------------------------------------

    def input(self, node: UsdShade.Shader, name: str, default, depth: int = 0):
        """The value of ``node``'s input ``name``: evaluated upstream, authored, else ``default`` (a sequence, a Const, or None)."""

        src = value_source(node, name, self.time)
        if src is None:
            return None if default is None else default if isinstance(default, Const) else Const(np.asarray(default, np.float32).reshape(-1))
        if src[0] == "value":
            value = src[1]
            if isinstance(value, (Sdf.AssetPath, str, bool)):
                return value
            a = np.asarray(value, np.float32).reshape(-1)
            if a.size == 0 or not np.all(np.isfinite(a)):
                return None if default is None else Const(np.asarray(default, np.float32).reshape(-1))
            return Const(a)
        return self.output(src[1], src[2], default, depth + 1)

    def _raw(self, node, name, default):

        return authored_value(node, name, self.time, default)

    # -- outputs -----------------------------------------------------------

    def output(self, node: UsdShade.Shader, output: str, default, depth: int = 0):
        """What ``node``'s ``output`` evaluates to; an unsupported node warns and gives ``default`` (as the nearest constant)."""
        node_id = node.GetShaderId() or ""
        cat = category(node_id)
        out = node.GetOutput(output)
        n = _CHANNELS.get(_type_name(out)) if out else None
        fallback = default if isinstance(default, Const) or default is None else Const(np.asarray(default, np.float32).reshape(-1))
        if depth > 64:
            return fallback
        try:
            value = self._evaluate(node, cat, output, n, fallback, depth) if cat else None
        except _Unsupported as why:
            self.warn(("mtlx-node", str(node.GetPath()), why.args[0]), "material %s: node %s (%s) %s, which passkit does not evaluate; using its nearest constant", self.material, node.GetPath(), node_id or "no shader id", why.args[0])
            return why.args[1] if len(why.args) > 1 and why.args[1] is not None else fallback
        if value is None:
            self.warn(("mtlx-node", str(node.GetPath())), "material %s: node %s (%s) is not a node passkit evaluates; using the nearest constant (the input's default)", self.material, node.GetPath(), node_id or "no shader id")
            return fallback
        return value

    def _evaluate(self, node, cat, output, n, fallback, depth):
        d = depth
        if cat == "constant":
            return self.input(node, "value", fallback, d)
        if cat == "dot":
            return self.input(node, "in", fallback, d)
        if cat in ("image", "tiledimage"):
            return self._image(node, cat, n or 3)
        if cat in ("gltf_image", "gltf_colorimage", "gltf_normalmap"):
            return self._gltf_image(node, cat, output, n, d)
        if cat == "texcoord":
            return Primvar("st", np.zeros(2, np.float32))
        if cat in ("geompropvalue", "geompropvalueuniform"):
            name = str(self._raw(node, "geomprop", "") or "")
            fb = self.input(node, "default", np.zeros(n or 3, np.float32), d)
            fbv = fb.v if isinstance(fb, Const) else np.zeros(n or 3, np.float32)
            return Primvar(name, _resize(fbv, n or len(fbv)))
        if cat == "normalmap":
            return self._normalmap(node, d)
        if cat in ("multiply", "add", "subtract", "divide", "min", "max"):
            a = self.input(node, "in1", np.zeros(1) if cat in ("add", "subtract") else np.ones(1), d)
            b = self.input(node, "in2", np.zeros(1) if cat in ("add", "subtract") else np.ones(1), d)
            return self._binary(cat, a, b, n)
        if cat == "mix":
            fg = self.input(node, "fg", np.zeros(1), d)
            bg = self.input(node, "bg", np.zeros(1), d)
            amount = self.input(node, "mix", np.zeros(1), d)
            return self._mix(fg, bg, amount, n)
        if cat == "clamp":
            x = self.input(node, "in", np.zeros(1), d)
            lo = self.input(node, "low", np.zeros(1), d)
            hi = self.input(node, "high", np.ones(1), d)
            return self._clamp(x, lo, hi, n)
        if cat == "extract":
            x = self.input(node, "in", np.zeros(1), d)
            idx = self._raw(node, "index", 0)
            return _pick(x, [int(idx or 0)])
        if cat.startswith("separate"):
            x = self.input(node, "in", np.zeros(1), d)
            idx = {"outr": 0, "outx": 0, "outg": 1, "outy": 1, "outb": 2, "outz": 2, "outa": 3, "outw": 3}.get(output, 0)
            return _pick(x, [min(idx, _channels(x) - 1)])
        if cat.startswith("combine"):
            parts = [self.input(node, f"in{i}", np.zeros(1), d) for i in range(1, int(cat[-1]) + 1)]
            if all(isinstance(p, Const) for p in parts):
                return Const(np.concatenate([p.v for p in parts]).astype(np.float32)[: n or None])
            raise _Unsupported("combines a texture or primvar with other channels", self._mean(parts[0], n))
        if cat == "convert":
            x = self.input(node, "in", np.zeros(1), d)
            c = _channels(x)
            if n is None or c == n:
                return x
            if c == 1:
                return _pick(x, [0] * n)
            idx = list(range(min(c, n))) + [min(c, n) - 1] * max(0, n - c)
            if c < n and n == 4:  # colour3 -> colour4: alpha 1
                if isinstance(x, Const):
                    return Const(np.concatenate([x.v[:3], [1.0]]).astype(np.float32))
            return _pick(x, idx)
        if cat == "swizzle":
            x = self.input(node, "in", np.zeros(1), d)
            channels = str(self._raw(node, "channels", "") or "")
            idx = ["rgbaxyzw".index(ch) % 4 for ch in channels if ch in "rgbaxyzw"]
            return _pick(x, idx) if idx else x
        return None

    def _image(self, node, cat, n: int):
        asset = self._raw(node, "file", None)
        default = self.input(node, "default", np.zeros(n, np.float32), 0)
        dv = _resize(default.v, n) if isinstance(default, Const) else np.zeros(n, np.float32)
        if not isinstance(asset, Sdf.AssetPath) or not asset.path:
            return Const(dv)
        attr = node.GetInput("file").GetAttr()
        srcs = node.GetInput("file").GetValueProducingAttributes(False)
        if srcs:
            attr = srcs[0]
        cs = attr.GetColorSpace() if attr.HasColorSpace() else ""
        color_space = "sRGB" if cs in _SRGB_SPACES else "raw"
        if cat == "image":
            wrap = tuple(_ADDRESS.get(str(self._raw(node, f"{a}addressmode", "periodic") or "periodic"), "repeat") for a in "uv")
            st = None
        else:
            wrap = ("repeat", "repeat")
            tiling = np.asarray(self._raw(node, "uvtiling", (1.0, 1.0)), np.float64).reshape(-1)[:2]
            offset = np.asarray(self._raw(node, "uvoffset", (0.0, 0.0)), np.float64).reshape(-1)[:2]
            st = None
            if not (np.allclose(tiling, 1) and np.allclose(offset, 0)):
                st = np.array([[tiling[0], 0.0, -offset[0]], [0.0, tiling[1], -offset[1]]], np.float32)
        st_primvar = None
        tc = self.input(node, "texcoord", None, 0)
        if isinstance(tc, Primvar):
            st_primvar = tc.name if tc.name != "st" else None
        elif tc is not None and not isinstance(tc, Primvar):
            raise _Unsupported("reads texture coordinates that are not a texcoord or geompropvalue", Const(dv))
        pick = tuple(range(n)) if n > 1 else (0,)
        return Tex(node, asset, color_space, pick, np.ones(n, np.float32), np.zeros(n, np.float32), wrap, st, st_primvar, dv)

    def _gltf_image(self, node, cat, output, n, d):
        """MaterialX's glTF texture nodes: an image (its ``factor``, or ``color`` times ``geomcolor``), or a normal map.

        Only their identity texture transform is evaluated (``scale`` 1, ``rotate`` 0, ``offset`` 0).
        """
        scale = np.asarray(self._raw(node, "scale", (1.0, 1.0)), np.float64).reshape(-1)
        offset = np.asarray(self._raw(node, "offset", (0.0, 0.0)), np.float64).reshape(-1)
        rotate = float(self._raw(node, "rotate", 0.0) or 0.0)
        if cat == "gltf_normalmap":
            tex = self._image(node, "image", 3)
        elif cat == "gltf_colorimage":
            tex = self._image(node, "image", 4)
        else:
            tex = self._image(node, "image", n or 3)
        if not (np.allclose(scale, 1) and np.allclose(offset, 0) and rotate == 0):
            raise _Unsupported("has a texture transform", self._mean(tex, n) if not isinstance(tex, Const) else tex)
        if cat == "gltf_normalmap":
            if isinstance(tex, Const):
                v = _resize(tex.v, 3) * 2 - 1
                return Const((v / max(float(np.linalg.norm(v)), 1e-8)).astype(np.float32))
            return replace(tex.affine(2.0, -1.0), normal_map=True)
        if cat == "gltf_image":
            factor = self.input(node, "factor", np.ones(n or 3, np.float32), d)
            return self._binary("multiply", tex, factor, n)
        color = self.input(node, "color", np.ones(4, np.float32), d)
        geomcolor = self.input(node, "geomcolor", np.ones(4, np.float32), d)
        tint = self._binary("multiply", color, geomcolor, 4)
        tex = self._binary("multiply", tex, tint, 4)
        return _pick(tex, [0, 1, 2] if output != "outa" else [3])

    def _normalmap(self, node, d):
        x = self.input(node, "in", np.array([0.5, 0.5, 1.0], np.float32), d)
        scale = self.input(node, "scale", np.ones(1, np.float32), d)
        s = float(scale.v[0]) if isinstance(scale, Const) else 1.0
        k = np.array([2 * s, 2 * s, 2.0], np.float32)
        o = np.array([-s, -s, -1.0], np.float32)
        if isinstance(x, Const):
            v = _resize(x.v, 3) * k + o
            return Const(v / max(np.linalg.norm(v), 1e-8))
        if isinstance(x, Tex):
            return replace(x.affine(k, o), normal_map=True)
        raise _Unsupported("reads a normal from a primvar", Const(np.array([0.0, 0.0, 1.0], np.float32)))

    def _mean(self, v, n):
        """The nearest constant of a value: a texture's default (its mean is taken later), a primvar's fallback."""
        if isinstance(v, Const):
            return Const(_resize(v.v, n or len(v.v)))
        if isinstance(v, Tex):
            return Const(_resize(self.reader_mean(v), n or len(v.pick)))
        if isinstance(v, Primvar):
            return Const(_resize(v.fallback, n or len(v.fallback)))
        return None

    def reader_mean(self, tex: Tex) -> np.ndarray:
        loaded = self.load(tex)
        return loaded[1] if loaded is not None else tex.default

    def _binary(self, cat, a, b, n):
        identity = {"multiply": 1.0, "add": 0.0, "subtract": 0.0, "divide": 1.0}.get(cat)
        if identity is not None and isinstance(b, Const) and np.all(b.v == identity) and not isinstance(a, Const):
            return a if n is None or _channels(a) == n else _pick(a, [0] * n) if _channels(a) == 1 else a
        if identity is not None and cat == "multiply" and isinstance(a, Const) and np.all(a.v == 1.0) and not isinstance(b, Const):
            return b if n is None or _channels(b) == n else _pick(b, [0] * n) if _channels(b) == 1 else b
        if isinstance(a, Const) and isinstance(b, Const):
            m = n or max(len(a.v), len(b.v))
            x, y = _resize(a.v, m), _resize(b.v, m)
            with np.errstate(divide="ignore", invalid="ignore"):
                r = {"multiply": x * y, "add": x + y, "subtract": x - y, "divide": np.where(y != 0, x / np.where(y == 0, 1, y), 0.0), "min": np.minimum(x, y), "max": np.maximum(x, y)}[cat]
            return Const(r.astype(np.float32))
        if cat in ("multiply", "add", "subtract", "divide"):
            if isinstance(a, Tex) and isinstance(b, Const):
                t, c = _widened(a, b, n)
                if cat == "multiply":
                    return t.affine(c, 0.0)
                if cat == "add":
                    return t.affine(1.0, c)
                if cat == "subtract":
                    return t.affine(1.0, -c)
                if np.all(c != 0):
                    return t.affine(1.0 / c, 0.0)
            if isinstance(b, Tex) and isinstance(a, Const) and cat in ("multiply", "add", "subtract"):
                t, c = _widened(b, a, n)
                if cat == "multiply":
                    return t.affine(c, 0.0)
                if cat == "add":
                    return t.affine(1.0, c)
                return t.affine(-1.0, c)
        nearest = self._mean(a, n)
        other = self._mean(b, n)
        if nearest is not None and other is not None:
            nearest = self._binary(cat, nearest, other, n)
        raise _Unsupported(f"{cat}s two textures or primvars" if not (isinstance(a, Const) or isinstance(b, Const)) else f"{cat}s a primvar or divides by a texture", nearest)

    def _binary_lenient(self, cat, a, b, n):
        """``_binary`` for the surface table's own products (base * base_color ...): an unsupported pair warns once and gives its nearest constant."""
        if a is None or b is None:
            return a if b is None else b
        try:
            return self._binary(cat, a, b, n)
        except _Unsupported as why:
            self.warn(("mtlx-product", str(self.shader.GetPath())), "material %s: shader %s %s, which passkit does not evaluate; using the nearest constant", self.material, self.shader.GetPath(), why.args[0])
            return why.args[1]

    def _mix(self, fg, bg, amount, n):
        if isinstance(amount, Const):
            t = float(amount.v[0])
            if isinstance(fg, Const) and isinstance(bg, Const):
                m = n or max(len(fg.v), len(bg.v))
                return Const((_resize(fg.v, m) * t + _resize(bg.v, m) * (1 - t)).astype(np.float32))
            if isinstance(fg, Tex) and isinstance(bg, Const):
                return self._binary("multiply", fg, Const(np.array([t], np.float32)), n).affine(1.0, _resize(bg.v, n or len(fg.pick)) * (1 - t))
            if isinstance(bg, Tex) and isinstance(fg, Const):
                return self._binary("multiply", bg, Const(np.array([1 - t], np.float32)), n).affine(1.0, _resize(fg.v, n or len(bg.pick)) * t)
        parts = [self._mean(v, n) for v in (fg, bg, amount)]
        nearest = self._mix(*parts, n) if all(p is not None for p in parts) else None
        raise _Unsupported("mixes by a texture or mixes two textures", nearest)

    def _clamp(self, x, lo, hi, n):
        if not (isinstance(lo, Const) and isinstance(hi, Const)):
            raise _Unsupported("clamps to a texture", self._mean(x, n))
        m = n or _channels(x)
        lo_v, hi_v = _resize(lo.v, m), _resize(hi.v, m)
        if isinstance(x, Const):
            return Const(np.clip(_resize(x.v, m), lo_v, hi_v).astype(np.float32))
        if isinstance(x, Tex):  # exact when the texture's range lies inside [low, high] (an 8-bit image in [0, 1] clamped to [0, 1])
            ends = np.stack([x.bias, x.scale + x.bias])
            if np.all(ends.min(axis=0) >= _resize(lo_v, len(x.pick)) - 1e-6) and np.all(ends.max(axis=0) <= _resize(hi_v, len(x.pick)) + 1e-6):
                return x
        raise _Unsupported("clamps a texture beyond its range", self._mean(x, n))

    # -- textures ----------------------------------------------------------

    def load(self, tex: Tex):
        """``(TextureInput-ready (texture, image), mean per output channel)`` or ``None`` when the file cannot be read."""
        asset = tex.asset
        if "<UDIM>" in asset.path.upper():
            self.warn(("udim", asset.path), "texture %s (material %s): UDIM textures are not supported; using the image's default", asset.path, self.material)
            return None
        resolved = asset.resolvedPath
        if not resolved:
            self.warn(("missing", asset.path), "texture %s (material %s): file not found; using the image's default", asset.path, self.material)
            return None
        image = self.reader.textures.image(resolved, tex.color_space, resolved, why=f" (material {self.material}); using the image's default")
        if image is None:
            return None
        c = image.pixels.shape[2]
        meaning = {1: "r", 2: "ra", 3: "rgb", 4: "rgba"}[c]
        stored = []
        for ch in tex.pick:  # the image channel each output channel reads (a grey image: its one channel for r, g, b)
            name = "rgba"[ch]
            stored.append(meaning.index(name) if name in meaning else (0 if name in "gb" else -1))
        if -1 in stored:  # the alpha of an image without alpha: 1
            return None
        scale4, bias4 = np.ones(4, np.float32), np.zeros(4, np.float32)
        order = {1: [0], 2: [0, 3], 3: [0, 1, 2], 4: [0, 1, 2, 3]}[c]
        for i, s in enumerate(stored):
            scale4[order[s]], bias4[order[s]] = tex.scale[i], tex.bias[i]
        found = self.reader.textures.texture(resolved, tex.color_space, resolved, scale4, bias4)
        if found is None:
            return None
        texture, _image = found
        swizzle = "".join("rgba"[s] for s in stored)
        sampled = texture.pixels[..., list(stored)]
        mean = sampled.reshape(-1, len(stored)).astype(np.float64).mean(axis=0).astype(np.float32)
        return (texture, swizzle), mean


class _Unsupported(Exception):
    """A node passkit cannot evaluate: (why, nearest constant)."""


def _type_name(out: UsdShade.Output) -> str:
    """The MaterialX type of a USD output (from its Sdf type)."""
    t = str(out.GetTypeName())
    return {"float": "float", "int": "integer", "bool": "boolean", "color3f": "color3", "color4f": "color4", "float2": "vector2", "float3": "vector3", "float4": "vector4", "vector3f": "vector3", "normal3f": "vector3", "texCoord2f": "vector2"}.get(t, t)


# ---------------------------------------------------------------------------
# The surface table
# ---------------------------------------------------------------------------


def _f0(ior: float) -> float:
    """Normal-incidence Fresnel reflectance of a dielectric of index ``ior`` in air: ``((ior - 1) / (ior + 1))**2`` (0.04 at 1.5)."""
    return ((ior - 1.0) / (ior + 1.0)) ** 2 if ior > 0 else 0.04


#: nodedef -> {passkit input or role: (MaterialX input, default)}; ``None``: that role has no input on the nodedef
SURFACES = {
    "ND_standard_surface_surfaceshader": {
        "base": ("base", 1.0), "base_color": ("base_color", (0.8, 0.8, 0.8)), "metallic": ("metalness", 0.0),
        "roughness": ("specular_roughness", 0.2), "specular": ("specular", 1.0), "specular_color": ("specular_color", (1.0, 1.0, 1.0)),
        "ior": ("specular_IOR", 1.5), "emission": ("emission", 0.0), "emission_color": ("emission_color", (1.0, 1.0, 1.0)),
        "opacity": ("opacity", (1.0, 1.0, 1.0)), "transmission": ("transmission", 0.0), "transmission_color": ("transmission_color", (1.0, 1.0, 1.0)), "normal": ("normal", None),
        "subsurface": ("subsurface", 0.0), "subsurface_color": ("subsurface_color", (1.0, 1.0, 1.0)),
        "coat": ("coat", 0.0), "coat_roughness": ("coat_roughness", 0.1),
        "undrawn": {"sheen": 0.0, "thin_film_thickness": 0.0, "specular_anisotropy": 0.0, "diffuse_roughness": 0.0},
    },
    "ND_open_pbr_surface_surfaceshader": {
        "base": ("base_weight", 1.0), "base_color": ("base_color", (0.8, 0.8, 0.8)), "metallic": ("base_metalness", 0.0),
        "roughness": ("specular_roughness", 0.3), "specular": ("specular_weight", 1.0), "specular_color": ("specular_color", (1.0, 1.0, 1.0)),
        "ior": ("specular_ior", 1.5), "emission": ("emission_luminance", 0.0), "emission_color": ("emission_color", (1.0, 1.0, 1.0)),
        "opacity": ("geometry_opacity", 1.0), "transmission": ("transmission_weight", 0.0), "transmission_color": ("transmission_color", (1.0, 1.0, 1.0)), "normal": ("geometry_normal", None),
        "subsurface": ("subsurface_weight", 0.0), "subsurface_color": ("subsurface_color", (0.8, 0.8, 0.8)),
        "coat": ("coat_weight", 0.0), "coat_roughness": ("coat_roughness", 0.0),
        "undrawn": {"fuzz_weight": 0.0, "thin_film_weight": 0.0, "specular_roughness_anisotropy": 0.0, "base_diffuse_roughness": 0.0},
    },
    "ND_gltf_pbr_surfaceshader": {
        "base": None, "base_color": ("base_color", (1.0, 1.0, 1.0)), "metallic": ("metallic", 1.0),
        "roughness": ("roughness", 1.0), "specular": ("specular", 1.0), "specular_color": ("specular_color", (1.0, 1.0, 1.0)),
        "ior": ("ior", 1.5), "emission": ("emissive_strength", 1.0), "emission_color": ("emissive", (0.0, 0.0, 0.0)),
        "opacity": ("alpha", 1.0), "transmission": ("transmission", 0.0), "normal": ("normal", None), "occlusion": ("occlusion", 1.0),
        "coat": ("clearcoat", 0.0), "coat_roughness": ("clearcoat_roughness", 0.0),
        "undrawn": {"iridescence": 0.0, "sheen_color": (0.0, 0.0, 0.0), "anisotropy_strength": 0.0},
    },
}


def read_inputs(reader, shader: UsdShade.Shader, geom_prim, material: str):
    """``(inputs, use_specular_workflow, opacity_threshold, coat)`` of a MaterialX surface, in the form MaterialReader.read takes.

    ``inputs`` maps every name of :data:`passkit.model.TEXTURE_INPUTS` to a
    resolved input (constant, texture or primvar); ``coat`` is
    ``(clearcoat, clearcoatRoughness)``, constants of the UsdPreviewSurface
    clearcoat lobe (``None``: the shader's own, for ``ND_UsdPreviewSurface``). A
    network this module fails on (a bug, or data no rule foresaw) is one warning
    and the surface's defaults.
    """
    try:
        return _read_inputs(reader, shader, geom_prim, material)
    except Exception as err:  # noqa: BLE001 - never a crash for a material
        reader._warn_once(("mtlx-failed", material), "material %s: passkit cannot read its MaterialX network (%s: %s); using the surface's defaults", material, type(err).__name__, err)
        return {n: _to_input(None, geom_prim, n, None) for n in ("diffuseColor", "metallic", "roughness", "specularColor", "emissiveColor", "opacity", "normal", "occlusion")}, False, 0.0, (0.0, 0.01)


def _read_inputs(reader, shader: UsdShade.Shader, geom_prim, material: str):

    g = _Graph(reader, shader, material)
    shader_id = shader.GetShaderId()
    if shader_id == "ND_UsdPreviewSurface_surfaceshader":
        values = {name: g.input(shader, name, np.asarray(PREVIEW_DEFAULTS[name], np.float32).reshape(-1)) for name in PREVIEW_DEFAULTS if name not in ("useSpecularWorkflow", "opacityThreshold")}
        values["diffuseColor"] = _storm_diffuse(g, values["diffuseColor"])
        use_specular = bool(int(_const(g.input(shader, "useSpecularWorkflow", (0.0,)), 0.0)))
        threshold = max(_const(g.input(shader, "opacityThreshold", (0.0,)), 0.0), 0.0)
        for name in ("clearcoat", "clearcoatRoughness", "displacement"):
            values.pop(name, None)
        return {n: _to_input(g, geom_prim, n, values[n]) for n in values}, use_specular, threshold, None

    table = SURFACES[shader_id]

    def get(role, n):
        entry = table.get(role)
        if entry is None:
            return None
        name, default = entry
        return g.input(shader, name, None if default is None else np.asarray(default, np.float32).reshape(-1))

    base_color = get("base_color", 3)
    base = get("base", 1)
    diffuse = base_color if base is None else g._binary_lenient("multiply", base, base_color, 3)
    if "subsurface" in table:
        diffuse = _subsurface(g, shader, table, diffuse, get("subsurface", 1), material)
    metallic = get("metallic", 1)
    roughness = get("roughness", 1)
    specular, spec_color, ior = get("specular", 1), get("specular_color", 3), get("ior", 1)
    emission = g._binary_lenient("multiply", get("emission", 1), get("emission_color", 3), 3)
    opacity = get("opacity", 1)
    if _channels(opacity) > 1:  # standard_surface's colour opacity: its mean (passkit has one opacity)
        opacity = Const(np.array([float(np.mean(opacity.v))], np.float32)) if isinstance(opacity, Const) else _pick(opacity, [0])
    transmission = get("transmission", 1)
    if transmission is not None and not isinstance(transmission, Const):
        g.warn(("mtlx-transmission", material), "material %s: a textured transmission is drawn as its nearest constant", material)
        transmission = g._mean(transmission, 1)
    t = float(np.clip(_const(transmission, 0.0), 0.0, 1.0))
    if t > 0:
        # transmission replaces the diffuse lobe and lets the tinted background through: drawn as the blended
        # path with opacity * (1 - transmission * mean(transmission_color)), the MaterialX shader's alpha
        tint = get("transmission_color", 3) if "transmission_color" in table else None
        tint_mean = float(np.mean(tint.v)) if isinstance(tint, Const) else 1.0
        diffuse = g._binary_lenient("multiply", diffuse, Const(np.array([1.0 - t], np.float32)), 3)
        opacity = g._binary_lenient("multiply", opacity, Const(np.array([1.0 - t * tint_mean], np.float32)), 1)
    threshold = 0.0
    if shader_id == "ND_gltf_pbr_surfaceshader":
        mode = int(_const(g.input(shader, "alpha_mode", (0.0,)), 0.0))
        if mode == 0:  # OPAQUE: alpha ignored
            opacity = Const(np.array([1.0 - t], np.float32))
        elif mode == 1:
            threshold = max(_const(g.input(shader, "alpha_cutoff", (0.5,)), 0.5), 1e-6)

    # the specular colour: the metallic workflow's 0.04 unless the weight, colour or IOR say otherwise
    f0 = _f0(_const(ior, 1.5))
    spec_const = isinstance(specular, Const) and isinstance(spec_color, Const)
    default_spec = spec_const and np.allclose(_resize(specular.v, 3) * _resize(spec_color.v, 3) * f0, 0.04, atol=1e-4)
    use_specular = False
    specular_color = Const(np.zeros(3, np.float32))
    if not default_spec:
        if isinstance(metallic, Const) and float(metallic.v[0]) <= 0.0:
            use_specular = True
            specular_color = g._binary_lenient("multiply", g._binary_lenient("multiply", specular, spec_color, 3), Const(np.full(3, f0, np.float32)), 3)
        elif not (isinstance(metallic, Const) and float(metallic.v[0]) >= 1.0):
            g.warn(("mtlx-specular", material), "material %s: a specular weight, colour or IOR other than the default on a (partly) metallic surface is drawn as the metallic workflow's 0.04", material)

    for name, default in table["undrawn"].items():
        v = g.input(shader, name, np.asarray(default, np.float32).reshape(-1))
        if not isinstance(v, Const) or not np.allclose(_resize(v.v, len(np.atleast_1d(default))), default):
            g.warn(("undrawn", material, name), "material %s: %s is not drawn (passkit's surface has no such lobe)", material, name)

    normal = get("normal", 3)
    if normal is not None and not (isinstance(normal, Tex) and normal.normal_map):
        if not (isinstance(normal, Const)):
            g.warn(("mtlx-normal", material), "material %s: its normal does not come from a normalmap node (a tangent-space map); the geometric normal is used", material)
        normal = None
    occlusion = get("occlusion", 1) if "occlusion" in table else None
    values = {
        "diffuseColor": _storm_diffuse(g, diffuse), "metallic": metallic, "roughness": roughness, "specularColor": specular_color,
        "emissiveColor": emission, "opacity": opacity, "normal": normal, "occlusion": occlusion,
    }
    return {n: _to_input(g, geom_prim, n, values[n]) for n in values}, use_specular, threshold, _coat(g, get, material)


def _coat(g: _Graph, get, material: str) -> tuple[float, float]:
    """``(clearcoat, clearcoatRoughness)``: the coat weight and roughness as the preview surface's clearcoat lobe
    (white, Storm's; a textured weight or roughness is drawn as its nearest constant, with one warning)."""
    values = []
    for role, n in (("coat", 1), ("coat_roughness", 1)):
        v = get(role, n)
        if v is not None and not isinstance(v, Const):
            g.warn(("mtlx-coat", material, role), "material %s: a textured %s is drawn as its nearest constant", material, role.replace("_", " "))
            v = g._mean(v, 1)
        values.append(_const(v, 0.0))
    return float(np.clip(values[0], 0.0, 1.0)), float(np.clip(values[1], 0.0, 1.0))


def _source(shader: UsdShade.Shader, name: str):
    """The attribute an input's value comes from (its connection followed), to tell two inputs that read the same output."""
    inp = shader.GetInput(name)
    attrs = inp.GetValueProducingAttributes(False) if inp else []
    return attrs[0].GetPath() if attrs else None


def _subsurface(g: _Graph, shader: UsdShade.Shader, table: dict, diffuse, weight, material: str):
    """Subsurface drawn as diffuse reflection of its colour: ``lerp(diffuse, subsurface_color, weight)``.

    When the subsurface colour reads the same output as the base colour (the
    OpenChessSet's marble) and the base weight is 1, the diffuse colour is
    unchanged whatever the weight; a textured weight otherwise counts as its mean.
    """
    if isinstance(weight, Const) and float(weight.v[0]) <= 0.0:
        return diffuse
    color_name, default = table["subsurface_color"]
    base_weight = table.get("base")
    same = _source(shader, color_name) is not None and _source(shader, color_name) == _source(shader, table["base_color"][0])
    if same and (base_weight is None or _const(g.input(shader, base_weight[0], (base_weight[1],)), 1.0) == 1.0):
        return diffuse
    color = g.input(shader, color_name, np.asarray(default, np.float32))
    amount = weight if isinstance(weight, Const) else g._mean(weight, 1)
    try:
        return g._mix(color, diffuse, amount, 3)
    except _Unsupported as why:
        g.warn(("mtlx-subsurface", material), "material %s: its subsurface colour %s; drawn as the nearest constant", material, why.args[0])
        return why.args[1] if why.args[1] is not None else diffuse


def _storm_diffuse(g: _Graph, diffuse):
    """The base colour times :data:`STORM_DIFFUSE` (a constant, or a texture's scale); a primvar colour is drawn as authored."""
    if diffuse is None or isinstance(diffuse, Primvar):
        return diffuse
    return g._binary_lenient("multiply", diffuse, Const(np.array([STORM_DIFFUSE], np.float32)), 3)


def _const(v, default: float) -> float:
    if isinstance(v, Const) and v.v.size:
        return float(v.v[0])
    if isinstance(v, (bool, int, float)):
        return float(v)
    return default


def _to_input(g: _Graph, geom_prim, name: str, value):
    """A passkit surface input (``material.SurfaceInput``) of an evaluated value."""

    scalar = name not in COLOR_INPUTS
    default = PREVIEW_DEFAULTS[name]
    default = float(default) if scalar else np.asarray(default, np.float32)
    if value is None:
        return SurfaceInput(default, key=None)
    if isinstance(value, Const):
        v = float(value.v[0]) if scalar else _resize(value.v, 3)
        return SurfaceInput(v, key=("value", v if scalar else tuple(np.round(v, 6).tolist())))
    if isinstance(value, Primvar):
        fb = float(value.fallback[0]) if scalar else _resize(value.fallback, 3)
        return g.reader._primvar_input(geom_prim, value.name, fb, scalar, per_vertex=name in ("diffuseColor", "opacity"))
    if isinstance(value, Tex):
        if scalar:  # a scalar input takes the first channel; a colour one three (a grey value repeated)
            tex = _pick(value, [0])
        else:
            tex = value if len(value.pick) == 3 else _pick(value, [0, 0, 0] if len(value.pick) == 1 else [0, 1, 2])
        fallback = float(tex.default[0] * tex.scale[0] + tex.bias[0]) if scalar else (tex.default[:3] * tex.scale[:3] + tex.bias[:3]).astype(np.float32)
        loaded = g.load(tex)
        if loaded is None:
            return SurfaceInput(fallback, key=None)
        (texture, swizzle), mean = loaded
        tin = TextureInput(texture=texture, channels=swizzle, wrap=tex.wrap, st=tex.st, st_primvar=tex.st_primvar)
        return SurfaceInput(float(mean[0]) if scalar else _resize(mean, 3), texture=tin, key=None)
    return SurfaceInput(default, key=None)
