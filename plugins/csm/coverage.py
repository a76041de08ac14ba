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


#: the 12 edges of a box, as pairs of corner indices (corner i has bits x, y, z: aabb_corners' order)
EDGES = np.array([(i, i | bit) for i in range(8) for bit in (1, 2, 4) if not i & bit])


def covered_rect(corners: np.ndarray, view_proj: np.ndarray, size: tuple[int, int]) -> tuple[int, int, int, int]:
    """The pixel rectangle of a ``size`` (width, height) target that holds every pixel the boxes can cover.

    ``corners``: (N, 8, 4) homogeneous box corners (:func:`passkit_csm.cascades.aabb_corners`).
    Each box is cut at the near clip plane (``z + w >= 0`` in clip space), as the rasteriser
    clips what it draws: what is left is bounded by its corners in front of the plane and the
    points where its edges cross it, all at ``w > 0``. The bounds of those points' projections
    are rounded outward, widened by :data:`MARGIN` pixels and clamped to the target; with
    nothing in front of the near plane, or every box wholly beyond one side of the frustum,
    the rectangle is empty (width and height 0).
    """
    width, height = size
    corners = np.asarray(corners, np.float64).reshape(-1, 8, 4)
    clip = corners @ np.asarray(view_proj, np.float64).T
    w = clip[..., 3:4]
    clip = clip[~np.any(np.all(clip[..., :3] > w, axis=1) | np.all(clip[..., :3] < -w, axis=1), axis=1)]
    near = clip[..., 2] + clip[..., 3]  # >= 0 in front of the near plane
    a, b = clip[:, EDGES[:, 0]], clip[:, EDGES[:, 1]]  # (N, 12, 4)
    da, db = near[:, EDGES[:, 0]], near[:, EDGES[:, 1]]
    crosses = (da < 0) != (db < 0)
    t = np.where(crosses, da / np.where(crosses, da - db, 1.0), 0.0)
    points = np.concatenate([clip, a + t[..., None] * (b - a)], axis=1).reshape(-1, 4)
    keep = np.concatenate([near >= 0, crosses], axis=1).ravel() & (points[:, 3] > 1e-12)
    if not keep.any():
        return (0, 0, 0, 0)
    ndc = points[keep, :2] / points[keep, 3:4]
    lo = (ndc.min(axis=0) * 0.5 + 0.5) * (width, height)
    hi = (ndc.max(axis=0) * 0.5 + 0.5) * (width, height)
    x0, y0 = (int(np.clip(np.floor(v) - MARGIN, 0, n)) for v, n in zip(lo, (width, height)))
    x1, y1 = (int(np.clip(np.ceil(v) + MARGIN, 0, n)) for v, n in zip(hi, (width, height)))
    return (x0, y0, max(x1 - x0, 0), max(y1 - y0, 0))
