"""Batched joint-pose maths for the foot IK modifier: every joint of every rig in one numpy call per step.

Matrices follow USD's **row-vector** convention (``Gf.Matrix4d``, ``Vt.Matrix4dArray``): a point
``p`` (a row) maps to ``p @ M``, the translation is row 3, and a joint's world matrix is
``local @ parent_world``. Float64 throughout; lengths in whatever units the matrices carry
(the modifier works in passkit world: right-handed, +Y up, metres).
"""

from __future__ import annotations

import numpy as np

from passkit.vectors import LEVI_CIVITA, cross, dot, norm

__all__ = ["JointLevels", "shortest_arc", "local_from_world"]

_TINY = 1e-12
_EYE3 = np.eye(3)
_MINUS_EYE3 = -np.eye(3)


def shortest_arc(a, b) -> np.ndarray:
    """The shortest-arc rotations taking each direction ``a`` onto ``b``: (N, 3, 3), row-vector form.

    ``a``, ``b`` are (N, 3) (or (3,), broadcast); ``(a / |a|) @ R = b / |b|``. The rotation is
    about ``a x b`` by the angle between them (Rodrigues: with ``k`` the unit axis, ``K`` its
    cross-product matrix, ``s = |a x b|``, ``c = a.b`` of the unit vectors, the column-vector
    rotation is ``I + s K + (1 - c) K^2``; this returns its transpose). Degenerate cases: a zero
    ``a`` or ``b``, or ``a`` along ``b`` (``s < 1e-12``, ``c > 0``): identity; ``a`` opposite
    ``b``: the half turn ``2 p p^T - I`` about the world axis least aligned with ``a``,
    orthogonalised to ``p``.
    """
    a = np.asarray(a, np.float64)
    b = np.asarray(b, np.float64)
    if a.shape != b.shape:
        a, b = np.broadcast_arrays(a, b)
    a = a.reshape(-1, 3)
    b = b.reshape(-1, 3)
    na, nb = norm(a), norm(b)
    with np.errstate(divide="ignore", invalid="ignore"):
        a = a / na[:, None]
        b = b / nb[:, None]
        axis = cross(a, b)
        s = norm(axis)
        skew = np.einsum("ijk,nj->nik", LEVI_CIVITA, axis / s[:, None])  # K (column form): K v = k x v, k the unit axis
    c = np.minimum(np.maximum(dot(a, b), -1.0), 1.0)
    rot = _EYE3 + s[:, None, None] * skew + (1.0 - c)[:, None, None] * (skew @ skew)
    degenerate = (na < _TINY) | (nb < _TINY) | (s < _TINY)
    if degenerate.any():
        keep = (na < _TINY) | (nb < _TINY) | (c > 0)
        rot[degenerate & keep] = _EYE3
        flip = degenerate & ~keep
        if flip.any():
            e = _EYE3[np.argmin(np.abs(a[flip]), axis=1)]
            p = e - dot(e, a[flip])[:, None] * a[flip]
            p = p / norm(p)[:, None]
            rot[flip] = 2.0 * p[:, :, None] * p[:, None, :] + _MINUS_EYE3
    return rot.transpose(0, 2, 1)


def local_from_world(world: np.ndarray, parent_world: np.ndarray) -> np.ndarray:
    """The local matrices that give joints ``world`` under ``parent_world`` (both (N, 4, 4)): ``world @ inv(parent_world)``."""
    return world @ np.linalg.inv(parent_world)


class JointLevels:
    """World matrices of a forest of joints, one batched matmul per depth level.

    Slots ``0 .. roots - 1`` hold root matrices (a rig's skeleton-to-world); the joint slots
    after them are sorted by depth, so each level is a contiguous run ``[start, stop)`` whose
    parents (``parent[start:stop]``, slot indices) all lie in earlier runs or the roots.
    """

    def __init__(self, roots: int, parent: np.ndarray, depth: np.ndarray):
        """``parent``: (S,) slot of each slot's parent (ignored for the roots); ``depth``: (S,), non-decreasing after the roots."""
        self.roots = roots
        self.parent = np.asarray(parent, np.int64)
        depth = np.asarray(depth, np.int64)
        if np.any(np.diff(depth[roots:]) < 0):
            raise ValueError("joint slots must be sorted by depth")
        bounds = np.flatnonzero(np.diff(depth[roots:])) + 1 + roots
        starts = np.concatenate([[roots], bounds]) if len(depth) > roots else np.zeros(0, np.int64)
        stops = np.concatenate([bounds, [len(depth)]]) if len(depth) > roots else np.zeros(0, np.int64)
        self.levels = [(int(a), int(b), self.parent[a:b]) for a, b in zip(starts, stops)]
        self.level_of = np.full(len(depth), -1, np.int64)  # slot -> index in levels (-1: a root)
        for n, (a, b, _) in enumerate(self.levels):
            self.level_of[a:b] = n

    def concat(self, local: np.ndarray, world: np.ndarray, first: int = 0) -> np.ndarray:
        """Fill ``world[roots:]`` with ``local @ world[parent]``, level by level from level ``first`` (the
        levels before it, and ``world[:roots]``, are taken as given); returns ``world``."""
        for start, stop, parents in self.levels[first:]:
            np.matmul(local[start:stop], world[parents], out=world[start:stop])
        return world

