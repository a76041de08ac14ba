"""numpy twins of ``shaders/depth_pack.glsl``: a depth in RGBA8 on profiles without depth textures.

* ``pack_depth(d)``: ``e = fract(d * (1, 255, 255^2, 255^3)); e -= e.yzww * (1/255, 1/255, 1/255, 0)``;
  ``unpack_depth(e) = dot(e, (1, 1/255, 1/255^2, 1/255^3))``, for ``d`` in [0, 1).
* ``pack_unit3`` / ``unpack_unit3``: the same in three channels (24 bits), the view
  depth the shadow mask carries in G, B, A beside the lit fraction in R.

Stored in 8-bit channels, the packed value is exact to about 255^-4 (four
channels) or 255^-3 (three); the GPU rounds each channel to the nearest k/255.
"""

from __future__ import annotations

import numpy as np

__all__ = ["pack_depth", "pack_unit3", "unpack_depth", "unpack_unit3"]

_SCALE4 = np.array([1.0, 255.0, 255.0**2, 255.0**3])


def pack_depth(d) -> np.ndarray:
    """(...,) depths in [0, 1) -> (..., 4) channel values in [0, 1)."""
    e = np.modf(np.asarray(d, np.float64)[..., None] * _SCALE4)[0]
    return e - np.concatenate([e[..., 1:], e[..., 3:]], axis=-1) * np.array([1 / 255, 1 / 255, 1 / 255, 0.0])


def unpack_depth(e) -> np.ndarray:
    return np.asarray(e, np.float64)[..., :4] @ (1.0 / _SCALE4)


def pack_unit3(x) -> np.ndarray:
    e = np.modf(np.asarray(x, np.float64)[..., None] * _SCALE4[:3])[0]
    return e - np.concatenate([e[..., 1:], e[..., 2:]], axis=-1) * np.array([1 / 255, 1 / 255, 0.0])


def unpack_unit3(e) -> np.ndarray:
    return np.asarray(e, np.float64)[..., :3] @ (1.0 / _SCALE4[:3])
