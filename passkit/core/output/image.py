"""Image output through OpenImageIO: display images, linear EXR with AOV layers, atomic writes.

* ``.png`` / ``.jpg`` / ``.tif``: the back buffer, 8-bit, display encoded.
  AOVs go to sibling files ``<stem>.<aov><suffix>``: each resource through
  the display view its pass declared (:mod:`passkit.display`; the
  renderer applies it), clamped to [0, 1].
* ``.exr``: the linear scene radiance (before exposure, both ``post.exposure``
  and the camera's UsdGeom exposure, and gamma) as ``R, G, B`` at the
  back-buffer size, and each AOV as a layer ``<aov>.R/G/B/A`` (``<aov>.Z``
  for one channel) with its raw values, resampled to that size with
  OpenImageIO when its resource is smaller. Channels are half float, except
  the layers named in ``full_float`` (depth buffers and ``rgba32f`` targets),
  which are 32-bit float: half precision steps by 1/2048 near depth 1.

Every file is written to a temporary name in the same folder and renamed
into place, so a failure never leaves a partial file. Metadata
(``passkit:profile``, ``passkit:pipeline``, ``passkit:scene``,
``passkit:time``, ``Software``) go into the file's header or text chunks.
"""

from __future__ import annotations

import os
import tempfile
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import OpenImageIO as oiio

from passkit._version import __version__
from passkit.errors import PasskitError

KINDS = {".png": "display", ".jpg": "display", ".jpeg": "display", ".tif": "display", ".tiff": "display", ".exr": "exr"}


def kind_of(path: str) -> str:
    suffix = Path(path).suffix.lower()
    if suffix not in KINDS:
        raise PasskitError(f"{path}: unsupported image type '{suffix or '(none)'}' (use .png, .jpg, .tif or .exr)")
    return KINDS[suffix]


def sibling(path: str, aov: str) -> str:
    p = Path(path)
    return str(p.with_name(f"{p.stem}.{aov}{p.suffix}"))


def _channel_names(prefix: str, count: int) -> list[str]:
    names = ["Z"] if count == 1 else ["R", "G", "B", "A"][:count]
    return [f"{prefix}.{n}" if prefix else n for n in names]


