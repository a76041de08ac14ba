"""What ``passkit_physics`` simulates: a stage's UsdPhysics content, read once, in SI units.

OpenUSD's own parser (``UsdPhysics.UsdPhysicsLoadStageFromPrimRange``) finds
the physics scene, rigid bodies, colliders with their shapes, frames,
materials and filters, and the joints, with the rules of the UsdPhysics
schema (which collider belongs to which body, scale folded into the shape
sizes, ``physics`` material bindings). This module turns its descriptors
into a :class:`PhysicsWorld` of plain numpy data, reads the mass properties
(``MassAPI`` on bodies and colliders, else density times volume) and the
rendered poses with ``UsdGeom.XformCache`` at the stage's start time code,
and says, once per prim, what it cannot simulate.

Conventions: the simulation's axes are the stage's (gravity says which way
is down), lengths in metres (stage units times ``metersPerUnit``), masses in
kilograms (times ``kilogramsPerUnit``), angles in radians, quaternions
``(x, y, z, w)``. A body's *frame* is its prim's world transform with the
scale and shear taken out (``Gf.Matrix4d.RemoveScaleShear``); the removed
part (:attr:`Body.scale`) is put back on every written transform, so a
scaled crate stays scaled. Shapes of a body are placed in its frame, static
shapes in the world.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field

import numpy as np
from pxr import Gf, Sdf, Usd, UsdGeom, UsdPhysics, UsdSkel

from passkit.errors import PasskitError
from passkit.meshes import mesh_triangles
from passkit.stage import prim_and_ancestors, stage_meters_per_unit

from . import mass as mp
from .poses import IDENTITY, Z_ONTO_AXIS, pose_from_matrix, qmul, qrotate

log = logging.getLogger("passkit")

#: kg/m^3 when neither a MassAPI nor a physics material gives a density (water; PhysX's default too)
DEFAULT_DENSITY = 1000.0
#: friction and restitution of a collider with no physics material bound
DEFAULT_FRICTION = 0.5
DEFAULT_RESTITUTION = 0.0
#: metres: a collider thinner than this (a zero scale, which OpenUSD's parser clamps to 1e-10) is degenerate
MIN_SIZE = 1e-6
#: segments of the convex hull that stands in for a cone (Bullet has no cone primitive)
CONE_SEGMENTS = 24

_AXES = {"X": 0, "Y": 1, "Z": 2}
_SHAPES = ("CubeShape", "SphereShape", "CapsuleShape", "Capsule1Shape", "CylinderShape", "Cylinder1Shape", "ConeShape", "MeshShape", "PlaneShape", "SpherePointsShape", "CustomShape")
_JOINTS = ("FixedJoint", "RevoluteJoint", "PrismaticJoint", "SphericalJoint", "DistanceJoint", "D6Joint", "CustomJoint")


class Warnings:
    """``log.warning`` once per (prim, what) key."""

    def __init__(self):
        self.said: set[tuple[str, str]] = set()

    def __call__(self, prim: str, what: str, text: str) -> None:
        if (prim, what) not in self.said:
            self.said.add((prim, what))
            log.warning("%s: physics: %s", prim, text)


@dataclass
class Shape:
    """One collider. ``kind``: ``box`` (``size`` = half extents), ``sphere`` (``size[0]`` = radius),
    ``capsule`` / ``cylinder`` (radius, half height of the straight part, along +Z of the shape's
    rotation), ``convex`` / ``trimesh`` (``vertices`` in the shape's frame, ``triangles`` for
    ``trimesh``), ``plane`` (static only: the plane through ``position`` with normal +Z rotated by
    ``rotation``). ``position`` / ``rotation``: in the body's frame, or the world's for a static shape."""

    prim: str
    kind: str
    position: np.ndarray
    rotation: np.ndarray
    size: np.ndarray = field(default_factory=lambda: np.zeros(3))
    vertices: np.ndarray | None = None
    triangles: np.ndarray | None = None
    friction: float = DEFAULT_FRICTION
    restitution: float = DEFAULT_RESTITUTION
    material: str = ""
    unit: mp.UnitProperties | None = None  # density-1 mass properties in the shape's frame
    groups: tuple[str, ...] = ()


@dataclass
class Body:
    """A simulated rigid body. ``kinematic`` bodies follow their prim's authored animation."""

    path: str
    kinematic: bool
    shapes: list[Shape]
    position: np.ndarray  # the frame at the start time code: metres, world
    rotation: np.ndarray
    scale: np.ndarray  # 4x4 row-vector matrix (stage units): world transform = scale * frame
    parent_reset: bool  # the prim's xform resets the transform stack
    mass: float = 0.0  # kg (0 for kinematic bodies)
    com: np.ndarray = field(default_factory=lambda: np.zeros(3))  # centre of mass in the frame, m
    inertia: np.ndarray = field(default_factory=lambda: np.zeros(3))  # principal moments, kg m^2
    principal: np.ndarray = field(default_factory=lambda: IDENTITY.copy())  # principal axes in the frame
    velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))  # m/s, world
    angular_velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))  # rad/s, world
    asleep: bool = False
    jointed: bool = False  # takes part in a joint: simulated as a pybullet multibody (see passkit_physics.bullet)


