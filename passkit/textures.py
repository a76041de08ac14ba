"""Texture files -> linear, baked :class:`~passkit.model.Texture` s, read once per session.

Rules (also in ``docs/attributes.md``):

* Files are read through OpenImageIO (anything it reads; files inside a
  ``.usdz`` package through USD's asset resolver) and decoded to linear
  ``float32``, bottom row first (the layout OpenGL uploads, so USD ``st``
  samples them without a flip).
* ``sourceColorSpace``: ``raw`` (no decode), ``sRGB`` (decode the colour
  channels), ``auto`` as Storm resolves it (Hio's ``IsColorSpaceSRGB``): a PNG's
  gamma hint when it states linear (1.0) or sRGB (1 / 2.2), else sRGB for 8-bit
  images of 3 or 4 channels only, so one- and two-channel 8-bit images
  (roughness, occlusion, grey maps) and anything deeper read raw. Alpha (the 2nd
  channel of 2, the 4th of 4) is never decoded.
* A side larger than the profile's ``max_texture_size`` is downscaled (one
  warning naming the file) so the longer side equals it, keeping the aspect.
* ``scale`` / ``bias`` of the UsdUVTexture are applied to the decoded values
  (``out = value * scale + bias``, per channel), so the GPU samples the node's
  output directly.
* A :class:`TextureCache` lives as long as a render session: each file is read
  and decoded once, each (file, decode, scale, bias) baked once, whatever the
  number of frames, materials and inputs that use it.
"""

from __future__ import annotations

import logging
import os
import tempfile

import numpy as np
from pxr import Ar

from passkit.model import Texture, TextureInput

log = logging.getLogger("passkit")

#: OpenImageIO's ``wrapmodes`` metadata names -> UsdUVTexture wrap modes
_OIIO_WRAP = {"black": "black", "clamp": "clamp", "periodic": "repeat", "mirror": "mirror"}


def srgb_to_linear(x: np.ndarray) -> np.ndarray:
    """The sRGB transfer function, inverted (IEC 61966-2-1)."""
    x = np.asarray(x, np.float32)
    return np.where(x <= 0.04045, x / 12.92, ((x + 0.055) / 1.055) ** 2.4).astype(np.float32)


def auto_is_srgb(channels: int, eight_bit: bool, gamma: float = 0.0) -> bool:
    """Whether ``sourceColorSpace = auto`` decodes an image as sRGB, as Storm decides (Hio's ``IsColorSpaceSRGB``).

    ``gamma`` is a PNG's display gamma as OpenImageIO reports it (``oiio:Gamma``,
    2.2 for a gAMA chunk of 1 / 2.2; 0 when none): 1 is linear, 2.2 sRGB;
    otherwise (none, or another value) 8-bit images of 3 or 4 channels are sRGB.
    """
    if gamma > 0.0:  # Hio compares the file's encoding exponent (1 / gamma) within 0.1 of 1 and of 0.45455
        encoding = 1.0 / gamma
        if abs(encoding - 0.45455) < 0.1:
            return True
        if abs(encoding - 1.0) < 0.1:
            return False
    return eight_bit and channels in (3, 4)


def png_gamma(spec) -> float:
    """A PNG's gAMA hint as a display gamma (2.2, or 1.0 where OpenImageIO names the file linear); 0 for none or another format."""
    if str(spec.getattribute("oiio:SourceFileFormat") or "").lower() != "png":
        return 0.0
    gamma = spec.getattribute("oiio:Gamma")
    if gamma:
        return float(gamma)
    return 1.0 if str(spec.getattribute("oiio:ColorSpace") or "").lower().startswith("lin") else 0.0


def _read_image_bytes_to_file(resolved: str) -> str | None:
    """Package-relative paths (``a.usdz[tex.png]``) -> a temporary file OpenImageIO can read."""
    asset = Ar.GetResolver().OpenAsset(Ar.ResolvedPath(resolved))
    if asset is None:
        return None
    data = bytes(asset.GetBuffer())
    inner = resolved.rsplit("[", 1)[-1].rstrip("]")
    suffix = os.path.splitext(inner)[1] or ".img"
    fd, tmp = tempfile.mkstemp(prefix="passkit_tex_", suffix=suffix)
    with os.fdopen(fd, "wb") as fh:
        fh.write(data)
    return tmp


