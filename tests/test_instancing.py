"""PointInstancer and native instancing: the same pixels as explicit copies, one upload per prototype, bad input."""

from __future__ import annotations

import logging
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, UsdLux
from scenes import tiny_profile

import passkit
from passkit.core.output.image import read_image
from passkit.core.renderer import Session

W, H = 160, 120
PROFILES = ["desktop", "iphone4s"]  # one instanced draw per part; one draw per copy


def base_stage(path: Path) -> Usd.Stage:
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    ground = UsdGeom.Mesh.Define(stage, "/Ground")
    ground.CreatePointsAttr([(-4, 0, -4), (4, 0, -4), (4, 0, 4), (-4, 0, 4)])
    ground.CreateFaceVertexCountsAttr([4])
    ground.CreateFaceVertexIndicesAttr([0, 3, 2, 1])
    ground.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    sun = UsdLux.DistantLight.Define(stage, "/Sun")
    sun.CreateNormalizeAttr(True)  # colour = intensity (no solid-angle factor)
    sun.CreateIntensityAttr(1.2)
    sun.AddRotateXYZOp().Set(Gf.Vec3f(-55, 30, 0))
    UsdLux.ShadowAPI.Apply(sun.GetPrim()).CreateShadowEnableAttr(True)
    cam = UsdGeom.Camera.Define(stage, "/Cam")
    cam.CreateClippingRangeAttr(Gf.Vec2f(0.1, 50.0))
    cam.AddTransformOp().Set(Gf.Matrix4d().SetLookAt(Gf.Vec3d(6, 6, 8), Gf.Vec3d(0, 0, 0), Gf.Vec3d(0, 1, 0)).GetInverse())
    return stage


def scatter(n: int = 24, seed: int = 1):
    rng = np.random.default_rng(seed)
    pos = np.c_[rng.uniform(-3, 3, n), rng.uniform(0.3, 1.0, n), rng.uniform(-3, 3, n)]
    quat = rng.normal(size=(n, 4))
    quat /= np.linalg.norm(quat, axis=1, keepdims=True)
    return pos, quat, rng.uniform(0.2, 0.5, (n, 3)), rng.integers(0, 2, n)


def instancer_stage(path: Path, *, half_quaternions: bool = True, invisible=(3, 7), inactive=(5,)) -> Path:
    """A PointInstancer of a (translated) cube and a sphere: mixed prototypes, orientations, scales, masks."""
    stage = base_stage(path)
    pos, quat, scales, idx = scatter()
    pi = UsdGeom.PointInstancer.Define(stage, "/PI")
    pi.AddTranslateOp().Set(Gf.Vec3d(0.5, 0, 0))
    box = UsdGeom.Cube.Define(stage, "/PI/Protos/Box")
    box.AddTranslateOp().Set(Gf.Vec3d(0, 0.2, 0))  # the prototype root's own transform counts
    ball = UsdGeom.Sphere.Define(stage, "/PI/Protos/Ball")
    pi.CreatePrototypesRel().SetTargets([box.GetPath(), ball.GetPath()])
    pi.CreateProtoIndicesAttr(idx.tolist())
    pi.CreatePositionsAttr([Gf.Vec3f(*p) for p in pos])
    if half_quaternions:
        pi.CreateOrientationsAttr([Gf.Quath(float(w), float(x), float(y), float(z)) for x, y, z, w in quat])
    else:  # the newer float quaternions
        pi.GetPrim().CreateAttribute("orientationsf", Sdf.ValueTypeNames.QuatfArray).Set([Gf.Quatf(float(w), float(x), float(y), float(z)) for x, y, z, w in quat])
    pi.CreateScalesAttr([Gf.Vec3f(*s) for s in scales])
    pi.CreateInvisibleIdsAttr(list(invisible))
    pi.CreateIdsAttr(list(range(len(idx))))
    for i in inactive:
        pi.DeactivateId(i)
    stage.GetRootLayer().Save()
    return path


