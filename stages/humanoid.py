"""A procedural UsdSkel humanoid with a walk cycle, and a heightfield terrain mesh.

Reusable by any stage generator (``make_stages.py`` builds
``footik_demo.usda`` with it; a scene can place several characters)::

    from humanoid import make_humanoid, make_heightfield
    make_humanoid(stage, "/World/Walker", translate=(0, 0, -1), color=(0.7, 0.3, 0.2))

The rig (Y up, metres, facing +Z; "L" is the character's left, +X):

* ``UsdSkel.Root`` at ``path`` with a ``Skeleton`` (``path/Skel``) of 21 joints:
  ``root`` (on the ground) / ``pelvis`` / ``spine`` / ``chest`` / ``neck`` / ``head``;
  ``pelvis`` / ``{L,R}_hip`` / ``_knee`` / ``_ankle`` / ``_toe``;
  ``chest`` / ``{L,R}_shoulder`` / ``_elbow`` / ``_wrist``. Rest and bind
  transforms are the rest positions below (no rest rotation).
* One skinned mesh (``path/Body``): a square tube of several rings around
  each bone, with ``primvars:skel:jointIndices`` / ``jointWeights`` (vertex
  interpolation, 4 influences, weights blending smoothly into the parent and
  child joints near each end), identity ``geomBindTransform``, bound to a
  UsdPreviewSurface material.
* A ``SkelAnimation`` (``path/Skel/Walk``) bound by ``skel:animationSource``:
  quatf rotation time samples per frame for every joint, translations
  (the ``root`` joint moves forward along +Z, the pelvis bobs), constant
  scales. The walk is periodic with ``period`` frames.
* With ``footik=True`` the SkelRoot opts into the foot IK modifier
  (``passkit:footik:legs``, ``ankleHeight``, ``pelvis``, ``alignFoot``).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from pxr import Gf, Sdf, Usd, UsdGeom, UsdShade, UsdSkel, Vt

from passkit.schema import apply_api

# name, parent, rest position (skeleton space, metres)
_JOINTS = [
    ("root", None, (0.0, 0.0, 0.0)),
    ("pelvis", "root", (0.0, 0.95, 0.0)),
    ("spine", "pelvis", (0.0, 1.10, 0.0)),
    ("chest", "spine", (0.0, 1.30, 0.0)),
    ("neck", "chest", (0.0, 1.50, 0.0)),
    ("head", "neck", (0.0, 1.60, 0.0)),
]
for _side, _x in (("L", 1.0), ("R", -1.0)):
    _JOINTS += [
        (f"{_side}_hip", "pelvis", (0.10 * _x, 0.92, 0.0)),
        (f"{_side}_knee", f"{_side}_hip", (0.10 * _x, 0.50, 0.015)),
        (f"{_side}_ankle", f"{_side}_knee", (0.10 * _x, 0.08, 0.0)),
        (f"{_side}_toe", f"{_side}_ankle", (0.10 * _x, 0.03, 0.16)),
        (f"{_side}_shoulder", "chest", (0.19 * _x, 1.44, 0.0)),
        (f"{_side}_elbow", f"{_side}_shoulder", (0.23 * _x, 1.16, 0.0)),
        (f"{_side}_wrist", f"{_side}_elbow", (0.25 * _x, 0.90, 0.02)),
    ]
JOINT_NAMES = [j[0] for j in _JOINTS]
_PARENT = {j[0]: j[1] for j in _JOINTS}
_REST = {j[0]: np.array(j[2]) for j in _JOINTS}

#: the ankle joint's height above flat ground in the rest pose (``passkit:footik:ankleHeight``)
ANKLE_HEIGHT = 0.08

# segments drawn around bones: (joint that moves it, start, end, width, depth)
_SEGMENTS = [
    ("pelvis", (0.0, 0.86, 0.0), (0.0, 1.10, 0.0), 0.34, 0.20),
    ("spine", (0.0, 1.10, 0.0), (0.0, 1.30, 0.0), 0.32, 0.19),
    ("chest", (0.0, 1.30, 0.0), (0.0, 1.50, 0.0), 0.40, 0.22),
    ("neck", (0.0, 1.48, 0.0), (0.0, 1.60, 0.0), 0.09, 0.09),
    ("head", (0.0, 1.58, 0.01), (0.0, 1.84, 0.01), 0.19, 0.22),
]
for _side, _x in (("L", 1.0), ("R", -1.0)):
    _SEGMENTS += [
        (f"{_side}_hip", (0.10 * _x, 0.92, 0.0), (0.10 * _x, 0.50, 0.015), 0.15, 0.15),
        (f"{_side}_knee", (0.10 * _x, 0.50, 0.015), (0.10 * _x, 0.08, 0.0), 0.11, 0.11),
        (f"{_side}_ankle", (0.10 * _x, 0.05, -0.05), (0.10 * _x, 0.04, 0.19), 0.10, 0.08),
        (f"{_side}_shoulder", (0.19 * _x, 1.44, 0.0), (0.23 * _x, 1.16, 0.0), 0.09, 0.09),
        (f"{_side}_elbow", (0.23 * _x, 1.16, 0.0), (0.25 * _x, 0.90, 0.02), 0.075, 0.075),
        (f"{_side}_wrist", (0.25 * _x, 0.90, 0.02), (0.26 * _x, 0.78, 0.03), 0.06, 0.09),
    ]


def joint_path(name: str) -> str:
    """The UsdSkel joint path of ``name`` (``"root/pelvis/L_hip"``)."""
    parts = [name]
    while _PARENT[parts[-1]] is not None:
        parts.append(_PARENT[parts[-1]])
    return "/".join(reversed(parts))


def preview_material(stage: Usd.Stage, path: str, diffuse, roughness: float = 0.6, metallic: float = 0.0) -> UsdShade.Material:
    mat = UsdShade.Material.Define(stage, path)
    shader = UsdShade.Shader.Define(stage, f"{path}/Surface")
    shader.CreateIdAttr("UsdPreviewSurface")
    shader.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).Set(Gf.Vec3f(*diffuse))
    shader.CreateInput("roughness", Sdf.ValueTypeNames.Float).Set(roughness)
    shader.CreateInput("metallic", Sdf.ValueTypeNames.Float).Set(metallic)
    mat.CreateSurfaceOutput().ConnectToSource(shader.ConnectableAPI(), "surface")
    return mat


# ---------------------------------------------------------------------------------------
# Walk cycle
# ---------------------------------------------------------------------------------------


def _quat(axis, degrees: float) -> Gf.Quatf:
    return Gf.Quatf(Gf.Rotation(Gf.Vec3d(*axis), degrees).GetQuat())


def walk_pose(phase: float) -> tuple[dict[str, Gf.Quatf], dict[str, tuple[float, float, float]]]:
    """Joint rotations and translation offsets at ``phase`` in [0, 1) of the cycle (left leg forward at 0.25)."""
    rot: dict[str, Gf.Quatf] = {}
    offset: dict[str, tuple[float, float, float]] = {}
    w = 2 * math.pi * phase
    for side, shift in (("L", 0.0), ("R", math.pi)):
        p = w + shift
        swing = 24.0 * math.sin(p)  # hip flexion, degrees, + = leg forward
        bend = 6.0 + 38.0 * max(0.0, math.cos(p)) ** 1.5  # knee bends in the swing phase
        hip_rx = -swing  # rotation about +X by a negative angle moves the foot toward +Z
        knee_rx = bend
        rot[f"{side}_hip"] = _quat((1, 0, 0), hip_rx)
        rot[f"{side}_knee"] = _quat((1, 0, 0), knee_rx)
        rot[f"{side}_ankle"] = _quat((1, 0, 0), -0.8 * (hip_rx + knee_rx))
        rot[f"{side}_toe"] = _quat((1, 0, 0), 0.0)
        arm = 0.6 * swing  # + about X swings the arm back: against the same-side leg
        sign = 1.0 if side == "L" else -1.0
        rot[f"{side}_shoulder"] = _quat((1, 0, 0), arm) * _quat((0, 0, 1), 6.0 * sign)
        rot[f"{side}_elbow"] = _quat((1, 0, 0), -18.0 - 8.0 * max(0.0, -math.sin(p)))
        rot[f"{side}_wrist"] = _quat((1, 0, 0), 0.0)
    rot["root"] = _quat((0, 1, 0), 0.0)
    rot["pelvis"] = _quat((0, 1, 0), 5.0 * math.sin(w))
    rot["spine"] = _quat((0, 1, 0), -3.0 * math.sin(w))
    rot["chest"] = _quat((0, 1, 0), -3.0 * math.sin(w)) * _quat((1, 0, 0), 3.0)
    rot["neck"] = _quat((0, 1, 0), 1.5 * math.sin(w))
    rot["head"] = _quat((1, 0, 0), -3.0)
    offset["pelvis"] = (0.0, -0.035 + 0.015 * math.cos(2 * w), 0.0)
    return rot, offset


# ---------------------------------------------------------------------------------------
# Skinned mesh
# ---------------------------------------------------------------------------------------


def _smoothstep(e0: float, e1: float, x: np.ndarray) -> np.ndarray:
    t = np.clip((x - e0) / (e1 - e0), 0.0, 1.0)
    return t * t * (3 - 2 * t)


def _body(rings: int = 5):
    """Points, face counts, face indices, joint indices (V, 4) and weights (V, 4) of the body."""
    index = {n: i for i, n in enumerate(JOINT_NAMES)}
    children: dict[str, list[str]] = {}
    for name, parent, _ in _JOINTS:
        if parent:
            children.setdefault(parent, []).append(name)
    points, counts, faces, jidx, jw = [], [], [], [], []
    for joint, start, end, width, depth in _SEGMENTS:
        a, b = np.array(start), np.array(end)
        axis = b - a
        length = np.linalg.norm(axis)
        axis /= length
        ref = np.array([0.0, 0.0, 1.0]) if abs(axis[2]) < 0.9 else np.array([0.0, 1.0, 0.0])
        side = np.cross(ref, axis)
        side /= np.linalg.norm(side)
        front = np.cross(axis, side)
        base = len(points)
        parent = _PARENT[joint]
        kids = [c for c in children.get(joint, []) if not c.endswith("shoulder") and not c.endswith("hip")]
        child = kids[0] if len(kids) == 1 else None
        for r in range(rings):
            s = r / (rings - 1)
            centre = a + axis * length * s
            for cx, cz in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                points.append(centre + side * cx * width / 2 + front * cz * depth / 2)
                # smooth blend: half into the parent near the start, half into the child near the end
                to_parent = 0.5 * (1 - _smoothstep(0.0, 0.35, s)) if parent and parent != "root" else 0.0
                to_child = 0.5 * _smoothstep(0.65, 1.0, s) if child else 0.0
                own = 1.0 - to_parent - to_child
                infl = [(index[joint], own)]
                if to_parent > 0:
                    infl.append((index[parent], to_parent))
                if to_child > 0:
                    infl.append((index[child], to_child))
                infl += [(0, 0.0)] * (4 - len(infl))
                jidx.append([i for i, _ in infl])
                jw.append([float(w) for _, w in infl])
        for r in range(rings - 1):
            for k in range(4):
                k2 = (k + 1) % 4
                faces += [base + 4 * r + k, base + 4 * r + k2, base + 4 * (r + 1) + k2, base + 4 * (r + 1) + k]  # outward
                counts.append(4)
        last = base + 4 * (rings - 1)
        faces += [base + 0, base + 3, base + 2, base + 1]
        faces += [last + 0, last + 1, last + 2, last + 3]
        counts += [4, 4]
    return np.array(points), counts, faces, np.array(jidx, np.int32), np.array(jw, np.float32)


def make_humanoid(
    stage: Usd.Stage,
    path: str,
    *,
    translate=(0.0, 0.0, 0.0),
    yaw: float = 0.0,
    color=(0.75, 0.45, 0.3),
    start: int = 1,
    end: int = 48,
    period: int = 32,
    speed: float = 1.05,
    phase: float = 0.0,
    footik: bool = True,
    align_foot: bool = False,
) -> dict[str, str]:
    """Define a walking humanoid SkelRoot at ``path``; returns the prim paths it made.

    ``translate`` / ``yaw`` (degrees about +Y) place the SkelRoot; the walk
    covers time codes ``start..end`` with one cycle every ``period`` frames,
    the ``root`` joint moving ``speed`` m/s along the character's +Z at the
    stage's ``timeCodesPerSecond`` (24 when unauthored); ``phase`` offsets the
    cycle. Stage units must be metres, Y up.
    """
    root = UsdSkel.Root.Define(stage, path)
    xf = UsdGeom.Xformable(root.GetPrim())
    xf.AddTranslateOp().Set(Gf.Vec3d(*translate))
    if yaw:
        xf.AddRotateYOp().Set(float(yaw))
    skel = UsdSkel.Skeleton.Define(stage, f"{path}/Skel")
    tokens = Vt.TokenArray([joint_path(n) for n in JOINT_NAMES])
    skel.CreateJointsAttr(tokens)
    skel.CreateJointNamesAttr(Vt.TokenArray(JOINT_NAMES))
    bind = [Gf.Matrix4d().SetTranslate(Gf.Vec3d(*_REST[n])) for n in JOINT_NAMES]
    rest_local = []
    for n in JOINT_NAMES:
        p = _PARENT[n]
        rest_local.append(Gf.Vec3f(*(_REST[n] - (_REST[p] if p else 0.0))))
    skel.CreateBindTransformsAttr(Vt.Matrix4dArray(bind))
    skel.CreateRestTransformsAttr(Vt.Matrix4dArray([Gf.Matrix4d().SetTranslate(Gf.Vec3d(t)) for t in rest_local]))

    anim = UsdSkel.Animation.Define(stage, f"{path}/Skel/Walk")
    anim.CreateJointsAttr(tokens)
    tps = stage.GetTimeCodesPerSecond() or 24.0
    rot_attr = anim.CreateRotationsAttr()
    tr_attr = anim.CreateTranslationsAttr()
    anim.CreateScalesAttr().Set(Vt.Vec3hArray([Gf.Vec3h(1, 1, 1)] * len(JOINT_NAMES)))
    for frame in range(start, end + 1):
        rot, offset = walk_pose(((frame - start) / period + phase) % 1.0)
        rot_attr.Set(Vt.QuatfArray([rot[n] for n in JOINT_NAMES]), frame)
        trans = []
        for n, t in zip(JOINT_NAMES, rest_local):
            dx, dy, dz = offset.get(n, (0.0, 0.0, 0.0))
            if n == "root":
                dz += speed * (frame - start) / tps
            trans.append(Gf.Vec3f(t[0] + dx, t[1] + dy, t[2] + dz))
        tr_attr.Set(Vt.Vec3fArray(trans), frame)
    UsdSkel.BindingAPI.Apply(skel.GetPrim()).CreateAnimationSourceRel().SetTargets([anim.GetPath()])
    UsdSkel.BindingAPI.Apply(root.GetPrim()).CreateSkeletonRel().SetTargets([skel.GetPath()])

    points, counts, faces, jidx, jw = _body()
    body = UsdGeom.Mesh.Define(stage, f"{path}/Body")
    body.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    body.CreatePointsAttr(Vt.Vec3fArray([Gf.Vec3f(*p) for p in points]))
    body.CreateFaceVertexCountsAttr(counts)
    body.CreateFaceVertexIndicesAttr(faces)
    lo, hi = points.min(0), points.max(0)
    body.CreateExtentAttr([Gf.Vec3f(*lo), Gf.Vec3f(*hi)])
    binding = UsdSkel.BindingAPI.Apply(body.GetPrim())
    binding.CreateSkeletonRel().SetTargets([skel.GetPath()])
    binding.CreateJointIndicesPrimvar(False, 4).Set(Vt.IntArray(jidx.ravel().tolist()))
    binding.CreateJointWeightsPrimvar(False, 4).Set(Vt.FloatArray(jw.ravel().tolist()))
    binding.CreateGeomBindTransformAttr(Gf.Matrix4d(1.0))
    mat = preview_material(stage, f"{path}/Looks/Skin", color, 0.55)
    UsdShade.MaterialBindingAPI.Apply(body.GetPrim()).Bind(mat)

    if footik:
        legs = []
        for side in ("L", "R"):
            legs += [joint_path(f"{side}_hip"), joint_path(f"{side}_knee"), joint_path(f"{side}_ankle")]
        apply_api(root.GetPrim(), "PasskitFootIKAPI", {
            "passkit:footik:legs": Vt.TokenArray(legs),
            "passkit:footik:ankleHeight": ANKLE_HEIGHT,
            "passkit:footik:pelvis": joint_path("pelvis"),
            "passkit:footik:alignFoot": bool(align_foot),
        })
    return {"root": path, "skeleton": str(skel.GetPath()), "animation": str(anim.GetPath()), "mesh": str(body.GetPath())}


# ---------------------------------------------------------------------------------------
# Terrain
# ---------------------------------------------------------------------------------------


def gentle_hills(x: np.ndarray, z: np.ndarray) -> np.ndarray:
    """A smooth height function, about +-0.12 m: sums of low-frequency sines."""
    return 0.055 * np.sin(1.15 * x + 0.4) + 0.045 * np.cos(1.6 * z + 0.3) + 0.03 * np.sin(0.8 * x + 1.9 * z + 1.0)


def make_heightfield(
    stage: Usd.Stage,
    path: str,
    *,
    size: float = 8.0,
    cells: int = 16,
    height: Callable[[np.ndarray, np.ndarray], np.ndarray] = gentle_hills,
    material: UsdShade.Material | None = None,
    center=(0.0, 0.0),
    terrain: bool = True,
) -> UsdGeom.Mesh:
    """A ``cells x cells`` quad grid of side ``size`` (``2 * cells**2`` triangles), heights ``height(x, z)``, marked ``passkit:terrain`` unless ``terrain`` is false."""
    n = cells + 1
    xs = np.linspace(-size / 2, size / 2, n) + center[0]
    zs = np.linspace(-size / 2, size / 2, n) + center[1]
    gx, gz = np.meshgrid(xs, zs, indexing="xy")  # row = z, column = x
    gy = height(gx, gz)
    points = np.stack([gx, gy, gz], axis=-1).reshape(-1, 3)
    faces = []
    for r in range(cells):
        for c in range(cells):
            i = r * n + c
            faces += [i, i + n, i + n + 1, i + 1]  # counter-clockwise seen from +Y
    mesh = UsdGeom.Mesh.Define(stage, path)
    mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    mesh.CreatePointsAttr(Vt.Vec3fArray([Gf.Vec3f(*p) for p in points]))
    mesh.CreateFaceVertexCountsAttr([4] * cells * cells)
    mesh.CreateFaceVertexIndicesAttr(faces)
    mesh.CreateExtentAttr([Gf.Vec3f(*points.min(0)), Gf.Vec3f(*points.max(0))])
    if terrain:
        apply_api(mesh.GetPrim(), "PasskitTerrainAPI", {"passkit:terrain": True})
    if material is not None:
        UsdShade.MaterialBindingAPI.Apply(mesh.GetPrim()).Bind(material)
    return mesh