class Image:
    """A decoded file: linear pixels (bottom row first) and the wrap modes its metadata names."""

    def __init__(self, pixels: np.ndarray, wrap: tuple[str, str] | None):
        self.pixels = pixels
        self.wrap = wrap


def read_image(resolved: str, color_space: str = "auto", display: str | None = None, max_size: int | None = None, why: str = "") -> Image | None:
    """Read and decode one file; ``None`` (and one warning naming it) when it is missing or unreadable.

    ``why`` ends the warning (``"; using the fallback colour"`` by default).
    """
    import OpenImageIO as oiio

    name = display or resolved
    why = why or "; using the fallback colour"
    path, tmp = resolved, None
    try:
        if "[" in resolved and resolved.endswith("]"):
            tmp = _read_image_bytes_to_file(resolved)
            if tmp is None:
                log.warning("texture %s: cannot open the file inside the package%s", name, why)
                return None
            path = tmp
        elif not os.path.isfile(resolved):
            log.warning("texture %s: file not found%s", name, why)
            return None
        buf = oiio.ImageBuf(path)
        if buf.has_error:
            log.warning("texture %s: cannot read (%s)%s", name, buf.geterror().splitlines()[0], why)
            return None
        spec = buf.spec()
        if max_size and max(spec.width, spec.height) > max_size:
            factor = max_size / max(spec.width, spec.height)
            w, h = max(1, round(spec.width * factor)), max(1, round(spec.height * factor))
            log.warning("texture %s: %dx%d is larger than the profile's max_texture_size %d; downscaled to %dx%d", name, spec.width, spec.height, max_size, w, h)
            buf = oiio.ImageBufAlgo.resize(buf, roi=oiio.ROI(0, w, 0, h, 0, 1, 0, spec.nchannels))
        pixels = np.asarray(buf.get_pixels(oiio.FLOAT), np.float32)
        if buf.has_error or pixels.size == 0 or not np.all(np.isfinite(pixels)):
            log.warning("texture %s: cannot decode%s", name, why)
            return None
        wrap_meta = str(spec.getattribute("wrapmodes") or "")
        gamma = png_gamma(spec)
    finally:
        if tmp is not None:
            try:
                os.unlink(tmp)
            except OSError:
                pass
    if pixels.ndim == 2:
        pixels = pixels[:, :, None]
    pixels = pixels[..., :4]
    c = pixels.shape[2]
    if color_space == "sRGB" or (color_space not in ("raw", "sRGB") and auto_is_srgb(c, spec.format.basetype == oiio.UINT8, gamma)):
        n_color = 1 if c == 2 else min(c, 3)
        pixels = pixels.copy()
        pixels[..., :n_color] = srgb_to_linear(pixels[..., :n_color])
    modes = [_OIIO_WRAP.get(m.strip()) for m in wrap_meta.split(",")] if wrap_meta else []
    wrap = (modes[0], modes[-1]) if modes and all(modes) else None
    return Image(np.ascontiguousarray(pixels[::-1]), wrap)


def load_texture(resolved: str, color_space: str = "auto", display: str | None = None) -> Texture | None:
    """One file as a :class:`Texture` (no session cache, no scale/bias): the DomeLight's map reader."""
    image = read_image(resolved, color_space, display)
    return None if image is None else Texture(path=display or resolved, pixels=image.pixels)


def per_channel(values, channels: int, pad: float) -> np.ndarray:
    """A UsdUVTexture ``scale``/``bias`` (r, g, b, a) for an image of ``channels`` channels.

    One channel takes r; two (grey + alpha) take r and a; three take rgb; a
    shorter value is padded with ``pad`` (1 for scale, 0 for bias).
    """
    v = np.asarray(values, np.float32).reshape(-1)[:4]
    v = np.concatenate([v, np.full(4 - len(v), pad, np.float32)])
    return {1: v[[0]], 2: v[[0, 3]], 3: v[:3], 4: v}[channels]


