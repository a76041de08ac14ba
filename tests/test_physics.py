"""The physics stage modifier (plugins/physics, docs/physics.md): UsdPhysics bodies simulated by Bullet,
their motion in the session layer; held against closed forms, against itself (determinism, a lone frame
against a sequence) and against fresh renders."""

from __future__ import annotations

import logging
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, UsdLux, UsdPhysics, UsdShade

from scenes import tiny_profile

from passkit.core.scene.modifiers import apply_modifiers
from passkit.resources import BACKBUFFER
from passkit_physics import Physics
from passkit_physics import mass as mp
from passkit_physics.modifier import OP
from passkit_physics.poses import axis_quat, qfrom_matrix, qmatrix, qslerp

ROOT = Path(__file__).resolve().parents[1]
G = 9.81


# -- stages ---------------------------------------------------------------------------------
def new_stage(up: str = "Y", mpu: float = 1.0, end: int = 72, path: str | None = None) -> Usd.Stage:
    stage = Usd.Stage.CreateNew(path) if path else Usd.Stage.CreateInMemory()
    UsdGeom.SetStageUpAxis(stage, up)
    UsdGeom.SetStageMetersPerUnit(stage, mpu)
    stage.SetStartTimeCode(1)
    stage.SetEndTimeCode(end)
    stage.SetTimeCodesPerSecond(24)
    UsdPhysics.Scene.Define(stage, "/Physics")
    UsdGeom.Xform.Define(stage, "/World")
    return stage


def up_vector(stage: Usd.Stage) -> np.ndarray:
    return np.array([0.0, 0.0, 1.0]) if UsdGeom.GetStageUpAxis(stage) == "Z" else np.array([0.0, 1.0, 0.0])


def ground(stage: Usd.Stage, material: UsdShade.Material | None = None) -> Usd.Prim:
    """A static 20 m x 1 m x 20 m box whose top is at height 0."""
    u = 1.0 / UsdGeom.GetStageMetersPerUnit(stage)
    up = up_vector(stage)
    cube = UsdGeom.Cube.Define(stage, "/World/Ground")
    cube.CreateSizeAttr(u)
    cube.AddTranslateOp().Set(Gf.Vec3d(*(-0.5 * u * up)))
    cube.AddScaleOp().Set(Gf.Vec3f(*np.where(up > 0, 1.0, 20.0)))
    UsdPhysics.CollisionAPI.Apply(cube.GetPrim())
    if material is not None:
        UsdShade.MaterialBindingAPI.Apply(cube.GetPrim()).Bind(material, UsdShade.Tokens.weakerThanDescendants, "physics")
    return cube.GetPrim()


def body(stage: Usd.Stage, path: str, center_m, size_m: float = 0.5, kind=UsdGeom.Cube, collider: bool = True) -> Usd.Prim:
    u = 1.0 / UsdGeom.GetStageMetersPerUnit(stage)
    gprim = kind.Define(stage, path)
    if kind is UsdGeom.Cube:
        gprim.CreateSizeAttr(size_m * u)
    else:
        gprim.CreateRadiusAttr(size_m / 2 * u)
    gprim.AddTranslateOp().Set(Gf.Vec3d(*(np.asarray(center_m, float) * u)))
    UsdPhysics.RigidBodyAPI.Apply(gprim.GetPrim())
    if collider:
        UsdPhysics.CollisionAPI.Apply(gprim.GetPrim())
    return gprim.GetPrim()


def material(stage: Usd.Stage, path: str, restitution: float, friction: float = 0.5) -> UsdShade.Material:
    mat = UsdShade.Material.Define(stage, path)
    api = UsdPhysics.MaterialAPI.Apply(mat.GetPrim())
    api.CreateRestitutionAttr(restitution)
    api.CreateStaticFrictionAttr(friction)
    api.CreateDynamicFrictionAttr(friction)
    return mat


def world_position_m(stage: Usd.Stage, path: str, t) -> np.ndarray:
    m = UsdGeom.Xformable(stage.GetPrimAtPath(path)).ComputeLocalToWorldTransform(Usd.TimeCode(t))
    return np.array(m.ExtractTranslation()) * UsdGeom.GetStageMetersPerUnit(stage)


@pytest.fixture
def tiny(tmp_path) -> str:
    return str(tiny_profile(tmp_path))


