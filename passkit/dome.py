"""DomeLight lat-long conventions and the dome's frame (numpy twins of ``shaders/latlong.glsl``).

One convention for the dome's lighting (``plugins/shlight`` projects the map into SH) and
for the dome drawn behind the geometry (the ``shlight.dome`` pass), Storm's
(``hdSt/shaders/surfaceHelpers.glslfx`` ``ProjectToLatLong``, the map read with its top
row first): in the dome's own frame +Y is up, the image centre looks down +Z, a quarter of
the width left of the centre is +X. For a unit direction ``d`` (dome frame)::

    u = fract((atan2(d.z, d.x) + pi / 2) / (2 pi))     0 at the left edge
    v = acos(d.y) / pi                                0 at the top row (+Y)

passkit uploads images bottom row first, so the GL texture coordinate is ``(u, 1 - v)``.

The dome's frame maps its lat-long frame to passkit world space: the rotation of its world
matrix (scale and shear removed) and, for ``DomeLight_1``, the ``poleAxis`` turn.
"""

from __future__ import annotations

import math

import numpy as np
from pxr import Usd, UsdLux

__all__ = ["Z_POLE", "dome_frame", "latlong_direction", "latlong_uv", "nearest_rotation", "pole_rotation", "view_directions"]

#: the turn of DomeLight_1's ``poleAxis = "Z"`` (or ``"scene"`` on a Z-up stage): X by +90 degrees, dome +Y -> +Z
Z_POLE = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])


def latlong_uv(directions) -> np.ndarray:
    """``(..., 2)`` (u, v) of unit ``directions`` ``(..., 3)`` in the dome frame; v from the top row (file order)."""
    d = np.asarray(directions, np.float64)
    u = np.mod((np.arctan2(d[..., 2], d[..., 0]) + 0.5 * math.pi) / (2.0 * math.pi), 1.0)
    v = np.arccos(np.clip(d[..., 1], -1.0, 1.0)) / math.pi
    return np.stack([u, v], axis=-1)


def latlong_direction(uv) -> np.ndarray:
    """The unit dome-frame direction at lat-long ``(u, v)`` ``(..., 2)`` (v from the top): the inverse of :func:`latlong_uv`."""
    uv = np.asarray(uv, np.float64)
    phi = 2.0 * math.pi * uv[..., 0] - 0.5 * math.pi  # atan2(z, x)
    theta = math.pi * uv[..., 1]
    s = np.sin(theta)
    return np.stack([s * np.cos(phi), np.cos(theta), s * np.sin(phi)], axis=-1)


def nearest_rotation(m) -> np.ndarray:
    """The rotation nearest a 3x3 matrix (polar decomposition); a mirrored matrix keeps its mirror, scaled to unit
    determinant; a degenerate one (a zero scale) the nearest proper rotation; a non-finite one the identity."""
    m = np.asarray(m, np.float64)
    if not np.isfinite(m).all():
        return np.eye(3)
    u, _, vt = np.linalg.svd(m)
    r = u @ vt
    if np.linalg.det(r) < 0:
        det = abs(np.linalg.det(m))
        if det > 1e-12:
            return m / np.cbrt(det)
        u[:, -1] = -u[:, -1]
        r = u @ vt
    return r


def pole_rotation(prim: Usd.Prim, up_axis: str) -> np.ndarray:
    """DomeLight_1 ``poleAxis``: :data:`Z_POLE` for ``Z``, or ``scene`` on a Z-up stage; identity otherwise and for DomeLight
    (oriented by its xformOps only: a Z-up stage's dome authors ``rotateX 90`` itself)."""
    if not (hasattr(UsdLux, "DomeLight_1") and prim.IsA(UsdLux.DomeLight_1)):
        return np.eye(3)
    attr = prim.GetAttribute("poleAxis")
    pole = str(attr.Get()) if attr and attr.Get() else "scene"
    if pole == "Z" or (pole == "scene" and up_axis == "Z"):
        return Z_POLE.copy()
    return np.eye(3)


def dome_frame(world3, prim: Usd.Prim, up_axis: str) -> np.ndarray:
    """3x3 rotation from the dome's lat-long frame to passkit world space; ``world3`` the upper 3x3 of its passkit world matrix."""
    return nearest_rotation(world3) @ pole_rotation(prim, up_axis)


def view_directions(ndc, proj) -> np.ndarray:
    """Unit view-space directions the background shows at ``ndc`` ``(..., 2)`` for GL projection ``proj`` (4x4).

    Storm's sky dome: the point at ``ndc`` on the far plane, normalised (for an orthographic
    camera too). GLSL: ``normalize(view_position(ndc, far, ...))`` in ``latlong.glsl``.
    """
    p = np.asarray(proj, np.float64)
    ndc = np.asarray(ndc, np.float64)
    ones = np.ones(ndc.shape[:-1] + (1,))
    clip = np.concatenate([ndc, ones, ones], axis=-1)
    view = clip @ np.linalg.inv(p).T
    view = view[..., :3] / view[..., 3:4]
    return view / np.linalg.norm(view, axis=-1, keepdims=True)
