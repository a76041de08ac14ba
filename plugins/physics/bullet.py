"""The Bullet side: a pybullet ``DIRECT`` world built from a :class:`~passkit_physics.description.PhysicsWorld`.

Each dynamic body is one Bullet body whose frame is its centre of mass
turned onto its principal axes (so Bullet's diagonal inertia is the body's
real one); its shapes are placed relative to that frame, and poses are
converted back to the prim's frame on the way out (:meth:`BulletWorld.frames`).
Kinematic bodies are static Bullet bodies moved to their authored pose before
every substep. Static colliders are one static body each (triangle meshes
as Bullet's BVH triangle-mesh shape).

Joints (pybullet's constraints for free bodies): fixed -> ``JOINT_FIXED``,
spherical -> ``JOINT_POINT2POINT``, revolute -> two point-to-point
constraints on the hinge axis, :data:`HINGE_ARM` either side of the joint
frame (two shared points leave only the rotation about the line through
them), prismatic -> ``JOINT_PRISMATIC``. pybullet has prismatic joints, and
joints to the world, only for multibodies: a body in any joint is made a
single-link multibody (``useMaximalCoordinates=False``); the others are
plain rigid bodies, cheaper to step.

Friction and restitution: Bullet combines two bodies' coefficients by
multiplying them (PhysX averages them by default); there is one friction
coefficient (UsdPhysics' ``dynamicFriction``). Damping is zero (UsdPhysics
has none). The world is deterministic: the same world stepped the same
number of times gives bit-identical poses (``deterministicOverlappingPairs``).
"""

from __future__ import annotations

import ctypes
import os
import sys
from collections.abc import Callable

import numpy as np

from .description import Body, Joint, PhysicsWorld, Shape
from .poses import IDENTITY, qconj, qmul, qrotate

#: metres from the joint frame to each of the two points a revolute joint pins on its axis
HINGE_ARM = 0.1
#: the largest force (N) a joint applies; pybullet's default (500 N) lets a stack of crates sag a fixed joint
JOINT_MAX_FORCE = 1e9


def load_pybullet():
    """``import pybullet``, keeping its build banner (printed from C at import) off the terminal."""
    if "pybullet" in sys.modules:
        return sys.modules["pybullet"]
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(1), os.dup(2)]
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, 1)
        os.dup2(devnull, 2)
        os.close(devnull)
        import pybullet

        ctypes.CDLL(None).fflush(None)  # what C buffered goes to /dev/null too
    finally:
        for fd, copy in zip((1, 2), saved):
            os.dup2(copy, fd)
            os.close(copy)
    return pybullet