def explicit_copies(path: Path, instancer: Path) -> Path:
    """The same scene with one Xform + gprim per instance, placed at ComputeInstanceTransformsAtTime."""
    stage = base_stage(path)
    ref = Usd.Stage.Open(str(instancer))
    pi = UsdGeom.PointInstancer(ref.GetPrimAtPath("/PI"))
    t = Usd.TimeCode.Default()
    xforms = pi.ComputeInstanceTransformsAtTime(t, t)
    mask = np.asarray(pi.ComputeMaskAtTime(t) or [True] * len(pi.GetProtoIndicesAttr().Get()), bool)
    kept = np.asarray(pi.GetProtoIndicesAttr().Get())[mask]
    parent = UsdGeom.Xformable(ref.GetPrimAtPath("/PI")).GetLocalTransformation()
    for k, (m, j) in enumerate(zip(xforms, kept)):
        xf = UsdGeom.Xform.Define(stage, f"/Copies/C{k}")
        xf.AddTransformOp().Set(m * parent)
        (UsdGeom.Cube if j == 0 else UsdGeom.Sphere).Define(stage, f"/Copies/C{k}/Shape")
    stage.GetRootLayer().Save()
    return path


def render_png(tmp_path: Path, stage: Path, profile: str, name: str, pipeline: str = "lpp") -> np.ndarray:
    out = tmp_path / f"{name}_{profile}_{pipeline}.png"
    passkit.render(str(stage), str(out), profile=str(tiny_profile(tmp_path, W, H, inherits=profile)), pipeline=pipeline, camera="/Cam")
    return read_image(str(out))[0][..., :3]


@pytest.mark.gl
@pytest.mark.parametrize("profile", PROFILES)
@pytest.mark.parametrize("pipeline", ["lpp", "forward"])
def test_point_instancer_draws_like_its_explicit_copies(tmp_path, profile, pipeline):
    instanced = instancer_stage(tmp_path / "instanced.usda")
    explicit = explicit_copies(tmp_path / "explicit.usda", instanced)
    a = render_png(tmp_path, instanced, profile, "instanced", pipeline)
    b = render_png(tmp_path, explicit, profile, "explicit", pipeline)
    assert (a.max(-1) > 0.1).mean() > 0.3  # the scene is there
    close = (np.abs(a - b) <= 0.03).all(axis=-1)
    assert close.mean() >= 0.995, close.mean()


def test_instance_masks_and_prototype_transforms(tmp_path):
    """invisibleIds and inactiveIds drop instances; each prototype gprim is one mesh of its instances."""
    scene = Session(str(instancer_stage(tmp_path / "i.usda")), "desktop").scene_at(Usd.TimeCode.Default())
    _, _, _, idx = scatter()
    keep = np.ones(len(idx), bool)
    keep[[3, 7, 5]] = False
    instanced = {m.path: m for m in scene.meshes if m.instances is not None}
    assert set(instanced) == {"/PI/Protos/Box", "/PI/Protos/Ball"}
    assert len(instanced["/PI/Protos/Box"].instances) == int(((idx == 0) & keep).sum())
    assert len(instanced["/PI/Protos/Ball"].instances) == int(((idx == 1) & keep).sum())
    box = instanced["/PI/Protos/Box"]
    assert np.allclose(box.world, np.eye(4))
    # the instance matrices include the prototype root's translate (0, 0.2, 0) under each instance's rotation and scale
    pos, quat, scales, _ = scatter()
    first = np.flatnonzero((idx == 0) & keep)[0]
    want_origin = pos[first] + np.array([0.5, 0, 0]) + Gf.Rotation(Gf.Quatd(*[float(v) for v in (quat[first][3], *quat[first][:3])])).TransformDir(Gf.Vec3d(0, 0.2 * scales[first][1], 0))
    np.testing.assert_allclose(box.instances[0][:3, 3], want_origin, atol=2e-3)  # half-float quaternions