class TextureCache:
    """Session-wide texture reads: each file decoded once, each scale/bias bake made once.

    ``max_size`` is the profile's ``max_texture_size`` (``None``: no limit).
    """

    def __init__(self, max_size: int | None = None):
        self.max_size = max_size
        self._images: dict[tuple, Image | None] = {}
        self._baked: dict[tuple, Texture] = {}
        self.reads = 0  # files actually read (tests count them)

    def image(self, resolved: str, color_space: str, display: str, why: str = "") -> Image | None:
        """The decoded file (read on first request; a file that cannot be read warns once, ending with ``why``)."""
        key = (resolved, color_space)
        if key not in self._images:
            self.reads += 1
            self._images[key] = read_image(resolved, color_space, display, self.max_size, why)
        return self._images[key]

    def texture(self, resolved: str, color_space: str, display: str, scale, bias, why: str = "") -> tuple[Texture, Image] | None:
        """The baked texture of a UsdUVTexture (and its decoded image), or ``None`` if the file is unusable."""
        image = self.image(resolved, color_space, display, why)
        if image is None:
            return None
        c = image.pixels.shape[2]
        s, b = per_channel(scale, c, 1.0), per_channel(bias, c, 0.0)
        key = (resolved, color_space, tuple(s.tolist()), tuple(b.tolist()))
        tex = self._baked.get(key)
        if tex is None:
            pixels = image.pixels if np.all(s == 1) and np.all(b == 0) else (image.pixels * s + b).astype(np.float32)
            tex = self._baked[key] = Texture(path=display, pixels=pixels)
        return tex, image


# --------------------------------------------------------------------------- sampling twin


def st_transform(st: np.ndarray, affine: np.ndarray | None) -> np.ndarray:
    """(N, 2) texture coordinates through a (2, 3) ``UsdTransform2d`` affine (twin of ``mesh.vert.glsl``)."""
    st = np.asarray(st, np.float64)
    if affine is None:
        return st
    a = np.asarray(affine, np.float64)
    return st @ a[:, :2].T + a[:, 2]


def _wrap_index(i: np.ndarray, size: int, mode: str) -> np.ndarray:
    """Texel indices through a wrap mode, as GL applies it to each bilinear tap (``black``: clamp, weighted by the shader)."""
    if mode == "repeat":
        return np.mod(i, size)
    if mode == "mirror":
        m = np.mod(i, 2 * size)
        return np.where(m < size, m, 2 * size - 1 - m)
    return np.clip(i, 0, size - 1)


def sample(tex: TextureInput, st: np.ndarray) -> np.ndarray:
    """(N, len(channels)) bilinear reads of ``tex`` at (N, 2) raw st, through its transform and wrap modes.

    The twin of ``mat_texel`` for magnified textures (mip level 0, ``GL_LINEAR``):
    taps at ``floor(uv * size - 0.5)`` and the next texel, each wrapped; ``black``
    is a transparent black border (GL's clamp-to-border, as Storm samples it):
    the clamped read times ``clip(min(uv, 1 - uv) * size + 0.5, 0, 1)`` on its
    axis, the weight of the footprint's taps inside the image.
    """
    uv = st_transform(st, tex.st)
    pixels = tex.texture.pixels
    h, w = pixels.shape[:2]
    taps, weights, keep = [], [], np.ones(len(uv))
    for axis, (mode, size) in enumerate(zip(tex.wrap, (w, h))):
        x = uv[:, axis] * size - 0.5
        i0 = np.floor(x)
        taps.append((_wrap_index(i0.astype(np.int64), size, mode), _wrap_index(i0.astype(np.int64) + 1, size, mode)))
        weights.append(x - i0)
        if mode == "black":
            keep *= np.clip(np.minimum(uv[:, axis], 1.0 - uv[:, axis]) * size + 0.5, 0.0, 1.0)
    (u0, u1), (v0, v1) = taps
    fu, fv = (f[:, None] for f in weights)
    texels = (pixels[v0, u0] * (1 - fu) + pixels[v0, u1] * fu) * (1 - fv) + (pixels[v1, u0] * (1 - fu) + pixels[v1, u1] * fu) * fv
    return texels[:, ["rgba".index(c) for c in tex.channels]] * keep[:, None]