def _to_bullet(body: Body | None, position: np.ndarray, rotation: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A frame given in a body's frame, in its Bullet frame (the centre of mass on the principal axes)."""
    if body is None:
        return np.asarray(position, np.float64), np.asarray(rotation, np.float64)
    back = qconj(body.principal)
    return qrotate(back, np.asarray(position) - body.com), qmul(back, rotation)


class BulletWorld:
    """A Bullet world at a fixed substep: :meth:`advance` steps it, :meth:`frames` reads the dynamic bodies."""

    def __init__(self, world: PhysicsWorld, substeps_per_second: float, solver_iterations: int):
        self.pb = load_pybullet()
        self.world = world
        self.dt = 1.0 / substeps_per_second
        self.iterations = solver_iterations
        self.bodies = {b.path: b for b in world.bodies}
        self.dynamic = [b for b in world.bodies if not b.kinematic]
        self.kinematic = [b for b in world.bodies if b.kinematic]
        self._com = np.array([b.com for b in self.dynamic]).reshape(-1, 3)
        self._principal_back = qconj(np.array([b.principal for b in self.dynamic]).reshape(-1, 4))
        self.client = self.pb.connect(self.pb.DIRECT)
        self.ids: dict[str, int] = {}
        self.step = 0
        self.reset()

    def close(self) -> None:
        if self.client is not None:
            self.pb.disconnect(physicsClientId=self.client)
            self.client = None

    def _call(self, name: str, *args, **kwargs):
        return getattr(self.pb, name)(*args, physicsClientId=self.client, **kwargs)

    # -- building --------------------------------------------------------------------------
    def reset(self) -> None:
        """Back to the start time code: the world built again in a new client (``resetSimulation``
        leaves state behind: the same steps after it do not give a fresh world's poses)."""
        if self.step or self.ids:
            self.pb.disconnect(physicsClientId=self.client)
            self.client = self.pb.connect(self.pb.DIRECT)
        self._call("setPhysicsEngineParameter", fixedTimeStep=self.dt, numSubSteps=0, numSolverIterations=self.iterations, deterministicOverlappingPairs=1)
        self._call("setGravity", *map(float, self.world.gravity))
        self.ids = {}
        for shape in self.world.statics:
            self.ids[shape.prim] = self._static(shape)
        for body in self.world.bodies:
            self.ids[body.path] = self._body(body)
        for joint in self.world.joints:
            self._joint(joint)
        self._filters()
        self.step = 0

    def _shape_args(self, shape: Shape, position: np.ndarray, rotation: np.ndarray) -> dict:
        pb = self.pb
        if shape.kind == "box":
            return dict(shapeType=pb.GEOM_BOX, halfExtents=shape.size.tolist(), collisionFramePosition=position.tolist(), collisionFrameOrientation=rotation.tolist())
        if shape.kind == "sphere":
            return dict(shapeType=pb.GEOM_SPHERE, radius=float(shape.size[0]), collisionFramePosition=position.tolist(), collisionFrameOrientation=rotation.tolist())
        if shape.kind in ("capsule", "cylinder"):
            r, h = map(float, shape.size[:2])
            kind = pb.GEOM_CAPSULE if shape.kind == "capsule" else pb.GEOM_CYLINDER
            return dict(shapeType=kind, radius=r, height=2.0 * h, collisionFramePosition=position.tolist(), collisionFrameOrientation=rotation.tolist())
        vertices = (qrotate(rotation, shape.vertices) + position).tolist()  # baked into the body's frame
        if shape.kind == "trimesh":
            return dict(shapeType=pb.GEOM_MESH, vertices=vertices, indices=shape.triangles.reshape(-1).tolist(), flags=pb.GEOM_FORCE_CONCAVE_TRIMESH)
        return dict(shapeType=pb.GEOM_MESH, vertices=vertices)

    def _static(self, shape: Shape) -> int:
        if shape.kind == "plane":
            collision = self._call("createCollisionShape", shapeType=self.pb.GEOM_PLANE, planeNormal=[0.0, 0.0, 1.0])
            body = self._call("createMultiBody", baseMass=0.0, baseCollisionShapeIndex=collision, basePosition=shape.position.tolist(), baseOrientation=shape.rotation.tolist())
        else:
            collision = self._call("createCollisionShape", **self._shape_args(shape, shape.position, shape.rotation))
            body = self._call("createMultiBody", baseMass=0.0, baseCollisionShapeIndex=collision, useMaximalCoordinates=True)
        self._call("changeDynamics", body, -1, lateralFriction=shape.friction, restitution=shape.restitution)
        # inactive, as Bullet's own static objects are: a body asleep on it then costs no contact work
        self._call("changeDynamics", body, -1, activationState=self.pb.ACTIVATION_STATE_SLEEP)
        return body

    def _body(self, body: Body) -> int:
        placed = [(shape, *_to_bullet(body, shape.position, shape.rotation)) for shape in body.shapes]
        if len(placed) == 1:
            collision = self._call("createCollisionShape", **self._shape_args(*placed[0]))
        else:  # primitives only (description: a mesh in a compound is its bounding box)
            args = [self._shape_args(*p) for p in placed]
            collision = self._call(
                "createCollisionShapeArray",
                shapeTypes=[a["shapeType"] for a in args],
                halfExtents=[a.get("halfExtents", [0.0, 0.0, 0.0]) for a in args],
                radii=[a.get("radius", 0.0) for a in args],
                lengths=[a.get("height", 0.0) for a in args],
                collisionFramePositions=[a["collisionFramePosition"] for a in args],
                collisionFrameOrientations=[a["collisionFrameOrientation"] for a in args],
            )
        position, rotation = self._bullet_frame(body, body.position, body.rotation)
        uid = self._call(
            "createMultiBody",
            baseMass=0.0 if body.kinematic else body.mass,
            baseCollisionShapeIndex=collision,
            basePosition=position.tolist(),
            baseOrientation=rotation.tolist(),
            useMaximalCoordinates=not body.jointed,
        )
        first = body.shapes[0]
        dynamics = dict(lateralFriction=first.friction, restitution=first.restitution, linearDamping=0.0, angularDamping=0.0)
        if not body.kinematic:
            # with the mass: pybullet 3.2 zeroes a free body's mass when given the inertia alone
            dynamics.update(mass=body.mass, localInertiaDiagonal=np.maximum(body.inertia, 1e-12).tolist())
        self._call("changeDynamics", uid, -1, **dynamics)
        if not body.kinematic:
            self._call("resetBaseVelocity", uid, linearVelocity=body.velocity.tolist(), angularVelocity=body.angular_velocity.tolist())
            if body.asleep:  # last: a new velocity or mass wakes a body
                self._call("changeDynamics", uid, -1, activationState=self.pb.ACTIVATION_STATE_SLEEP)
        return uid

    @staticmethod
    def _bullet_frame(body: Body, position: np.ndarray, rotation: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The body's Bullet frame in the world, for the prim frame ``(position, rotation)``."""
        return position + qrotate(rotation, body.com), qmul(rotation, body.principal)

    def _joint(self, joint: Joint) -> None:
        pb = self.pb
        parent, child = self.bodies.get(joint.body0), self.bodies.get(joint.body1)
        frame0, frame1 = joint.frame0, joint.frame1
        if parent is None:  # pybullet's constraints hang from a body; the world may only be the child
            parent, child, frame0, frame1 = child, parent, frame1, frame0
        parent_id = self.ids[parent.path]
        child_id = self.ids[child.path] if child else -1
        if joint.kind == "hinge":
            points = []
            for sign in (-1.0, 1.0):
                ends = []
                for body, (p, q) in ((parent, frame0), (child, frame1)):
                    ends.append(_to_bullet(body, p + qrotate(q, sign * HINGE_ARM * joint.axis), IDENTITY)[0])
                points.append(ends)
            for a, b in points:
                uid = self._call("createConstraint", parent_id, -1, child_id, -1, pb.JOINT_POINT2POINT, [0.0, 0.0, 0.0], a.tolist(), b.tolist())
                self._call("changeConstraint", uid, maxForce=JOINT_MAX_FORCE)
        else:
            kind = {"fixed": pb.JOINT_FIXED, "point": pb.JOINT_POINT2POINT, "slider": pb.JOINT_PRISMATIC}[joint.kind]
            p0, q0 = _to_bullet(parent, *frame0)
            p1, q1 = _to_bullet(child, *frame1)
            axis = qrotate(q1, joint.axis) if joint.kind == "slider" else np.zeros(3)  # pybullet: in the child's frame
            uid = self._call(
                "createConstraint", parent_id, -1, child_id, -1, kind, axis.tolist(), p0.tolist(), p1.tolist(),
                parentFrameOrientation=q0.tolist(), childFrameOrientation=q1.tolist(),
            )
            self._call("changeConstraint", uid, maxForce=JOINT_MAX_FORCE)
        if not joint.collide and parent_id >= 0 and child_id >= 0:
            self._call("setCollisionFilterPair", parent_id, child_id, -1, -1, 0)

    def _filters(self) -> None:
        for pair in self.world.filtered:
            if len(pair) == 2 and pair <= self.ids.keys():
                a, b = sorted(pair)
                self._call("setCollisionFilterPair", self.ids[a], self.ids[b], -1, -1, 0)
        if not self.world.filtered_groups:
            return
        members: dict[str, set[int]] = {}
        for shape in self.world.statics:
            for g in shape.groups:
                members.setdefault(g, set()).add(self.ids[shape.prim])
        for body in self.world.bodies:
            for shape in body.shapes:
                for g in shape.groups:
                    members.setdefault(g, set()).add(self.ids[body.path])
        done = set()
        for pair in self.world.filtered_groups:
            g1, g2 = sorted(pair) if len(pair) == 2 else [*pair] * 2
            for a in members.get(g1, ()):
                for b in members.get(g2, ()):
                    if a != b and (min(a, b), max(a, b)) not in done:
                        done.add((min(a, b), max(a, b)))
                        self._call("setCollisionFilterPair", a, b, -1, -1, 0)

    # -- stepping --------------------------------------------------------------------------
    def advance(self, target: int, kinematic_frames: Callable[[int], list[tuple[np.ndarray, np.ndarray]]] | None = None) -> None:
        """Step until :attr:`step` is ``target``; before each substep the kinematic bodies go to
        ``kinematic_frames(step)`` (their prim frames at the end of that substep, in the order of
        :attr:`kinematic`) with the velocity that gets them there."""
        while self.step < target:
            if self.kinematic and kinematic_frames is not None:
                for body, (p, q) in zip(self.kinematic, kinematic_frames(self.step + 1)):
                    uid = self.ids[body.path]
                    old, _ = self._call("getBasePositionAndOrientation", uid)
                    self._call("resetBasePositionAndOrientation", uid, p.tolist(), q.tolist())
                    self._call("resetBaseVelocity", uid, linearVelocity=((p - np.asarray(old)) / self.dt).tolist())
            self._call("stepSimulation")
            self.step += 1

    def frames(self) -> tuple[np.ndarray, np.ndarray]:
        """The dynamic bodies' prim frames now: positions (B, 3) in metres and rotations (B, 4)."""
        get, client, ids = self.pb.getBasePositionAndOrientation, self.client, self.ids
        raw = [get(ids[body.path], physicsClientId=client) for body in self.dynamic]
        if not raw:
            return np.zeros((0, 3)), np.zeros((0, 4))
        rotations = qmul(np.array([q for _, q in raw]), self._principal_back)
        return np.array([p for p, _ in raw]) - qrotate(rotations, self._com), rotations