@pytest.mark.gl
def test_float_quaternions_orientationsf(tmp_path):
    a = render_png(tmp_path, instancer_stage(tmp_path / "h.usda"), "desktop", "half")
    b = render_png(tmp_path, instancer_stage(tmp_path / "f.usda", half_quaternions=False), "desktop", "float")
    assert ((np.abs(a - b) <= 0.03).all(axis=-1)).mean() >= 0.995


def test_nested_instancers_multiply(tmp_path):
    """An instancer inside a prototype: every outer instance carries every inner one."""
    path = tmp_path / "nested.usda"
    stage = base_stage(path)
    outer = UsdGeom.PointInstancer.Define(stage, "/Outer")
    inner = UsdGeom.PointInstancer.Define(stage, "/Outer/Protos/Row")
    UsdGeom.Cube.Define(stage, "/Outer/Protos/Row/Protos/Box").CreateSizeAttr(0.4)
    inner.CreatePrototypesRel().SetTargets(["/Outer/Protos/Row/Protos/Box"])
    inner.CreateProtoIndicesAttr([0, 0, 0])
    inner.CreatePositionsAttr([(x, 0.2, 0) for x in (-1.0, 0.0, 1.0)])
    outer.CreatePrototypesRel().SetTargets(["/Outer/Protos/Row"])
    outer.CreateProtoIndicesAttr([0, 0])
    outer.CreatePositionsAttr([(0, 0, -1.5), (0, 0, 1.5)])
    stage.GetRootLayer().Save()
    scene = Session(str(path), "desktop").scene_at(Usd.TimeCode.Default())
    (box,) = [m for m in scene.meshes if m.instances is not None]
    origins = sorted(map(tuple, np.round(box.instances[:, :3, 3], 6)))
    assert origins == sorted((x, 0.2, z) for x in (-1.0, 0.0, 1.0) for z in (-1.5, 1.5))


def native_stage(path: Path, instanceable: bool) -> Path:
    stage = base_stage(path)
    proto = UsdGeom.Xform.Define(stage, "/Prototypes/Crate")
    UsdGeom.Cube.Define(stage, "/Prototypes/Crate/Box").CreateSizeAttr(0.8)
    UsdGeom.Sphere.Define(stage, "/Prototypes/Crate/Ball").AddTranslateOp().Set(Gf.Vec3d(0, 0.8, 0))
    stage.GetPrimAtPath("/Prototypes").SetSpecifier(Sdf.SpecifierClass)
    for i, x in enumerate((-2.0, 0.0, 2.0)):
        inst = UsdGeom.Xform.Define(stage, f"/Crates/C{i}")
        inst.GetPrim().GetReferences().AddInternalReference("/Prototypes/Crate")
        inst.AddTranslateOp().Set(Gf.Vec3d(x, 0.4, 0))
        inst.GetPrim().SetInstanceable(instanceable)
    stage.GetRootLayer().Save()
    return path


def vertex_uploads(stage: Path, profile: str, tmp_path: Path) -> int:
    """Vertex buffers the scene's meshes upload in one frame (GpuBatch vbos)."""
    session = Session(str(stage), str(tiny_profile(tmp_path, W, H, inherits=profile)), "lpp", camera="/Cam")
    scene = session.scene_at(session.default_time())
    graph = session.compile()
    session.prepare(graph)
    try:
        session.draw(graph, scene)
        return sum(len(gpu.batches) for gpu in session._geometry.meshes(scene))
    finally:
        session.close()