def leaning_tower(path: str, boxes: int = 5) -> str:
    """A ground and ``boxes`` 0.4 m boxes each 8 cm further out than the one below: it topples at once."""
    stage = new_stage(end=24, path=path)
    ground(stage)
    for k in range(boxes):
        body(stage, f"/World/Tower/Box{k}", (0.08 * k, 0.2 + 0.401 * k, 0.0), 0.4)
    camera = UsdGeom.Camera.Define(stage, "/World/Cam")
    camera.AddTranslateOp().Set(Gf.Vec3d(0.5, 1.0, 5.0))
    stage.GetRootLayer().Save()
    return path


def run(stage: Usd.Stage, frames, settings=None, modifier=None) -> Physics:
    modifier = modifier or Physics()
    for t in frames:
        apply_modifiers(stage, [modifier], Usd.TimeCode(t), settings or {})
    return modifier


# -- the closed forms -----------------------------------------------------------------------
@pytest.mark.parametrize("up, mpu", [("Y", 1.0), ("Z", 1.0), ("Y", 0.01)], ids=["y-up-metres", "z-up", "centimetres"])
def test_a_dropped_box_falls_as_h_minus_g_t2_over_2_then_rests_without_drift(up, mpu):
    stage = new_stage(up, mpu, end=97)
    ground(stage)
    h, size = 6.0, 0.5  # lands after 1.08 s
    body(stage, "/World/Box", h * up_vector(stage), size)
    heights = []
    modifier = Physics()
    for t in range(1, 98):  # 4 s at 24 fps
        run(stage, [t], modifier=modifier)
        heights.append(world_position_m(stage, "/World/Box", t) @ up_vector(stage))
    heights = np.array(heights)
    seconds = np.arange(97) / 24.0
    free = h - G * seconds**2 / 2
    before = free > size / 2 + 0.02  # frames before contact
    assert before[:25].all()  # the first second, every frame
    assert np.abs(heights[before] - free[before]).max() < 0.01
    rest = heights[seconds >= 1.75]  # the 2.25 s after it has settled
    assert np.abs(rest - size / 2).max() < 0.005
    assert rest.max() - rest.min() < 0.005


def test_restitution_half_on_a_bouncy_ground_bounces_back_to_a_quarter_of_the_drop():
    stage = new_stage(end=48)
    ground(stage, material(stage, "/World/Looks/Bouncy", 1.0))
    r, drop = 0.1, 1.0
    ball = body(stage, "/World/Ball", (0.0, drop + r, 0.0), 2 * r, kind=UsdGeom.Sphere)
    UsdShade.MaterialBindingAPI.Apply(ball).Bind(material(stage, "/World/Looks/Half", 0.5), UsdShade.Tokens.weakerThanDescendants, "physics")
    stage.SetTimeCodesPerSecond(240)  # a time code per substep: the top of the bounce is sampled
    stage.SetEndTimeCode(480)
    modifier = Physics()
    bottoms = []
    for t in range(1, 241):
        run(stage, [t], modifier=modifier)
        bottoms.append(world_position_m(stage, "/World/Ball", t)[1] - r)
    bottoms = np.array(bottoms)
    first = int(np.argmin(bottoms[:150]))  # the first contact, at about 0.45 s
    assert 0.40 < first / 240 < 0.50
    peak = bottoms[first:].max()
    assert abs(peak - drop / 4) < 0.2 * drop / 4, peak


# -- time -----------------------------------------------------------------------------------
def _demo(tmp_path) -> Usd.Stage:
    return Usd.Stage.Open(str(ROOT / "stages" / "physics_demo.usda"))


def _body_paths(stage: Usd.Stage) -> list[str]:
    return [str(p.GetPath()) for p in stage.Traverse() if p.HasAPI(UsdPhysics.RigidBodyAPI)]


def _worlds(stage: Usd.Stage, t) -> np.ndarray:
    cache = UsdGeom.XformCache(Usd.TimeCode(t))
    return np.array([np.array(cache.GetLocalToWorldTransform(stage.GetPrimAtPath(p))) for p in _body_paths(stage)])