def _resize(pixels: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    h, w, c = pixels.shape
    if (w, h) == tuple(size):
        return pixels
    src = oiio.ImageBuf(oiio.ImageSpec(w, h, c, oiio.FLOAT))
    src.set_pixels(oiio.ROI(), np.ascontiguousarray(pixels, dtype=np.float32))
    dst = oiio.ImageBufAlgo.resize(src, roi=oiio.ROI(0, size[0], 0, size[1], 0, 1, 0, c))
    return dst.get_pixels(oiio.FLOAT).reshape(size[1], size[0], c)


@contextmanager
def atomic_path(path: str):
    """Yield a temporary path beside ``path`` (same suffix); rename it into place on success."""
    target = Path(path)
    folder = target.parent if str(target.parent) else Path(".")
    if not folder.is_dir():
        raise PasskitError(f"{path}: output folder {folder} does not exist")
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{target.stem}.", suffix=target.suffix, dir=folder)
    except OSError as err:
        raise PasskitError(f"{path}: cannot write: {err.strerror}") from None
    os.close(fd)
    try:
        yield tmp
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; the file gets what a plain open() would give
        os.replace(tmp, target)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_text_atomic(path: str, text: str) -> None:
    with atomic_path(path) as tmp:
        Path(tmp).write_text(text)


def _write(path: str, spec: oiio.ImageSpec, pixels: np.ndarray, meta: dict[str, str]) -> None:
    spec.attribute("Software", f"passkit {__version__}")
    for key, value in meta.items():
        spec.attribute(key, str(value))
    with atomic_path(path) as tmp:
        out = oiio.ImageOutput.create(tmp)
        if out is None or not out.open(tmp, spec):
            raise PasskitError(f"{path}: cannot write image: {oiio.geterror() or (out.geterror() if out else '')}")
        ok = out.write_image(pixels)
        err = out.geterror()
        out.close()
        if not ok:
            raise PasskitError(f"{path}: cannot write image: {err}")


def to_8bit(rgb: np.ndarray) -> np.ndarray:
    """Display-encoded floats in [0, 1] -> uint8, rounded: exactly what a display image file holds."""
    if rgb.dtype == np.uint8:
        return rgb
    return np.round(np.clip(rgb, 0.0, 1.0) * 255.0).astype(np.uint8)


#: PNG encoding for speed (frame sequences, matrix cells): zlib level 1 and the "sub" row filter encode a
#: 480x320 iphone_demo frame in 3.4 ms (level 2: 4.9 ms; level 6 with adaptive filters: 19.8 ms, in one run), files about
#: 45% larger than level 6's (6% larger than level 2's).
FAST_PNG = {"png:compressionLevel": 1, "png:filter": 16}


def write_display(path: str, rgb: np.ndarray, meta: dict[str, str], *, fast: bool = False) -> None:
    """8-bit display image from display-encoded (H, W, 3) floats in [0, 1] (or uint8), top row first.

    ``fast``: a PNG encoded as :data:`FAST_PNG` says (the same pixels, a bigger file) instead of zlib level 6.
    """
    h, w, c = rgb.shape
    spec = oiio.ImageSpec(w, h, c, oiio.UINT8)
    if fast:
        for key, value in FAST_PNG.items():
            spec.attribute(key, value)
    _write(path, spec, to_8bit(rgb), meta)


def encode_display(rgb: np.ndarray, meta: dict[str, str], suffix: str = ".png", *, fast: bool = False) -> bytes:
    """The bytes of the display image file :func:`write_display` would write (to send between processes)."""
    with tempfile.TemporaryDirectory(prefix="passkit-") as folder:
        path = os.path.join(folder, f"image{suffix}")
        write_display(path, rgb, meta, fast=fast)
        return Path(path).read_bytes()


def decode_8bit(data: bytes, what: str, suffix: str = ".png") -> np.ndarray:
    """(H, W, C) uint8 pixels of an encoded image; a file that does not decode is a PasskitError naming ``what``."""
    with tempfile.TemporaryDirectory(prefix="passkit-") as folder:
        path = os.path.join(folder, f"image{suffix}")
        Path(path).write_bytes(data)
        buf = oiio.ImageBuf(path)
        pixels = buf.get_pixels(oiio.UINT8) if not buf.has_error else None
        if buf.has_error or pixels is None:
            reason = next((ln.strip() for ln in buf.geterror().splitlines() if ln.strip()), "not an image")
            raise PasskitError(f"{what}: cannot read image: {reason}")
        spec = buf.spec()
        return pixels.reshape(spec.height, spec.width, spec.nchannels)


def write_exr(path: str, layers: dict[str, np.ndarray], size: tuple[int, int], meta: dict[str, str], full_float: tuple[str, ...] = ()) -> None:
    """EXR: layer ``""`` is the beauty (R, G, B); others become ``name.R`` ... channels (``full_float``: 32-bit)."""
    planes, names, formats = [], [], []
    for prefix, pixels in layers.items():
        pixels = _resize(np.asarray(pixels, np.float32), size)
        planes.append(pixels)
        names.extend(_channel_names(prefix, pixels.shape[2]))
        formats.extend([oiio.FLOAT if prefix in full_float else oiio.HALF] * pixels.shape[2])
    data = np.concatenate(planes, axis=2)
    spec = oiio.ImageSpec(size[0], size[1], data.shape[2], oiio.HALF)
    spec.channelnames = tuple(names)
    spec.channelformats = tuple(oiio.TypeDesc(f) for f in formats)
    spec.attribute("compression", "zip")
    _write(path, spec, data, meta)


def read_image(path: str) -> tuple[np.ndarray, oiio.ImageSpec]:
    """(pixels as (H, W, C) float32 top row first, spec) of any image OpenImageIO reads."""
    buf = oiio.ImageBuf(str(path))
    if buf.has_error:
        raise PasskitError(f"{path}: cannot read image: {buf.geterror()}")
    spec = buf.spec()
    return buf.get_pixels(oiio.FLOAT).reshape(spec.height, spec.width, spec.nchannels), spec