@pytest.mark.gl
@pytest.mark.parametrize("profile", PROFILES)
def test_native_instances_share_one_upload_and_draw_the_same(tmp_path, profile):
    instanced, plain = native_stage(tmp_path / "inst.usda", True), native_stage(tmp_path / "plain.usda", False)
    session = Session(str(instanced), str(tiny_profile(tmp_path, W, H, inherits=profile)), "lpp", camera="/Cam")
    scene = session.scene_at(session.default_time())
    grouped = [m for m in scene.meshes if m.instances is not None]
    assert len(grouped) == 2 and all(len(m.instances) == 3 for m in grouped)  # the box and the ball, three crates each
    plain_scene = Session(str(plain), "desktop").scene_at(Usd.TimeCode.Default())
    assert sum(m.instances is None for m in plain_scene.meshes) == 7  # ground + 3 boxes + 3 balls
    assert vertex_uploads(instanced, profile, tmp_path) == 3 and vertex_uploads(plain, profile, tmp_path) == 7  # one per prototype gprim
    a, b = render_png(tmp_path, instanced, profile, "inst"), render_png(tmp_path, plain, profile, "plain")
    assert ((np.abs(a - b) <= 0.03).all(axis=-1)).mean() >= 0.995


@pytest.mark.gl
@pytest.mark.parametrize(
    "break_it, message",
    [
        (lambda pi: pi.CreateProtoIndicesAttr([0, 1, 0, 5]), "protoIndices holds 5, outside the 2 prototypes"),
        (lambda pi: pi.CreatePositionsAttr([(0, 0, 0)] * 3), "positions has 3 values for 4 protoIndices"),
        (lambda pi: pi.CreateScalesAttr([(1, 1, 1)] * 2), "scales has 2 values for 4 protoIndices"),
    ],
    ids=["proto-index-out-of-range", "positions-count", "scales-count"],
)
def test_bad_instancers_warn_once_naming_the_prim(tmp_path, break_it, message):
    path = tmp_path / "bad.usda"
    stage = base_stage(path)
    pi = UsdGeom.PointInstancer.Define(stage, "/Bad")
    UsdGeom.Cube.Define(stage, "/Bad/Protos/A")
    UsdGeom.Sphere.Define(stage, "/Bad/Protos/B")
    pi.CreatePrototypesRel().SetTargets(["/Bad/Protos/A", "/Bad/Protos/B"])
    pi.CreateProtoIndicesAttr([0, 1, 0, 1])
    pi.CreatePositionsAttr([(x, 0.5, 0) for x in range(4)])
    break_it(pi)
    stage.GetRootLayer().Save()
    proc = subprocess.run([sys.executable, "-m", "passkit", "render", str(path), "-o", str(tmp_path / "bad.png"),
                           "--profile", str(tiny_profile(tmp_path, 48, 32))], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    lines = [ln for ln in proc.stderr.splitlines() if "/Bad" in ln]
    assert len(lines) == 1 and message in lines[0] and lines[0].startswith("passkit: warning:"), proc.stderr
    assert "Traceback" not in proc.stderr and "Warning: in" not in proc.stderr  # USD's own diagnostics are not reached
    assert (tmp_path / "bad.png").is_file()


def test_a_missing_prototype_target_is_skipped_with_a_warning(tmp_path, caplog):
    path = tmp_path / "missing.usda"
    stage = base_stage(path)
    pi = UsdGeom.PointInstancer.Define(stage, "/PI")
    UsdGeom.Cube.Define(stage, "/PI/Protos/A")
    pi.CreatePrototypesRel().SetTargets(["/PI/Protos/A", "/Nowhere"])
    pi.CreateProtoIndicesAttr([0, 1])
    pi.CreatePositionsAttr([(0, 0.5, 0), (1, 0.5, 0)])
    stage.GetRootLayer().Save()
    with caplog.at_level(logging.WARNING, logger="passkit"):
        scene = Session(str(path), "desktop").scene_at(Usd.TimeCode.Default())
    (cube,) = [m for m in scene.meshes if m.instances is not None]
    assert len(cube.instances) == 1
    assert [r.getMessage() for r in caplog.records if "/Nowhere" in r.getMessage()] == ["/PI: prototype /Nowhere is not a prim on the stage; its instances are skipped"]
