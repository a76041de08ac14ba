"""The part of the screen the screen-space shadow passes must shade: where the scene's meshes can be.

Pixels outside the screen rectangle of every mesh's world box hold nothing (scene depth 0),
and what ``csm.mask`` and ``csm.blur`` write there is known without a lookup: lit (R = 1)
with packed depth 0 (:data:`NOTHING`). Those passes clear to it and draw only inside
:func:`covered_rect` (a scissor), so the sky costs no shadow lookups.

Conventions: boxes are world-space (min, max) pairs, ``view_proj`` maps world to clip space
(column vectors), a rectangle is ``(x, y, width, height)`` in pixels of the target with the
origin at its bottom left (GL window coordinates).
"""

from __future__ import annotations

import numpy as np


#: the mask and blur output where nothing was drawn: lit, packed depth 0 (what shadow_mask.frag.glsl writes there)
NOTHING = (1.0, 0.0, 0.0, 0.0)
MARGIN = 1  # pixels added on every side, past the rounding outward


def covered_rect(corners: np.ndarray, view_proj: np.ndarray, size: tuple[int, int]) -> tuple[int, int, int, int]:
    """The pixel rectangle of a ``size`` (width, height) target that holds every pixel the boxes can cover.

    ``corners``: (N, 8, 4) homogeneous box corners (:func:`passkit_csm.cascades.aabb_corners`).
    Boxes wholly beyond one clip plane are left out; a kept box with a corner at or behind the
    camera plane (clip w <= 0) may cover any pixel, so the rectangle is then the whole target.
    The projected corners' bounds are rounded outward and widened by :data:`MARGIN` pixels, then
    clamped to the target; with no box kept the rectangle is empty (width and height 0).
    """
    width, height = size
    corners = np.asarray(corners, np.float64).reshape(-1, 8, 4)
    clip = corners @ np.asarray(view_proj, np.float64).T
    w = clip[..., 3:4]
    clip = clip[~np.any(np.all(clip[..., :3] > w, axis=1) | np.all(clip[..., :3] < -w, axis=1), axis=1)]
    if not len(clip):
        return (0, 0, 0, 0)
    w = clip[..., 3]
    if np.any(w <= 1e-9):
        return (0, 0, width, height)
    ndc = clip[..., :2] / w[..., None]
    lo = (ndc.reshape(-1, 2).min(axis=0) * 0.5 + 0.5) * (width, height)
    hi = (ndc.reshape(-1, 2).max(axis=0) * 0.5 + 0.5) * (width, height)
    x0, y0 = (int(np.clip(np.floor(v) - MARGIN, 0, n)) for v, n in zip(lo, (width, height)))
    x1, y1 = (int(np.clip(np.ceil(v) + MARGIN, 0, n)) for v, n in zip(hi, (width, height)))
    return (x0, y0, max(x1 - x0, 0), max(y1 - y0, 0))
