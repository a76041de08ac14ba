"""View-frustum culling of draws: a mesh's world box against the clip planes of a view-projection.

Boxes are ``(N, 2, 3)`` (min, max) in world units; ``view_proj`` maps world to clip
space (column vectors, GL's ``-w <= x, y, z <= w``). A box is outside when all eight
corners lie beyond one and the same clip plane. The test is conservative (a box outside
the frustum near one of its edges, beyond no single plane, is kept and drawn), so culling
never removes a visible pixel. ``scene.frustum_culling`` turns it off for comparison.
"""

from __future__ import annotations

import numpy as np

from passkit.passes import Setting

SETTINGS = (
    Setting(
        "scene.frustum_culling",
        True,
        "Skip the draws of meshes (and of instanced copies) whose world box lies wholly outside the view frustum, in every camera pass "
        "(G-buffer, material, forward shading, blended surfaces): a box test per draw that never removes a visible pixel. "
        "false: every mesh is drawn (shadow casters are culled per cascade either way).",
        kind=bool,
    ),
)


def box_corners(boxes: np.ndarray) -> np.ndarray:
    """(N, 8, 4) homogeneous corners of (N, 2, 3) (min, max) boxes."""
    boxes = np.asarray(boxes, np.float64).reshape(-1, 2, 3)
    pick = np.array([[i >> 2 & 1, i >> 1 & 1, i & 1] for i in range(8)], bool)
    corners = np.where(pick[None], boxes[:, 1:2, :], boxes[:, 0:1, :])
    return np.concatenate([corners, np.ones(corners.shape[:2] + (1,))], axis=-1)


def outside_frustum(corners: np.ndarray, view_proj: np.ndarray) -> np.ndarray:
    """(N,) bool: boxes (their :func:`box_corners`) wholly outside one clip plane of ``view_proj``."""
    clip = corners @ np.asarray(view_proj, dtype=np.float64).T
    w = clip[..., 3:4]
    return np.any(np.all(clip[..., :3] > w, axis=1) | np.all(clip[..., :3] < -w, axis=1), axis=1)
