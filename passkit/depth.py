"""numpy twins of ``shaders/position.glsl``: view-space position from depth, and the eye.

Projection ``P`` is OpenGL's (column-vector, clip z in [-w, w]) and one of the two
kinds a camera makes (:meth:`passkit.model.Camera.projection`):
perspective (``glFrustum``: last row ``(0, 0, -1, 0)``, ``P[0][3] = P[1][3] = 0``) or
orthographic (``glOrtho``: last row ``(0, 0, 0, 1)``, ``P[0][2] = P[1][2] = 0``).
View space looks down -Z, so visible points have negative ``z`` and positive
*view depth* ``D = -z``. With ``w(D) = P[3][3] - P[3][2] D``, the clip ``w`` of a
point at view depth ``D`` (``D`` for perspective, 1 for orthographic):

* ``z_ndc = 2 d - 1`` for a depth-buffer value ``d``; ``D = (P[2][3] - z_ndc P[3][3]) / (P[2][2] - z_ndc P[3][2])``;
* ``x = (x_ndc + P[0][2] - P[0][3]) / P[0][0] * w(D)`` (and ``y`` with row 1), ``z = -D``;
* the eye, in homogeneous view coordinates, is ``(0, 0, P[3][3], -P[3][2])``: the origin
  for perspective, the point at infinity along +Z for orthographic.
"""

from __future__ import annotations

import numpy as np

__all__ = ["linear_depth", "projection_uniforms", "view_eye", "view_position"]

_PERSPECTIVE_W = (0.0, 0.0, -1.0, 0.0)
_ORTHOGRAPHIC_W = (0.0, 0.0, 0.0, 1.0)


def _checked(proj: np.ndarray) -> np.ndarray:
    p = np.asarray(proj, dtype=np.float64)
    perspective = np.array_equal(p[3], _PERSPECTIVE_W) and p[0, 3] == 0 and p[1, 3] == 0
    orthographic = np.array_equal(p[3], _ORTHOGRAPHIC_W) and p[0, 2] == 0 and p[1, 2] == 0
    if not (perspective or orthographic) or p[0, 1] or p[1, 0] or p[2, 0] or p[2, 1]:
        raise ValueError(f"not a glFrustum or glOrtho projection:\n{p}")
    return p


def projection_uniforms(proj: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(``u_proj_depth``, ``u_proj_ray``) of ``position.glsl`` for projection ``proj``.

    ``u_proj_depth = (P[2][2], P[2][3], P[3][2], P[3][3])``;
    ``u_proj_ray = (1 / P[0][0], 1 / P[1][1], P[0][2] - P[0][3], P[1][2] - P[1][3])``
    (one of each pair of shifts is 0 for either kind of projection).
    """
    p = _checked(proj)
    depth = np.array([p[2, 2], p[2, 3], p[3, 2], p[3, 3]], np.float32)
    ray = np.array([1.0 / p[0, 0], 1.0 / p[1, 1], p[0, 2] - p[0, 3], p[1, 2] - p[1, 3]], np.float32)
    return depth, ray


def linear_depth(d, proj: np.ndarray):
    """Positive view depth from depth-buffer values ``d`` in [0, 1]."""
    p = _checked(proj)
    z_ndc = 2.0 * np.asarray(d, dtype=np.float64) - 1.0
    return (p[2, 3] - z_ndc * p[3, 3]) / (p[2, 2] - z_ndc * p[3, 2])


def view_position(ndc_xy, depth, proj: np.ndarray):
    """View-space positions at ``ndc_xy`` (..., 2) with positive view depth ``depth`` (...)."""
    p = _checked(proj)
    ndc = np.asarray(ndc_xy, dtype=np.float64)
    depth = np.asarray(depth, dtype=np.float64)
    w = p[3, 3] - p[3, 2] * depth
    x = (ndc[..., 0] + p[0, 2] - p[0, 3]) / p[0, 0] * w
    y = (ndc[..., 1] + p[1, 2] - p[1, 3]) / p[1, 1] * w
    return np.stack(np.broadcast_arrays(x, y, -depth), -1)


def view_eye(proj: np.ndarray) -> np.ndarray:
    """(4,) the eye in homogeneous view coordinates: ``(0, 0, 0, 1)`` perspective, ``(0, 0, 1, 0)`` orthographic."""
    p = _checked(proj)
    return np.array([0.0, 0.0, p[3, 3], -p[3, 2]])