def test_a_lone_frame_equals_that_frame_of_a_sequence_and_going_back_restarts_to_the_same_pose(tmp_path):
    sequence = _demo(tmp_path)
    modifier = run(sequence, range(1, 49))
    in_sequence = _worlds(sequence, 40)
    lone = _demo(tmp_path)
    again = run(lone, [40])
    assert np.array_equal(_worlds(lone, 40), in_sequence)  # bit-identical
    assert not np.array_equal(in_sequence, _worlds(sequence, 1))  # things did move
    run(lone, [20], modifier=again)  # before the world's step and never rendered: the world is rebuilt
    assert np.array_equal(_worlds(lone, 20), _worlds(sequence, 20))
    run(lone, [30])  # another Physics instance on the same stage reads the bodies where they are authored
    assert np.array_equal(_worlds(lone, 30), _worlds(sequence, 30))
    state = next(iter(modifier._states.values()))
    assert state.sim.step == 470 and len(state.cache) == 95  # 47 frames of 10 substeps after frame 1, two cached each


@pytest.mark.gl
@pytest.mark.slow
def test_two_runs_export_identical_motion(tmp_path, tiny):
    scene = leaning_tower(str(tmp_path / "tower.usda"))
    before = Path(scene).read_bytes()
    outputs = []
    for k in range(2):
        out = tmp_path / f"modified{k}.usda"
        cmd = [sys.executable, "-m", "passkit", "render", scene, "--profile", tiny, "--pipeline", "forward",
               "--frames", "1:12", "-o", str(tmp_path / f"f{k}_####.png"), "--save-modified", str(out)]
        subprocess.run(cmd, check=True, capture_output=True, text=True)
        outputs.append(out.read_text())
    assert outputs[0] == outputs[1]
    exported = Usd.Stage.Open(str(tmp_path / "modified0.usda"))
    attr = exported.GetPrimAtPath("/World/Tower/Box4").GetAttribute(OP)
    assert attr.GetTimeSamples() == [float(t) for t in range(1, 13)]  # moving from the first substep: every rendered frame
    assert not np.array_equal(np.array(attr.Get(1)), np.array(attr.Get(12)))
    assert Path(scene).read_bytes() == before  # the input is never edited


# -- switches and cost ----------------------------------------------------------------------
def test_physics_enable_false_leaves_every_body_where_it_was_authored(tmp_path):
    stage = _demo(tmp_path)
    authored = _worlds(stage, 1)
    modifier = run(stage, range(1, 25), {"physics.enable": False})
    for t in (1, 12, 24):
        assert np.array_equal(_worlds(stage, t), authored)
    run(stage, range(1, 13), modifier=modifier)  # on: they move
    assert not np.array_equal(_worlds(stage, 12), authored)
    run(stage, [12], {"physics.enable": False}, modifier=modifier)  # off again: the overrides are gone
    assert np.array_equal(_worlds(stage, 12), authored)
    assert not any(spec.properties.get(OP) for spec in _session_specs(stage))


def _session_specs(stage: Usd.Stage):
    layer = stage.GetSessionLayer()
    out = []
    layer.Traverse(Sdf.Path.absoluteRootPath, lambda p: out.append(layer.GetPrimAtPath(p)) if p.IsPrimPath() else None)
    return [s for s in out if s is not None]


