"""Display views: how a graph resource becomes a picture a person can read (``--aov NAME`` as PNG/JPG/TIF).

The pass that creates a resource declares its view (``builder.create(name,
format, size, view=...)``); the graph records it and the renderer applies it
when it writes an AOV to a display file. An ``.exr`` always gets the raw
values, never the view. A view is

* the name of a built-in view (:data:`BUILTIN`):

  ``color``
      as stored: channels R, G, B (one channel as grey, two as R, G, 0).
      The default of a resource whose pass declares no view.
  ``radiance``
      linear radiance, the range encoding undone (an ``rgba8`` target holds
      ``radiance / LDR_RANGE``, :mod:`passkit.hdr`), clipped to [0, 1]
      and sRGB-encoded. No exposure, no tone mapping.
  ``normal``
      unit vectors in R, G, B shown as ``n * 0.5 + 0.5``; an ``rgba8`` target
      already holds ``n * 0.5 + 0.5`` and is decoded first. A texel whose
      vector is not unit (``| |n| - 1 | > 0.25``, e.g. the cleared 0) is
      background and shown black.
  ``depth``
      a depth buffer of the camera's perspective projection: linear view depth
      (:func:`passkit.depth.linear_depth`), normalised over the scene's
      depth range (:attr:`ViewInfo.depth_range`), 0 (black) at its near end,
      1 (white) at its far end and where nothing was drawn (stored depth 1).
  ``mask``
      channel R as grey (a shadow mask: 1 = lit, white).

* or a callable ``view(pixels, info) -> rgb``: ``pixels`` is the resource as
  read back, ``(H, W, C)`` float32, top row first (``rgba8`` as [0, 1],
  float formats as stored, depth formats as one channel in [0, 1]); ``info``
  a :class:`ViewInfo`; the result ``(H, W, 3)`` display-encoded values
  (clipped to [0, 1] and quantised to 8 bits by the writer). Plugins supply
  numpy twins of their encodings this way (``passkit_lpp.display``,
  ``passkit_csm.display``); :class:`StoredRadiance` is the ``radiance`` view
  of a target with a storage scale only its pass knows.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Callable, Union

import numpy as np

from passkit.color import srgb_encode
from passkit.depth import linear_depth
from passkit.hdr import LDR_RANGE
from passkit.errors import PasskitError

if TYPE_CHECKING:  # pragma: no cover
    from passkit.profile_view import ProfileView as Profile
    from passkit.model import Scene

#: ``| |n| - 1 |`` above which a texel of a ``normal`` view is background
UNIT_TOLERANCE = 0.25


@dataclass(frozen=True)
class ViewInfo:
    """What a view may know besides the pixels.

    ``near``/``far``: the camera's clipping planes, metres of view depth;
    ``projection``: the camera's OpenGL projection (4x4, column-vector) at the
    back buffer's aspect, the one every pass draws with; ``bounds``: the
    scene's world box (min, max), metres; ``depth_range``: that box as seen
    by the camera, the (nearest, farthest) view depth of its corners clamped
    to [near, far] (``(near, far)`` for an empty box).
    """

    format: str
    profile: "Profile"
    near: float
    far: float
    projection: np.ndarray
    bounds: np.ndarray
    depth_range: tuple[float, float]

    @classmethod
    def of(cls, format: str, profile: "Profile", scene: "Scene") -> "ViewInfo":
        cam = scene.camera
        w, h = profile.backbuffer
        return cls(format, profile, cam.near, cam.far, cam.projection(w / h), np.asarray(scene.bounds, np.float64),
                   bounds_depth_range(cam.view, scene.bounds, cam.near, cam.far))


View = Union[str, Callable[[np.ndarray, ViewInfo], np.ndarray]]


def bounds_depth_range(view: np.ndarray, bounds, near: float, far: float) -> tuple[float, float]:
    """(nearest, farthest) positive view depth of the corners of the world box ``bounds``, within [near, far]."""
    lo, hi = np.asarray(bounds, np.float64)
    corners = np.array([[x, y, z, 1.0] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    depth = -(corners @ np.asarray(view, np.float64).T)[:, 2]
    first, last = max(float(depth.min()), near), min(float(depth.max()), far)
    return (first, last) if last > first else (near, far)


def grey(values) -> np.ndarray:
    """(H, W) -> (H, W, 3) grey."""
    return np.repeat(np.asarray(values, np.float64)[..., None], 3, axis=-1)


def color(pixels: np.ndarray, info: ViewInfo) -> np.ndarray:
    c = pixels.shape[2]
    if c == 1:
        return grey(pixels[..., 0])
    if c == 2:
        return np.dstack([pixels, np.zeros_like(pixels[..., :1])])
    return pixels[..., :3]


def radiance_display(rgb, scale: float = 1.0) -> np.ndarray:
    """sRGB-encoded ``rgb * scale`` (linear radiance after undoing a storage scale), clipped to [0, 1]."""
    return srgb_encode(np.asarray(rgb, np.float64) * scale)


def radiance(pixels: np.ndarray, info: ViewInfo) -> np.ndarray:
    return radiance_display(pixels[..., :3], LDR_RANGE if info.format == "rgba8" else 1.0)


@dataclass(frozen=True)
class StoredRadiance:
    """The ``radiance`` view of a target that holds ``radiance * store``, ``store`` fixed by its pass at setup."""

    store: float

    def __call__(self, pixels: np.ndarray, info: ViewInfo) -> np.ndarray:
        return radiance_display(pixels[..., :3], 1.0 / self.store)


def normal_display(n, background=None) -> np.ndarray:
    """Unit vectors ``n`` (..., 3) as ``n * 0.5 + 0.5``; black where not unit or where ``background`` is true."""
    n = np.asarray(n, np.float64)
    off = np.abs(np.linalg.norm(n, axis=-1) - 1.0) > UNIT_TOLERANCE
    if background is not None:
        off |= np.asarray(background, bool)
    return np.where(off[..., None], 0.0, n * 0.5 + 0.5)


def normal(pixels: np.ndarray, info: ViewInfo) -> np.ndarray:
    n = pixels[..., :3].astype(np.float64)
    return normal_display(n * 2.0 - 1.0 if info.format == "rgba8" else n)


def view_depth_display(z, depth_range: tuple[float, float], background=None) -> np.ndarray:
    """Positive view depth ``z`` normalised over ``depth_range`` as grey; white where ``background``."""
    first, last = depth_range
    t = np.clip((np.asarray(z, np.float64) - first) / (last - first), 0.0, 1.0)
    if background is not None:
        t = np.where(background, 1.0, t)
    return grey(t)


def depth(pixels: np.ndarray, info: ViewInfo) -> np.ndarray:
    d = pixels[..., 0].astype(np.float64)
    return view_depth_display(linear_depth(d, info.projection), info.depth_range, d >= 1.0)


def mask(pixels: np.ndarray, info: ViewInfo) -> np.ndarray:
    return grey(pixels[..., 0])


BUILTIN: dict[str, Callable[[np.ndarray, ViewInfo], np.ndarray]] = {
    "color": color, "radiance": radiance, "normal": normal, "depth": depth, "mask": mask,
}


def check_view(view: View, pass_name: str, resource: str) -> View:
    """``view`` if it is a built-in name or a callable; else a :class:`PasskitError` naming the pass."""
    if callable(view) or view in BUILTIN:
        return view
    raise PasskitError(f"pass '{pass_name}' creates resource '{resource}' with unknown view {view!r} "
                       f"(built-in views: {', '.join(BUILTIN)}; or a callable (pixels, info) -> rgb)")


def describe(view: View) -> str:
    """The view's name, or ``module.function`` of a callable (``passkit graph``)."""
    if isinstance(view, str):
        return view
    if hasattr(view, "__qualname__"):
        return f"{view.__module__}.{view.__qualname__}"
    return repr(view)


def apply(view: View, pixels: np.ndarray, info: ViewInfo, *, pass_name: str, resource: str) -> np.ndarray:
    """The display picture of ``pixels``: (H, W, 3) in [0, 1].

    A callable that fails or returns another shape is reported naming the pass
    and the resource (a plugin's bug, one line).
    """
    fn = BUILTIN[view] if isinstance(view, str) else view
    try:
        rgb = np.asarray(fn(pixels, info), np.float64)
    except Exception as err:
        raise PasskitError(f"pass '{pass_name}': view {describe(view)} of resource '{resource}' failed: {type(err).__name__}: {err}") from err
    if rgb.shape != (*pixels.shape[:2], 3):
        raise PasskitError(f"pass '{pass_name}': view {describe(view)} of resource '{resource}' returned shape {rgb.shape}, "
                           f"expected {(*pixels.shape[:2], 3)}")
    return np.clip(np.nan_to_num(rgb, nan=0.0), 0.0, 1.0)
