"""Vector helpers for arrays of a few rows: dot products, lengths and cross products over the last axis.

Per-frame ray queries (:mod:`passkit.terrain`) and foot IK handle a handful of
rays and legs, so each numpy call costs far more than its arithmetic; these
take one call where numpy's own (``np.cross``, ``np.linalg.norm``) take
several, with the same numbers (the Levi-Civita sum adds exact zeros to
``a1 b2 - a2 b1``). Inputs are ``(..., 3)`` arrays (any length for
:func:`dot` and :func:`norm`); results drop (or, for :func:`cross`, keep) the
last axis.
"""

from __future__ import annotations

import numpy as np

__all__ = ["LEVI_CIVITA", "cross", "dot", "norm"]

#: the Levi-Civita symbol: (a x b)_i = eps_ijk a_j b_k
LEVI_CIVITA = np.zeros((3, 3, 3))
LEVI_CIVITA[0, 1, 2] = LEVI_CIVITA[1, 2, 0] = LEVI_CIVITA[2, 0, 1] = 1.0
LEVI_CIVITA[0, 2, 1] = LEVI_CIVITA[2, 1, 0] = LEVI_CIVITA[1, 0, 2] = -1.0


def _einsum_dot(a, b):
    return np.einsum("...i,...i->...", a, b)


#: dot product over the last axis (numpy >= 2's gufunc; one einsum before)
dot = getattr(np, "vecdot", _einsum_dot)


def norm(v):
    """Euclidean length over the last axis."""
    return np.sqrt(dot(v, v))


def cross(a, b):
    """Cross product over the last axis (one einsum call for a few rows; ``np.cross`` beyond, where it is faster)."""
    if np.size(a) > 300:
        return np.cross(a, b)
    return np.einsum("ijk,...j,...k->...i", LEVI_CIVITA, a, b)