@pytest.mark.gl
def test_a_stage_without_usdphysics_is_untouched_and_never_imports_pybullet(tiny):
    code = (
        "import sys\n"
        "from pxr import Usd\n"
        "from passkit.core.renderer import Session\n"
        f"s = Session({str(ROOT / 'stages' / 'basic.usda')!r}, {tiny!r}, None)\n"
        "g = s.compile(); s.prepare(g)\n"
        "for t in (1, 2, 3): s.draw(g, s.scene_at(Usd.TimeCode(t)))\n"
        "print('pybullet' in sys.modules, s.stage.GetSessionLayer().ExportToString().count('xformOp'), round(s.modifier_ms['physics'], 3))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True).stdout.split()
    assert out[:2] == ["False", "0"]


# -- bodies, joints, kinematics ---------------------------------------------------------------
def test_a_kinematic_body_follows_its_animation_and_pushes_a_dynamic_one():
    stage = new_stage(end=48)
    ground(stage)
    pusher = body(stage, "/World/Pusher", (-1.0, 0.25, 0.0), 0.5)
    UsdPhysics.RigidBodyAPI(pusher).CreateKinematicEnabledAttr(True)
    op = UsdGeom.Xformable(pusher).GetOrderedXformOps()[0]
    op.Set(Gf.Vec3d(-1.0, 0.25, 0.0), 1)
    op.Set(Gf.Vec3d(1.0, 0.25, 0.0), 48)
    body(stage, "/World/Crate", (0.0, 0.25, 0.0), 0.5)
    run(stage, range(1, 49))
    assert not stage.GetSessionLayer().GetAttributeAtPath("/World/Pusher." + OP)  # not overridden
    assert np.allclose(world_position_m(stage, "/World/Pusher", 24), (-1.0 + 2.0 * 23 / 47, 0.25, 0.0))
    pushed = world_position_m(stage, "/World/Crate", 48)
    assert pushed[0] > 0.4  # at least the pusher's reach past its start (0.5 m apart, the pusher ends at x = 1)


def _joint_stage(kind):
    stage = new_stage(end=48)
    stage.GetPrimAtPath("/Physics").GetAttribute("physics:gravityMagnitude")
    bob = body(stage, "/World/Bob", (1.0, 2.0, 0.0), 0.2)
    joint = kind.Define(stage, "/World/Joint")
    joint.CreateBody1Rel().SetTargets([bob.GetPath()])
    joint.CreateLocalPos0Attr(Gf.Vec3f(0.0, 2.0, 0.0))  # in the world (no body0)
    joint.CreateLocalPos1Attr(Gf.Vec3f(-1.0, 0.0, 0.0))  # the pivot, in the bob's frame
    return stage, joint


@pytest.mark.parametrize("kind", [UsdPhysics.RevoluteJoint, UsdPhysics.SphericalJoint], ids=["revolute", "spherical"])
def test_a_pendulum_keeps_its_length_and_a_hinge_its_plane(kind):
    stage, joint = _joint_stage(kind)
    if kind is UsdPhysics.RevoluteJoint:
        joint.CreateAxisAttr("Z")
    run(stage, range(1, 49))
    pivot = np.array([0.0, 2.0, 0.0])
    for t in (12, 24, 48):
        p = world_position_m(stage, "/World/Bob", t)
        assert abs(np.linalg.norm(p - pivot) - 1.0) < 0.01
        assert abs(p[2]) < 0.005  # swung in the XY plane (gravity and the start offset lie in it)
    assert world_position_m(stage, "/World/Bob", 12)[1] < 1.5  # it swung down


def test_a_fixed_joint_carries_its_body_and_a_prismatic_one_slides_along_its_axis():
    stage = new_stage(end=24)
    ground(stage)
    a = body(stage, "/World/A", (0.0, 2.0, 0.0), 0.4)
    b = body(stage, "/World/B", (0.5, 2.0, 0.0), 0.2)
    fixed = UsdPhysics.FixedJoint.Define(stage, "/World/Weld")
    fixed.CreateBody0Rel().SetTargets([a.GetPath()])
    fixed.CreateBody1Rel().SetTargets([b.GetPath()])
    fixed.CreateLocalPos0Attr(Gf.Vec3f(0.5, 0.0, 0.0))
    rail = body(stage, "/World/Slider", (3.0, 1.0, 0.0), 0.2)
    slide = UsdPhysics.PrismaticJoint.Define(stage, "/World/Rail")
    slide.CreateBody1Rel().SetTargets([rail.GetPath()])
    slide.CreateAxisAttr("Y")
    slide.CreateLocalPos0Attr(Gf.Vec3f(3.0, 1.0, 0.0))
    run(stage, range(1, 25))
    pa, pb = world_position_m(stage, "/World/A", 18), world_position_m(stage, "/World/B", 18)
    assert pa[1] < 1.0  # they fell
    assert abs(np.linalg.norm(pb - pa) - 0.5) < 0.01
    ps = world_position_m(stage, "/World/Slider", 12)
    assert ps[1] < 0.8 and np.allclose(ps[[0, 2]], (3.0, 0.0), atol=0.005)  # fell along the rail only


# -- bad input ----------------------------------------------------------------------------------
def test_bad_bodies_warn_once_naming_the_prim_and_are_treated_as_documented(caplog):
    stage = new_stage(end=24)
    ground(stage)
    body(stage, "/World/NoCollider", (0.0, 2.0, 0.0), collider=False)
    heavy = body(stage, "/World/ZeroMass", (2.0, 2.0, 0.0))
    UsdPhysics.MassAPI.Apply(heavy).CreateMassAttr(0.0)
    negative = body(stage, "/World/NegativeMass", (4.0, 2.0, 0.0))
    UsdPhysics.MassAPI.Apply(negative).CreateMassAttr(-3.0)
    flat = UsdGeom.Mesh.Define(stage, "/World/Flat")
    flat.CreatePointsAttr([(0, 0, 0), (1, 0, 0), (1, 0, 1), (0, 0, 1)])
    flat.CreateFaceVertexCountsAttr([4])
    flat.CreateFaceVertexIndicesAttr([0, 1, 2, 3])
    flat.AddTranslateOp().Set(Gf.Vec3d(6.0, 2.0, 0.0))
    UsdPhysics.RigidBodyAPI.Apply(flat.GetPrim())
    UsdPhysics.CollisionAPI.Apply(flat.GetPrim())
    UsdPhysics.MeshCollisionAPI.Apply(flat.GetPrim()).CreateApproximationAttr("convexHull")
    joint = UsdPhysics.FixedJoint.Define(stage, "/World/Dangling")
    joint.CreateBody0Rel().SetTargets(["/World/ZeroMass"])
    joint.CreateBody1Rel().SetTargets(["/World/Missing"])
    with caplog.at_level(logging.WARNING, logger="passkit"):
        run(stage, range(1, 25))
    text = "\n".join(r.getMessage() for r in caplog.records)
    assert "/World/NoCollider: physics: has RigidBodyAPI but no usable collider" in text
    assert "/World/ZeroMass: physics: physics:mass = 0.0 is not a positive number" in text
    assert "/World/NegativeMass: physics: physics:mass = -3.0 is not a positive number" in text
    assert "/World/Flat: physics: degenerate collision mesh (its 4 points span no volume); left out" in text
    assert "/World/Flat: physics: has RigidBodyAPI but no usable collider" in text  # and so it stays put
    assert "/World/Dangling: physics: joint body /World/Missing does not exist" in text
    assert len(caplog.records) == 6  # once each, not once per frame
    assert np.allclose(world_position_m(stage, "/World/NoCollider", 24), (0.0, 2.0, 0.0))  # left where authored
    assert np.allclose(world_position_m(stage, "/World/Flat", 24), (6.0, 2.0, 0.0))
    for path in ("/World/ZeroMass", "/World/NegativeMass"):  # mass from density: they fall and land
        assert abs(world_position_m(stage, path, 24)[1] - 0.25) < 0.01


def test_non_finite_or_degenerate_values_warn_and_never_reach_the_stage(caplog):
    stage = new_stage(end=36)
    ground(stage)
    UsdPhysics.Scene(stage.GetPrimAtPath("/Physics")).CreateGravityMagnitudeAttr(float("nan"))
    fast = body(stage, "/World/NanVelocity", (0.0, 2.0, 0.0))
    UsdPhysics.RigidBodyAPI(fast).CreateVelocityAttr(Gf.Vec3f(float("nan"), 0.0, 0.0))
    spin = body(stage, "/World/InfSpin", (1.0, 2.0, 0.0))
    UsdPhysics.RigidBodyAPI(spin).CreateAngularVelocityAttr(Gf.Vec3f(float("inf"), 0.0, 0.0))
    flat = body(stage, "/World/ZeroScale", (2.0, 2.0, 0.0))
    UsdGeom.Xformable(flat).AddScaleOp().Set(Gf.Vec3f(0.0, 1.0, 1.0))
    with caplog.at_level(logging.WARNING, logger="passkit"):
        run(stage, range(1, 37))
    text = "\n".join(r.getMessage() for r in caplog.records)
    assert "/Physics: physics: gravity is not finite" in text
    assert "/World/NanVelocity: physics: physics:velocity is not finite" in text
    assert "/World/InfSpin: physics: physics:angularVelocity is not finite" in text
    assert "/World/ZeroScale: physics: degenerate box collider" in text
    for path in ("/World/NanVelocity", "/World/InfSpin"):  # earth's gravity, from rest: they fell onto the ground
        assert abs(world_position_m(stage, path, 36)[1] - 0.25) < 0.01
    layer = stage.GetSessionLayer()
    written = [np.array(layer.QueryTimeSample(Sdf.Path(f"{p}.{OP}"), t)) for p in _body_paths(stage) if layer.GetAttributeAtPath(f"{p}.{OP}")
               for t in layer.ListTimeSamplesForPath(Sdf.Path(f"{p}.{OP}"))]
    assert len(written) > 20 and all(np.isfinite(m).all() for m in written)  # no non-finite matrix reaches the stage


@pytest.mark.gl
def test_bad_physics_is_warnings_on_the_command_line_never_a_traceback(tmp_path, tiny):
    stage = new_stage(end=3, path=str(tmp_path / "bad.usda"))
    body(stage, "/World/NoCollider", (0.0, 2.0, 0.0), collider=False)
    neg = body(stage, "/World/Neg", (1.0, 2.0, 0.0))
    UsdPhysics.MassAPI.Apply(neg).CreateMassAttr(-1.0)
    stage.GetRootLayer().Save()
    before = (tmp_path / "bad.usda").read_bytes()
    proc = subprocess.run([sys.executable, "-m", "passkit", "render", str(tmp_path / "bad.usda"), "--profile", tiny, "--frames", "1:3", "-o", str(tmp_path / "b_####.png")], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr
    assert "/World/NoCollider: physics:" in proc.stderr and "/World/Neg: physics:" in proc.stderr
    assert (tmp_path / "bad.usda").read_bytes() == before


# -- the sequence renders what fresh renders do -------------------------------------------------
def test_a_physics_sequence_renders_every_frame_as_a_fresh_render_of_its_time(tmp_path, tiny, gl):
    from passkit.core.renderer import Session

    path = str(tmp_path / "falling.usda")
    stage = new_stage(end=8, path=path)
    ground(stage)
    body(stage, "/World/Box", (0.0, 1.0, 0.0), 0.6)
    body(stage, "/World/Other", (0.8, 1.5, 0.0), 0.4)
    sun = UsdLux.DistantLight.Define(stage, "/World/Sun")  # its shadows draw the moving boxes as one merged caster batch
    sun.CreateNormalizeAttr(True)  # colour = intensity (no solid-angle factor)
    UsdLux.ShadowAPI.Apply(sun.GetPrim()).CreateShadowEnableAttr(True)
    sun.CreateIntensityAttr(1.0)  # the schema's fallback is 50000
    sun.AddRotateXYZOp().Set(Gf.Vec3f(-60, 30, 0))
    camera = UsdGeom.Camera.Define(stage, "/World/Cam")
    camera.AddTranslateOp().Set(Gf.Vec3d(0.0, 0.8, 4.0))
    stage.GetRootLayer().Save()

    def frames(times):
        session = Session(path, tiny, "lpp", camera="/World/Cam")
        graph = session.compile()
        session.prepare(graph)
        out = []
        try:
            for t in times:
                session.draw(graph, session.scene_at(Usd.TimeCode(t)))
                out.append((session.read(BACKBUFFER).copy(), session.sync.stats.full))
        finally:
            session.close()
        return out

    sequence = frames(range(1, 9))
    for t, (pixels, full) in zip(range(1, 9), sequence):
        assert np.array_equal(pixels, frames([t])[0][0]), f"frame {t}"
        assert full == (t == 1)  # extracted once; the box only moves
    assert not np.array_equal(sequence[0][0], sequence[-1][0])


# -- the numbers under it -------------------------------------------------------------------------
def test_mass_properties_match_hand_derived_values():
    cube = np.array([(x, y, z) for x in (-0.5, 0.5) for y in (-0.5, 0.5) for z in (-0.5, 0.5)], float)
    faces = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]  # outward
    tris = np.array([t for a, b, c, d in faces for t in ((a, b, c), (a, c, d))])
    props = mp.mesh(cube + 2.0, tris)  # off the origin: the centroid and the inertia about it
    assert props.volume == pytest.approx(1.0)
    assert np.allclose(props.centroid, 2.0)
    assert np.allclose(props.inertia, np.eye(3) / 6)  # m (a^2 + b^2) / 12 for a unit cube
    assert np.allclose(mp.box(np.array([0.5, 0.5, 0.5])).inertia, props.inertia)
    assert mp.sphere(1.0).inertia[0, 0] == pytest.approx(0.4 * 4 / 3 * np.pi)
    ring = 256  # a fine polygonal cylinder approaches the closed form
    angles = np.linspace(0, 2 * np.pi, ring, endpoint=False)
    pts = np.concatenate([np.stack([np.cos(angles), np.sin(angles), np.full(ring, z)], 1) for z in (-1.0, 1.0)] + [[[0, 0, -1.0], [0, 0, 1.0]]])
    i, j = np.arange(ring), (np.arange(ring) + 1) % ring
    cyl = np.concatenate([np.stack([i, j, j + ring], 1), np.stack([i, j + ring, i + ring], 1),
                          np.stack([np.full(ring, 2 * ring), j, i], 1), np.stack([np.full(ring, 2 * ring + 1), i + ring, j + ring], 1)])
    fine, exact = mp.mesh(pts, cyl), mp.cylinder(1.0, 1.0)
    assert fine.volume == pytest.approx(exact.volume, rel=1e-3)
    assert np.allclose(np.diag(fine.inertia), np.diag(exact.inertia), rtol=1e-3)
    # a capsule is its cylinder plus a sphere split at the middle, each half moved out by h
    capsule, h = mp.capsule(0.5, 1.0), 1.0
    hemi_com = 3 * 0.5 / 8
    v_s = 4 / 3 * np.pi * 0.5**3
    side = mp.cylinder(0.5, 1.0).inertia[0, 0] + v_s * (0.4 * 0.25 - hemi_com**2) + v_s * (h + hemi_com) ** 2
    assert capsule.inertia[0, 0] == pytest.approx(side)
    # two unit spheres 2 m apart: the parallel-axis theorem
    parts = [mp.MassPart(1.0, np.array([x, 0.0, 0.0]), np.array([0.0, 0.0, 0.0, 1.0]), mp.sphere(0.5)) for x in (-1.0, 1.0)]
    total, com, inertia = mp.combine(parts)
    assert total == 2.0 and np.allclose(com, 0.0)
    assert np.allclose(np.diag(inertia), [2 * 0.1, 2 * 0.1 + 2 * 1.0, 2 * 0.1 + 2 * 1.0])


def test_quaternion_helpers():
    q = axis_quat(np.array([0.0, 0.6, 0.8]), 1.1)
    assert np.allclose(qfrom_matrix(qmatrix(q)), q)
    a, b = axis_quat(np.array([0.0, 0.0, 1.0]), 0.2), axis_quat(np.array([0.0, 0.0, 1.0]), 1.0)
    assert np.allclose(qslerp(a, b, 0.5), axis_quat(np.array([0.0, 0.0, 1.0]), 0.6))
    assert np.allclose(qslerp(a, -b, 0.5), axis_quat(np.array([0.0, 0.0, 1.0]), 0.6))  # the shorter arc


@pytest.mark.parametrize("how", ["filtered pair", "collision groups"])
def test_filtered_bodies_pass_through_each_other(how):
    stage = new_stage(end=36)
    ground(stage)
    lower = body(stage, "/World/Lower", (0.0, 0.25, 0.0), 0.5)
    upper = body(stage, "/World/Upper", (0.0, 1.5, 0.0), 0.5)
    if how == "filtered pair":
        UsdPhysics.FilteredPairsAPI.Apply(upper).CreateFilteredPairsRel().SetTargets([lower.GetPath()])
    else:
        a, b = UsdPhysics.CollisionGroup.Define(stage, "/World/GroupA"), UsdPhysics.CollisionGroup.Define(stage, "/World/GroupB")
        a.CreateFilteredGroupsRel().SetTargets([b.GetPath()])
        a.GetCollidersCollectionAPI().CreateIncludesRel().SetTargets([lower.GetPath()])
        b.GetCollidersCollectionAPI().CreateIncludesRel().SetTargets([upper.GetPath()])
    run(stage, range(1, 37))
    # both rest on the ground, one inside the other, instead of stacked
    assert abs(world_position_m(stage, "/World/Upper", 36)[1] - 0.25) < 0.01
    assert abs(world_position_m(stage, "/World/Lower", 36)[1] - 0.25) < 0.01
