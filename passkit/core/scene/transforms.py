"""Normal matrices for every world matrix a mesh can be drawn under, singular ones included (numpy).

Conventions: column-vector 4x4 matrices (``passkit.model``: ``world @ [p, 1]``); a normal ``n`` goes to
``N @ n``, normalised by the shaders afterwards (``mesh.vert.glsl`` passes ``u_normal_matrix * a_normal``,
``material.glsl`` normalises), so a normal matrix's overall scale is free.
"""

from __future__ import annotations

import numpy as np

#: a 3x3 part whose |det| is at most this times its largest entry cubed is singular (rank < 3)
SINGULAR_DET = 1e-12


def normal_matrices(models: np.ndarray) -> np.ndarray:
    """(N, 3, 3) normal matrices of (N, 4, 4) column-vector model matrices: the inverse transpose of each 3x3
    part, where that is invertible; else its cofactor matrix scaled to a largest entry of 1.

    The cofactor matrix is the inverse transpose times the determinant, so it is defined for singular matrices
    too: a matrix of rank 2 (a shear or scale that flattens the mesh onto a plane) maps every normal onto that
    plane's normal, as the flattened surface has; rank 1 or 0 (a line, a point: no surface left) gives zeros.
    The shaders normalise the transformed normal, so the scale is free. Rows ``C[i] = A[j] x A[k]``.
    """
    a = np.asarray(models, np.float64)[:, :3, :3]
    cof = cofactors(a)
    det = np.einsum("nj,nj->n", a[:, 0], cof[:, 0])
    scale = np.abs(a).max(axis=(1, 2))
    invertible = np.isfinite(det) & (np.abs(det) > SINGULAR_DET * scale**3) & (scale > 0.0)
    if invertible.all():  # the usual case: the inverse transpose of every one
        return cof / det[:, None, None]
    out = np.zeros_like(cof)
    out[invertible] = cof[invertible] / det[invertible, None, None]
    rest = ~invertible & np.isfinite(cof).all(axis=(1, 2))
    size = np.abs(cof[rest]).max(axis=(1, 2))
    keep = size > 1e-300
    rows = np.flatnonzero(rest)[keep]
    out[rows] = cof[rows] / size[keep, None, None]
    return out


#: rows (and, within a row, components) j and k of the cross products ``C[i] = A[j] x A[k]``, for i = 0, 1, 2
_NEXT, _AFTER = [1, 2, 0], [2, 0, 1]


def cofactors(a: np.ndarray) -> np.ndarray:
    """(N, 3, 3) cofactor matrices of (N, 3, 3) float64 matrices: rows ``C[i] = A[j] x A[k]`` ((i, j, k) cyclic).

    All nine components in one product and one difference of index-permuted arrays, each computed as
    ``np.cross`` computes it (``x[j] * y[k] - x[k] * y[j]``: the same numbers, signed zeros included),
    in a few numpy calls instead of ``np.cross``'s dozens (a frame's handful of moved meshes).
    """
    x, y = a[:, _NEXT], a[:, _AFTER]
    # C order, as np.stack gives: the determinant's einsum sums in an order that depends on the strides
    return np.ascontiguousarray(x[..., _NEXT] * y[..., _AFTER] - x[..., _AFTER] * y[..., _NEXT])


def normal_matrix(model: np.ndarray) -> np.ndarray:
    """The normal matrix of one model matrix (:func:`normal_matrices`): the inverse transpose of its 3x3 part, the
    flattening plane's normal for a singular one of rank 2, zeros for rank 1 or 0 (a copy scaled to nothing, drawn as
    degenerate triangles: nothing; a sequence frame whose animated scale passes through zero does not fail)."""
    return normal_matrices(np.asarray(model, np.float64)[None])[0]
