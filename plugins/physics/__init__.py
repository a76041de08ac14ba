"""passkit_physics: rigid-body physics beside the render, as a stage modifier.

* Stage modifier ``physics`` (:class:`passkit_physics.modifier.Physics`):
  the UsdPhysics content of a stage (``PhysicsScene``, ``RigidBodyAPI``,
  ``MassAPI``, ``CollisionAPI`` with cube, sphere, capsule, cylinder, cone,
  plane and mesh colliders, physics materials, fixed / revolute / prismatic /
  spherical joints, filtered pairs and collision groups) simulated with
  Bullet (pybullet, ``DIRECT`` mode) at a fixed substep from the stage's
  start time code; each dynamic body's motion is written to the session layer
  as a time-sampled transform at the rendered time codes. It writes
  ``transforms``, so modifiers that read them (foot IK) run after it.

Conventions, units, what is approximated and measured cost: ``docs/physics.md``.
"""

from __future__ import annotations

import passkit

from .modifier import Physics

__all__ = ["Physics"]

PASSKIT_API = "1.2"  # the passkit plugin API this plugin is written for (docs/plugins.md)


@passkit.hookimpl
def passkit_stage_modifiers():
    return [Physics()]