@dataclass
class Joint:
    """``kind``: ``fixed``, ``point`` (spherical), ``hinge`` (revolute) or ``slider`` (prismatic).

    ``body0`` / ``body1``: simulated body paths, or ``None`` for the world; ``frame0`` / ``frame1``:
    ``(position m, rotation)`` of the joint frame in that body's frame (the world's for ``None``);
    ``axis``: unit vector in the joint frame."""

    path: str
    kind: str
    body0: str | None
    body1: str | None
    frame0: tuple[np.ndarray, np.ndarray]
    frame1: tuple[np.ndarray, np.ndarray]
    axis: np.ndarray
    collide: bool


@dataclass
class PhysicsWorld:
    gravity: np.ndarray  # m/s^2, stage axes
    bodies: list[Body]
    statics: list[Shape]
    joints: list[Joint]
    filtered: set[frozenset[str]]  # pairs of body or static-shape paths that never collide
    filtered_groups: set[frozenset[str]]  # pairs of collision groups (a group with itself included) that never collide
    meters_per_unit: float
    start: float  # the stage's start time code
    time_codes_per_second: float

    def substep_time_code(self, step: int, substeps_per_second: float) -> float:
        return self.start + step * self.time_codes_per_second / substeps_per_second

    def steps_at(self, time: Usd.TimeCode, substeps_per_second: float) -> int:
        """Substeps from the start time code to ``time`` (the nearest whole one; 0 at or before the start, and at the default time)."""
        if time.IsDefault():
            return 0
        return max(0, round((time.GetValue() - self.start) * substeps_per_second / self.time_codes_per_second))


def has_rigid_bodies(stage: Usd.Stage) -> bool:
    """Whether any active prim has ``PhysicsRigidBodyAPI`` (cheap: the applied-schema list, no parsing)."""
    return any(prim.HasAPI(UsdPhysics.RigidBodyAPI) for prim in stage.Traverse())


def read_world(stage: Usd.Stage, warn: Warnings) -> PhysicsWorld:
    """The stage's physics at its start time code (see the module doc)."""
    return _Reader(stage, warn).read()


def _vec(v) -> np.ndarray:
    return np.array([float(v[0]), float(v[1]), float(v[2])])


def _quat(q) -> np.ndarray:
    """``Gf.Quatf`` / ``Gf.Quatd`` -> ``(x, y, z, w)``."""
    i = q.GetImaginary()
    return np.array([float(i[0]), float(i[1]), float(i[2]), float(q.GetReal())])


