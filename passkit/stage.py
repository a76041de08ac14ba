"""Stage space for plugins: the up axis and units that map a stage into passkit world space, and prim ancestry.

* :func:`stage_up_axis_matrix` is the 4x4 that maps stage space to passkit
  world space (+Y up, metres); :func:`stage_up_axis`, :func:`stage_meters_per_unit`.
* :func:`prim_and_ancestors` and :func:`transform_might_vary`: a prim's chain up
  to the root, and whether its world transform can change over time.

Opening stages is the renderer's (:mod:`passkit.core.scene.stage_file`).
"""

from __future__ import annotations

import logging

import numpy as np
from pxr import Usd, UsdGeom

__all__ = ["prim_and_ancestors", "stage_meters_per_unit", "stage_up_axis", "stage_up_axis_matrix", "transform_might_vary"]

log = logging.getLogger("passkit")


# ---------------------------------------------------------------------------
# Up axis and units
# ---------------------------------------------------------------------------

# Z-up -> Y-up, right-handed: rotate -90 degrees about X, (x, y, z) -> (x, z, -y).
_Z_UP_TO_Y_UP = np.array(
    [
        [1.0, 0.0, 0.0, 0.0],
        [0.0, 0.0, 1.0, 0.0],
        [0.0, -1.0, 0.0, 0.0],
        [0.0, 0.0, 0.0, 1.0],
    ]
)


def stage_up_axis(stage: Usd.Stage) -> str:
    """The stage's up axis, ``"Y"`` or ``"Z"``; anything else warns and is taken as Y (USD's fallback)."""
    axis = stage.GetMetadata("upAxis") if stage.HasAuthoredMetadata("upAxis") else UsdGeom.GetFallbackUpAxis()
    axis = str(axis)
    if axis not in ("Y", "Z"):
        log.warning(
            "%s: upAxis %r is not Y or Z; treating it as Y", stage.GetRootLayer().identifier, axis
        )
        return "Y"
    return axis


def stage_meters_per_unit(stage: Usd.Stage) -> float:
    mpu = float(UsdGeom.GetStageMetersPerUnit(stage))
    if not np.isfinite(mpu) or mpu <= 0:
        log.warning("%s: metersPerUnit %r is not positive; using 0.01", stage.GetRootLayer().identifier, mpu)
        return 0.01
    return mpu


def stage_up_axis_matrix(stage: Usd.Stage) -> np.ndarray:
    """4x4 (column-vector) matrix from stage space to passkit world space.

    Z-up stages are rotated -90 degrees about X, so stage +Z becomes world +Y
    and stage +Y becomes world -Z (still right-handed); then everything is
    scaled by ``metersPerUnit``. Y-up stages are only scaled.
    """
    m = np.eye(4)
    if stage_up_axis(stage) == "Z":
        m = _Z_UP_TO_Y_UP.copy()
    s = stage_meters_per_unit(stage)
    scale = np.diag([s, s, s, 1.0])
    return scale @ m


def prim_and_ancestors(prim: Usd.Prim):
    """``prim`` and its ancestors, nearest first (the pseudo-root left out)."""
    while prim and not prim.IsPseudoRoot():
        yield prim
        prim = prim.GetParent()


def transform_might_vary(prim: Usd.Prim) -> bool:
    """Whether ``prim``'s world transform might change over time (``TransformMightBeTimeVarying`` on it or an ancestor)."""
    return any(p.IsA(UsdGeom.Xformable) and UsdGeom.Xformable(p).TransformMightBeTimeVarying() for p in prim_and_ancestors(prim))
