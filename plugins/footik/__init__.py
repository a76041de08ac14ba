"""passkit_footik: two-joint foot IK onto terrain, as a stage modifier.

* :func:`solve_two_joint` (``hip, knee, foot, target -> (knee, foot)``): the
  analytic solver of "Inverse Kinematics (2 joints) for foot placement", vectorised (see :mod:`passkit_footik.solver`).
* Stage modifier ``footik`` (:class:`passkit_footik.modifier.FootIK`): on every
  SkelRoot with ``passkit:footik:legs`` it raycasts each ankle onto the
  ``passkit:terrain`` meshes, solves the legs and writes the result as a
  session-layer override of the bound SkelAnimation at the rendered time code.

Maths, degenerate cases, attributes and measured cost: ``docs/footik.md``.
"""

from __future__ import annotations

import passkit

from .modifier import FootIK
from .solver import solve_two_joint, solve_two_joint_detail

__all__ = ["FootIK", "solve_two_joint", "solve_two_joint_detail"]


PASSKIT_API = "1.2"  # the passkit plugin API this plugin is written for (docs/plugins.md)


@passkit.hookimpl
def passkit_stage_modifiers():
    return [FootIK()]
