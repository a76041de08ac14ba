"""PointInstancer reading: instance transforms per prototype, exactly as UsdGeom computes them.

Rules (also in ``docs/attributes.md``):

* Instance transforms are ``UsdGeom.PointInstancer.ComputeInstanceTransformsAtTime``
  (``positions``, ``orientations`` or ``orientationsf``, ``scales``, the
  prototype root's own transform included, velocities and accelerations at the
  time code), with ``ComputeMaskAtTime``'s mask (``invisibleIds``,
  ``inactiveIds``) removing instances.
* Bad data is checked first, so USD never prints its own diagnostics: a
  ``protoIndices`` entry outside the ``prototypes`` targets, or ``positions`` /
  ``orientations`` / ``scales`` whose length differs from ``protoIndices``,
  warns once naming the prim and the instancer draws nothing; a prototype
  target that is not a prim on the stage warns and its instances are skipped.
"""

from __future__ import annotations

import numpy as np
from pxr import Usd, UsdGeom


def _length(attr, time) -> int | None:
    """The authored array length of ``attr`` at ``time`` (None when unauthored or empty)."""
    if not attr or not attr.HasValue():
        return None
    value = attr.Get(time)
    return None if value is None or len(value) == 0 else len(value)


def instance_transforms(instancer: UsdGeom.PointInstancer, time, warn) -> tuple[list[Usd.Prim | None], np.ndarray, np.ndarray] | None:
    """``(prototype roots, proto indices (N,), matrices (N, 4, 4))`` of the visible, active instances.

    Matrices are column-vector (``p_instancer = M @ p``) and map a prototype
    root's *local* space (its own transform included) into the instancer's
    space. ``None`` (warned once) when the instancer's arrays are inconsistent.
    """
    prim = instancer.GetPrim()
    where = str(prim.GetPath())
    targets = instancer.GetPrototypesRel().GetForwardedTargets() if instancer.GetPrototypesRel() else []
    stage = prim.GetStage()
    roots = []
    for target in targets:
        root = stage.GetPrimAtPath(target)
        if not root:
            warn(("proto-missing", where, str(target)), "%s: prototype %s is not a prim on the stage; its instances are skipped", where, target)
            root = None
        roots.append(root)
    indices_value = instancer.GetProtoIndicesAttr().Get(time)
    indices = np.asarray(indices_value if indices_value is not None else [], np.int64)
    n = len(indices)
    if n == 0:
        return None
    if indices.min() < 0 or indices.max() >= len(roots):
        warn(("proto-range", where), "%s: protoIndices holds %d, outside the %d prototypes; the instancer is not drawn", where,
             int(indices.max() if indices.max() >= len(roots) else indices.min()), len(roots))
        return None
    checks = [("positions", instancer.GetPositionsAttr())]
    for name in ("orientations", "orientationsf", "scales"):
        attr = prim.GetAttribute(name)
        checks.append((name, attr))
    for name, attr in checks:
        length = _length(attr, time)
        if (name == "positions" and length is None) or (length is not None and length != n):
            warn(("instance-count", where, name), "%s: %s has %s values for %d protoIndices; the instancer is not drawn", where, name,
                 length if length is not None else "no", n)
            return None
    mask = instancer.ComputeMaskAtTime(time)
    keep = np.ones(n, bool) if not mask else np.asarray(mask, bool)
    xforms = instancer.ComputeInstanceTransformsAtTime(time, time)  # the mask applied: one row per kept instance
    if len(xforms) != int(keep.sum()):
        warn(("instance-xforms", where), "%s: UsdGeom could not compute its instance transforms; the instancer is not drawn", where)
        return None
    matrices = np.array(xforms, np.float64).reshape(-1, 4, 4).transpose(0, 2, 1)
    return roots, indices[keep], matrices