class _Reader:
    def __init__(self, stage: Usd.Stage, warn: Warnings):
        self.stage = stage
        self.warn = warn
        self.mpu = stage_meters_per_unit(stage)
        self.kpu = UsdPhysics.GetStageKilogramsPerUnit(stage)
        self.start = stage.GetStartTimeCode() if stage.HasAuthoredTimeCodeRange() else 0.0
        self.xforms = UsdGeom.XformCache(Usd.TimeCode(self.start))
        self.materials: dict[str, tuple[float, float, float, float]] = {}

    # -- the parse -----------------------------------------------------------------------
    def read(self) -> PhysicsWorld:
        parsed = UsdPhysics.UsdPhysicsLoadStageFromPrimRange(self.stage, [Sdf.Path.absoluteRootPath])
        found: dict[str, list] = {}
        for kind, (paths, descs) in parsed.items():
            found[str(kind).rsplit(".", 1)[-1]] = list(zip(paths, descs))
        gravity = self._gravity(found.get("Scene", []))
        for path, desc in found.get("RigidBodyMaterial", []):
            density = desc.density * self.kpu / self.mpu**3
            self.materials[str(path)] = (desc.staticFriction, desc.dynamicFriction, desc.restitution, density)
        shapes_of: dict[str, list[tuple]] = {}
        for kind in _SHAPES:
            for path, desc in found.get(kind, []):
                if desc.collisionEnabled:
                    shapes_of.setdefault(str(desc.rigidBody) if desc.rigidBody else "", []).append((kind, path, desc))
        bodies: list[Body] = []
        dropped: set[str] = set()
        for path, desc in found.get("RigidBody", []):
            if not desc.rigidBodyEnabled:
                continue  # UsdPhysics: its colliders are static
            body = self._body(str(path), desc, shapes_of.get(str(path), []))
            if body is None:
                dropped.add(str(path))
            else:
                bodies.append(body)
        statics = [s for kind, path, desc in shapes_of.get("", []) for s in self._shapes(kind, path, desc, None)]
        for owner, items in shapes_of.items():
            if owner and owner not in dropped and not any(b.path == owner for b in bodies):
                statics += [s for kind, path, desc in items for s in self._shapes(kind, path, desc, None)]  # of a disabled body
        names = {b.path for b in bodies}
        joints = []
        for kind in _JOINTS:
            for path, desc in found.get(kind, []):
                joint = self._joint(kind, str(path), desc, names, dropped)
                if joint is not None:
                    joints.append(joint)
        for joint in joints:
            for b in bodies:
                b.jointed = b.jointed or b.path in (joint.body0, joint.body1)
        filtered = set()
        for path, desc in [*found.get("RigidBody", []), *(item for kind in _SHAPES for item in found.get(kind, []))]:
            for other in desc.filteredCollisions:
                filtered.add(frozenset((str(path), str(other))))
        return PhysicsWorld(
            gravity=gravity,
            bodies=bodies,
            statics=statics,
            joints=joints,
            filtered=filtered,
            filtered_groups=self._group_filters(found.get("CollisionGroup", [])),
            meters_per_unit=self.mpu,
            start=self.start,
            time_codes_per_second=self.stage.GetTimeCodesPerSecond(),
        )

    def _gravity(self, scenes: list) -> np.ndarray:
        if len(scenes) > 1:
            self.warn(str(scenes[1][0]), "scene", f"more than one PhysicsScene; simulating every body in {scenes[0][0]}'s gravity")
        up = UsdGeom.GetStageUpAxis(self.stage)
        earth = np.array([0.0, 0.0, -9.81]) if up == UsdGeom.Tokens.z else np.array([0.0, -9.81, 0.0])
        if scenes:
            desc = scenes[0][1]
            gravity = _vec(desc.gravityDirection) * desc.gravityMagnitude * self.mpu
            if np.all(np.isfinite(gravity)):
                return gravity
            self.warn(str(scenes[0][0]), "gravity", "gravity is not finite (physics:gravityDirection, physics:gravityMagnitude); using 9.81 m/s^2 down the up axis")
        return earth

    def _group_filters(self, groups: list) -> set[frozenset[str]]:
        pairs = set()
        names = [str(p) for p, _ in groups]
        for path, desc in groups:
            listed = {str(p) for p in desc.filteredGroups}
            # the attribute itself: usd-core 26.11's parser reports invertFilteredGroups true when it is not authored
            invert = UsdPhysics.CollisionGroup(self.stage.GetPrimAtPath(path)).GetInvertFilteredGroupsAttr().Get()
            if invert:
                listed = set(names) - listed
            pairs |= {frozenset((str(path), other)) for other in listed}
        return pairs

    # -- bodies --------------------------------------------------------------------------
    def _body(self, path: str, desc, items: list) -> Body | None:
        prim = self.stage.GetPrimAtPath(path)
        if any(p.IsA(UsdSkel.Root) for p in prim_and_ancestors(prim)) or prim.HasAPI(UsdSkel.BindingAPI):
            self.warn(path, "skinned", "skinned characters are not simulated (the RigidBodyAPI on or above a SkelRoot's content is ignored)")
            return None
        if prim.IsInstanceProxy():
            self.warn(path, "proxy", "a rigid body inside an instance cannot be moved (USD instance proxies are read-only); left where authored")
            return None
        shapes = [s for kind, p, d in items for s in self._shapes(kind, p, d, path)]
        if len(shapes) > 1:
            shapes = [self._compound_part(s) for s in shapes]
        if not shapes:
            self.warn(path, "collider", "has RigidBodyAPI but no usable collider (CollisionAPI on it or a descendant gprim); left where authored")
            return None
        world = self.xforms.GetLocalToWorldTransform(prim)
        frame = Gf.Matrix4d(world).RemoveScaleShear()
        position, rotation = pose_from_matrix(np.array(frame), self.mpu)
        scale = np.array(world * frame.GetInverse())
        scale[3, :3] = 0.0
        xformable = UsdGeom.Xformable(prim)
        body = Body(
            path=path,
            kinematic=bool(desc.kinematicBody),
            shapes=shapes,
            position=position,
            rotation=rotation,
            scale=scale,
            parent_reset=xformable.GetResetXformStack() if xformable else False,
            asleep=bool(desc.startsAsleep),
        )
        parent = np.array(self.xforms.GetParentToWorldTransform(prim).RemoveScaleShear()) if not body.parent_reset else np.eye(4)
        _, parent_rotation = pose_from_matrix(parent, self.mpu)
        for name, authored in (("velocity", _vec(desc.linearVelocity) * self.mpu), ("angularVelocity", np.radians(_vec(desc.angularVelocity)))):
            if not np.all(np.isfinite(authored)):
                self.warn(path, name, f"physics:{name} is not finite; the body starts without it")
                authored = np.zeros(3)
            setattr(body, "velocity" if name == "velocity" else "angular_velocity", qrotate(parent_rotation, authored))
        if not body.kinematic:
            self._mass(prim, body)
        return body

    def _mass(self, prim: Usd.Prim, body: Body) -> None:
        """Mass, centre of mass and inertia: authored (MassAPI) where given, else from the shapes' densities."""
        api = UsdPhysics.MassAPI(prim) if prim.HasAPI(UsdPhysics.MassAPI) else None
        mass = self._positive(api, "mass", body.path) if api else None
        body_density = self._positive(api, "density", body.path) if api else None
        parts = []
        for shape in body.shapes:
            collider = self.stage.GetPrimAtPath(shape.prim)
            own = UsdPhysics.MassAPI(collider) if collider.GetPath() != prim.GetPath() and collider.HasAPI(UsdPhysics.MassAPI) else None
            shape_mass = self._positive(own, "mass", shape.prim) if own else None
            density = (self._positive(own, "density", shape.prim) if own else None) or body_density
            if density is None and shape.material:
                density = self.materials[shape.material][3] or None
            density = density if density is not None else DEFAULT_DENSITY
            unit = shape.unit
            m = shape_mass * self.kpu if shape_mass is not None else density * unit.volume
            parts.append(mp.MassPart(m, shape.position + qrotate(shape.rotation, unit.centroid), shape.rotation, unit))
        com = None
        if api and api.GetCenterOfMassAttr().HasAuthoredValue():
            c = _vec(api.GetCenterOfMassAttr().Get())
            if np.all(np.isfinite(c)):
                com = _vec(Gf.Matrix4d(body.scale).Transform(Gf.Vec3d(*c))) * self.mpu
        total, centre, inertia = mp.combine(parts, mass * self.kpu if mass is not None else None, com)
        body.mass, body.com = total, centre
        body.inertia, body.principal = mp.principal(inertia)
        if api:
            diagonal = _vec(api.GetDiagonalInertiaAttr().Get() or (0, 0, 0))
            if api.GetDiagonalInertiaAttr().HasAuthoredValue() and np.all(diagonal > 0):
                body.inertia = diagonal * self.kpu * self.mpu**2
                axes = api.GetPrincipalAxesAttr().Get()
                body.principal = _quat(axes) if axes is not None and axes.GetLength() > 0 else IDENTITY.copy()
                body.principal = body.principal / np.linalg.norm(body.principal)

    def _positive(self, api, name: str, where: str) -> float | None:
        """An authored ``physics:mass`` / ``physics:density``, or None; zero and negative values warn (UsdPhysics: 0 means 'not given')."""
        attr = api.GetMassAttr() if name == "mass" else api.GetDensityAttr()
        if not attr.HasAuthoredValue():
            return None
        value = attr.Get()
        if value is None or not math.isfinite(value) or value <= 0:
            fallback = "the density and the colliders' volume" if name == "mass" else "the material's density, else 1000 kg/m^3"
            self.warn(where, name, f"physics:{name} = {value} is not a positive number; using {fallback}")
            return None
        return float(value)

    # -- shapes --------------------------------------------------------------------------
    def _shapes(self, kind: str, path, desc, body: str | None) -> list[Shape]:
        where = str(path)
        position = _vec(desc.localPos) * self.mpu
        rotation = _quat(desc.localRot)
        friction, restitution, material = self._material(where, desc.materials)
        common = dict(prim=where, friction=friction, restitution=restitution, material=material, groups=tuple(str(g) for g in desc.collisionGroups))
        if kind == "CubeShape":
            half = _vec(desc.halfExtents) * self.mpu
            return self._checked(Shape(kind="box", position=position, rotation=rotation, size=half, unit=mp.box(half), **common), body)
        if kind == "SphereShape":
            r = float(desc.radius) * self.mpu
            return self._checked(Shape(kind="sphere", position=position, rotation=rotation, size=np.array([r, 0, 0]), unit=mp.sphere(r), **common), body)
        if kind in ("CapsuleShape", "Capsule1Shape", "CylinderShape", "Cylinder1Shape"):
            if kind.endswith("1Shape"):
                r = max(float(desc.topRadius), float(desc.bottomRadius)) * self.mpu
                self.warn(where, "radii", f"a {kind[:-6].lower()} with two radii is simulated with the larger, {r / self.mpu:g}")
            else:
                r = float(desc.radius) * self.mpu
            h = float(desc.halfHeight) * self.mpu
            rot = qmul(rotation, Z_ONTO_AXIS[int(desc.axis)])
            capsule = kind.startswith("Capsule")
            unit = mp.capsule(r, h) if capsule else mp.cylinder(r, h)
            return self._checked(Shape(kind="capsule" if capsule else "cylinder", position=position, rotation=rot, size=np.array([r, h, 0]), unit=unit, **common), body)
        if kind == "ConeShape":
            r, h = float(desc.radius) * self.mpu, float(desc.halfHeight) * self.mpu
            verts, triangles = _cone(r, h)
            rot = qmul(rotation, Z_ONTO_AXIS[int(desc.axis)])
            return self._convex(where, verts, triangles, position, rot, body, common)
        if kind == "PlaneShape":
            if body is not None:
                self.warn(where, "plane", "a Plane collider can only be static; left out of its rigid body")
                return []
            return [Shape(kind="plane", position=position, rotation=qmul(rotation, Z_ONTO_AXIS[int(desc.axis)]), **common)]
        if kind == "MeshShape":
            return self._mesh(where, desc, position, rotation, body, common)
        self.warn(where, "shape", f"{kind} colliders are not simulated (Bullet has no equivalent); left out")
        return []

    def _material(self, where: str, bound) -> tuple[float, float, str]:
        for path in map(str, bound):
            if path in self.materials:
                static, dynamic, restitution, _ = self.materials[path]
                if abs(static - dynamic) > 1e-6:
                    self.warn(path, "friction", f"staticFriction {static:g} differs from dynamicFriction {dynamic:g}; Bullet has one friction coefficient: dynamicFriction is used")
                return dynamic, restitution, path
        return DEFAULT_FRICTION, DEFAULT_RESTITUTION, ""

    def _checked(self, shape: Shape, body: str | None) -> list[Shape]:
        size = shape.size[: {"box": 3, "sphere": 1}.get(shape.kind, 2)]
        solid = size if shape.kind in ("box", "sphere") else size[:1]  # a capsule's or cylinder's straight part may be 0
        if not np.all(np.isfinite(size)) or np.any(solid < MIN_SIZE) or np.any(size < 0):
            self.warn(shape.prim, "degenerate", f"degenerate {shape.kind} collider (size {', '.join(f'{s / self.mpu:g}' for s in size)}); left out")
            return []
        return [shape]

    def _mesh(self, where: str, desc, position, rotation, body: str | None, common: dict) -> list[Shape]:
        prim = self.stage.GetPrimAtPath(where)
        approx = str(desc.approximation)
        try:
            points, triangles = mesh_triangles(UsdGeom.Mesh(prim), Usd.TimeCode(self.start))
        except PasskitError as err:
            self.warn(where, "degenerate", f"degenerate collision mesh ({err}); left out")
            return []
        scale = _vec(desc.meshScale) * self.mpu
        verts = points * scale
        if len(verts) == 0 or not np.all(np.isfinite(verts)):
            self.warn(where, "degenerate", "degenerate collision mesh (no points, or points that are not finite); left out")
            return []
        if np.any(scale < 0) and np.prod(np.sign(scale)) < 0:
            triangles = triangles[:, ::-1]
        if approx in ("boundingCube", "boundingSphere"):
            lo, hi = verts.min(axis=0), verts.max(axis=0)
            centre = position + qrotate(rotation, (lo + hi) / 2)
            if approx == "boundingCube":
                half = (hi - lo) / 2
                return self._checked(Shape(kind="box", position=centre, rotation=rotation, size=half, unit=mp.box(half), **common), body)
            r = float(np.linalg.norm(verts - (lo + hi) / 2, axis=1).max())
            return self._checked(Shape(kind="sphere", position=centre, rotation=rotation, size=np.array([r, 0, 0]), unit=mp.sphere(r), **common), body)
        if approx in ("none", "meshSimplification") and body is None:
            area = np.linalg.norm(np.cross(verts[triangles[:, 1]] - verts[triangles[:, 0]], verts[triangles[:, 2]] - verts[triangles[:, 0]]), axis=1).sum() if len(triangles) else 0.0
            if area <= 1e-12:
                self.warn(where, "degenerate", "degenerate collision mesh (no triangle with an area); left out")
                return []
            return [Shape(kind="trimesh", position=position, rotation=rotation, vertices=verts, triangles=triangles, **common)]
        if approx == "none" and body is not None:
            self.warn(where, "trimesh", "a triangle-mesh collider (approximation 'none') can only be static; its convex hull is used")
        elif approx not in ("convexHull", "none", "meshSimplification"):
            self.warn(where, "approximation", f"collision approximation '{approx}' is not simulated; the mesh's convex hull is used")
        return self._convex(where, verts, triangles, position, rotation, body, common)

    def _convex(self, where: str, verts, triangles, position, rotation, body: str | None, common: dict) -> list[Shape]:
        centred = verts - verts.mean(axis=0)
        rank = np.linalg.matrix_rank(centred, tol=1e-9 * max(float(np.abs(centred).max()), 1e-300)) if len(verts) > 1 else 0
        if rank < (3 if body is not None else 2):
            self.warn(where, "degenerate", f"degenerate collision mesh (its {len(verts)} points span no volume); left out")
            return []
        unit = mp.mesh(verts, triangles)
        return [Shape(kind="convex", position=position, rotation=rotation, vertices=verts, unit=unit, **common)]

    def _compound_part(self, shape: Shape) -> Shape:
        """A mesh in a body of several colliders becomes its bounding box (pybullet compounds take primitives only)."""
        if shape.kind not in ("convex", "trimesh"):
            return shape
        self.warn(shape.prim, "compound", "a mesh collider in a rigid body with other colliders is simulated as its bounding box")
        lo, hi = shape.vertices.min(axis=0), shape.vertices.max(axis=0)
        half = (hi - lo) / 2
        centre = shape.position + qrotate(shape.rotation, (lo + hi) / 2)
        return Shape(prim=shape.prim, kind="box", position=centre, rotation=shape.rotation, size=half, friction=shape.friction,
                     restitution=shape.restitution, material=shape.material, unit=mp.box(half), groups=shape.groups)

    # -- joints --------------------------------------------------------------------------
    def _joint(self, kind: str, path: str, desc, bodies: set[str], dropped: set[str]) -> Joint | None:
        if not desc.jointEnabled:
            return None
        names = {"FixedJoint": "fixed", "RevoluteJoint": "hinge", "PrismaticJoint": "slider", "SphericalJoint": "point"}
        if kind not in names:
            self.warn(path, "joint", f"{kind}s are not simulated (no pybullet equivalent for free bodies); left out")
            return None
        ends = []
        for body, rel, pos, rot in ((desc.body0, desc.rel0, desc.localPose0Position, desc.localPose0Orientation), (desc.body1, desc.rel1, desc.localPose1Position, desc.localPose1Orientation)):
            body, rel = str(body), str(rel)
            target = self.stage.GetPrimAtPath(rel) if rel else None
            if rel and not target:
                self.warn(path, "missing", f"joint body {rel} does not exist; the joint is left out")
                return None
            if body in dropped or rel in dropped:
                self.warn(path, "missing", f"joint body {body or rel} is not simulated; the joint is left out")
                return None
            local = _vec(pos)
            if body in bodies:
                ends.append((body, self._in_frame(self.stage.GetPrimAtPath(body), local, _quat(rot))))
            else:  # the world, or a prim that is not a simulated body: fixed in the world where it is
                world = self.xforms.GetLocalToWorldTransform(target) if target else Gf.Matrix4d(1.0)
                p = _vec(world.Transform(Gf.Vec3d(*local))) * self.mpu
                _, q = pose_from_matrix(np.array(Gf.Matrix4d(world).RemoveScaleShear()), self.mpu)
                ends.append((None, (p, qmul(q, _quat(rot)))))
        if ends[0][0] is None and ends[1][0] is None:
            self.warn(path, "missing", "joint connects no simulated body; left out")
            return None
        self._unsupported_parts(kind, path, desc)
        axis = np.eye(3)[_AXES.get(str(getattr(desc, "axis", "X")).rsplit(".", 1)[-1], 0)]
        return Joint(path, names[kind], ends[0][0], ends[1][0], ends[0][1], ends[1][1], axis, bool(desc.collisionEnabled))

    def _in_frame(self, prim: Usd.Prim, local: np.ndarray, rotation: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """A frame authored in ``prim``'s local space, in its body frame (scale applied, metres)."""
        world = self.xforms.GetLocalToWorldTransform(prim)
        frame = Gf.Matrix4d(world).RemoveScaleShear()
        scale = world * frame.GetInverse()
        return _vec(scale.Transform(Gf.Vec3d(*local))) * self.mpu, rotation

    def _unsupported_parts(self, kind: str, path: str, desc) -> None:
        limit = getattr(desc, "limit", None)
        if limit is not None and limit.enabled and (math.isfinite(limit.lower) or math.isfinite(limit.upper)):
            self.warn(path, "limit", "joint limits are not simulated; the joint moves freely")
        drive = getattr(desc, "drive", None)
        if drive is not None and drive.enabled:
            self.warn(path, "drive", "joint drives are not simulated")
        if math.isfinite(desc.breakForce) or math.isfinite(desc.breakTorque):
            self.warn(path, "break", "breakable joints are not simulated; the joint never breaks")
        if kind == "SphericalJoint" and (math.isfinite(desc.limit.angle0) if hasattr(getattr(desc, "limit", None), "angle0") else False):
            self.warn(path, "limit", "cone limits are not simulated")


def _cone(r: float, h: float) -> tuple[np.ndarray, np.ndarray]:
    """A closed :data:`CONE_SEGMENTS`-sided cone along +Z, apex at ``+h``, base at ``-h``: vertices and outward triangles."""
    n = CONE_SEGMENTS
    ring = np.linspace(0, 2 * np.pi, n, endpoint=False)
    verts = np.concatenate([np.stack([r * np.cos(ring), r * np.sin(ring), np.full(n, -h)], 1), [[0.0, 0.0, h], [0.0, 0.0, -h]]])
    i = np.arange(n)
    j = (i + 1) % n
    sides = np.stack([i, j, np.full(n, n)], 1)
    base = np.stack([np.full(n, n + 1), j, i], 1)
    return verts, np.concatenate([sides, base])
