"""passkit_footik: the two-joint solver's properties, its degenerate cases, and the modifier on the demo stage."""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, UsdSkel, Vt

import passkit_footik
from passkit.core.scene.modifiers import apply_modifiers
from passkit.terrain import terrain_from_stage
from passkit.errors import PasskitError
from passkit_footik import FootIK, solve_two_joint, solve_two_joint_detail
from passkit_footik.solver import best_theta, rotate_about

ROOT = Path(__file__).resolve().parents[1]
DEMO = ROOT / "stages" / "footik_demo.usda"
LEGS = [("root/pelvis/L_hip", "root/pelvis/L_hip/L_knee", "root/pelvis/L_hip/L_knee/L_ankle"),
        ("root/pelvis/R_hip", "root/pelvis/R_hip/R_knee", "root/pelvis/R_hip/R_knee/R_ankle")]
ANKLE_HEIGHT = 0.08


def _cases(n, seed=0):
    rng = np.random.default_rng(seed)
    hip = rng.uniform(-2, 2, (n, 3))
    knee = hip + rng.standard_normal((n, 3)) * rng.uniform(0.2, 2.0, (n, 1))
    foot = knee + rng.standard_normal((n, 3)) * rng.uniform(0.2, 2.0, (n, 1))
    target = hip + rng.standard_normal((n, 3)) * rng.uniform(0.1, 3.0, (n, 1))
    return hip, knee, foot, target


# --------------------------------------------------------------------------- solver


def test_public_api_shapes():
    knee, foot = passkit_footik.solve_two_joint([0, 1, 0], [0, 0.5, 0.05], [0, 0, 0], [0.1, 0.1, 0.2])
    assert isinstance(knee, np.ndarray) and knee.shape == (3,) and foot.shape == (3,)
    k, f = solve_two_joint(*_cases(5))
    assert k.shape == f.shape == (5, 3)


def test_bone_lengths_reach_and_extension_on_thousands_of_cases():
    hip, knee, foot, target = _cases(5000)
    out = solve_two_joint_detail(hip, knee, foot, target)
    k2, f2 = out["knee"], out["foot"]
    l1 = np.linalg.norm(knee - hip, axis=1)
    l2 = np.linalg.norm(foot - knee, axis=1)
    np.testing.assert_allclose(np.linalg.norm(k2 - hip, axis=1), l1, rtol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(f2 - k2, axis=1), l2, rtol=1e-9)
    d = np.linalg.norm(target - hip, axis=1)
    reach = (d <= l1 + l2) & (d >= np.abs(l1 - l2))
    assert 1000 < reach.sum() < 4900  # both kinds are exercised
    assert np.all(np.linalg.norm(f2 - target, axis=1)[reach] <= 1e-9 * (1 + l1 + l2)[reach])
    far = d > l1 + l2
    axis = (target - hip) / d[:, None]
    # unreachable: fully extended toward the target
    np.testing.assert_allclose(k2[far], hip[far] + axis[far] * l1[far, None], atol=1e-9)
    np.testing.assert_allclose(f2[far], hip[far] + axis[far] * (l1 + l2)[far, None], atol=1e-9)
    near = d < np.abs(l1 - l2)  # closer than the legs can fold: the nearest point toward the target
    np.testing.assert_allclose(f2[near], hip[near] + axis[near] * np.abs(l1 - l2)[near, None], atol=1e-9)


def test_chosen_knee_matches_a_brute_force_sweep_of_theta():
    hip, knee, foot, _ = _cases(3000, seed=1)
    rng = np.random.default_rng(11)
    l1, l2 = np.linalg.norm(knee - hip, axis=1), np.linalg.norm(foot - knee, axis=1)
    direction = rng.standard_normal((len(hip), 3))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    target = hip + direction * rng.uniform(np.abs(l1 - l2), l1 + l2)[:, None]  # reachable: a circle of knees
    out = solve_two_joint_detail(hip, knee, foot, target)
    a, v = out["axis"], out["v"]
    k = (knee - hip) / np.linalg.norm(knee - hip, axis=1, keepdims=True)
    strength = np.hypot(out["A"], out["B"])
    ok = strength > 1e-3  # where cos(delta) is not (nearly) flat in theta
    assert ok.mean() > 0.9

    def cos_delta(theta):
        return np.einsum("ij,ij->i", rotate_about(v, a, theta), k)

    grid = np.linspace(-np.pi, np.pi, 721)
    values = np.stack([cos_delta(np.full(len(a), t)) for t in grid], axis=1)
    best = grid[np.argmax(values, axis=1)]
    lo, hi = best - 2 * np.pi / 720, best + 2 * np.pi / 720
    for _ in range(80):  # golden-section refinement of the sweep's best sample
        m1 = hi - (hi - lo) * 0.618033988749895
        m2 = lo + (hi - lo) * 0.618033988749895
        left = cos_delta(m1) > cos_delta(m2)
        hi = np.where(left, m2, hi)
        lo = np.where(left, lo, m1)
    brute = 0.5 * (lo + hi)
    diff = np.angle(np.exp(1j * (out["theta"] - brute)))
    assert np.abs(diff[ok]).max() < 1e-6
    knee_brute = hip + out["l1"][:, None] * rotate_about(v, a, brute)
    err = np.linalg.norm(out["knee"] - knee_brute, axis=1) / out["l1"]
    assert err[ok].max() < 1e-6


def test_second_derivative_test_picks_the_maximum():
    rng = np.random.default_rng(2)
    A, B = rng.standard_normal(1000), rng.standard_normal(1000)
    A[:10] = 0.0  # atan(B / A) at A = 0
    theta = best_theta(A, B)
    assert np.all(-A * np.sin(theta) + B * np.cos(theta) < 1e-12)  # first derivative zero
    assert np.all(-A * np.cos(theta) - B * np.sin(theta) < 0)  # second derivative negative: a maximum
    np.testing.assert_allclose(np.cos(theta - np.arctan2(B, A)), 1.0, atol=1e-12)


def test_degenerate_cases_are_finite_and_documented():
    H = np.zeros(3)
    # target at the hip, equal bones: foot at the hip, thigh keeps the artist's direction
    k, f = solve_two_joint(H, [0, -1, 0.1], [0, -2, 0], H)
    assert np.allclose(f, H) and np.allclose(k, [0, -1, 0.1])
    # target at the hip, unequal bones: folded toward the artist's hip-foot direction
    k, f = solve_two_joint(H, [0, -1, 0], [0, -1.5, 0.2], H)
    assert np.isfinite(k).all() and np.isfinite(f).all()
    assert np.isclose(np.linalg.norm(k), 1.0) and np.isclose(np.linalg.norm(f - k), np.hypot(0.5, 0.2))
    # zero-length thigh: knee stays at the hip, the foot goes l2 toward the target
    k, f = solve_two_joint(H, H, [0, -2, 0], [3, 0, 0])
    assert np.allclose(k, H) and np.allclose(f, [2, 0, 0])
    # zero-length shin: foot on the knee, thigh toward the target
    k, f = solve_two_joint(H, [0, -1, 0], [0, -1, 0], [0, -0.5, 0.2])
    assert np.allclose(k, f) and np.isclose(np.linalg.norm(k), 1) and np.allclose(np.cross(k, [0, -0.5, 0.2]), 0)
    # both zero
    k, f = solve_two_joint(H, H, H, [1, 2, 3])
    assert np.allclose(k, H) and np.allclose(f, H)
    # artist's knee on the hip-target line: bend the way the artist's knee sits off its hip-foot
    # line (the foot is forward, +z, so that knee is behind the line: -z)
    k, f = solve_two_joint(H, [0, -1, 0], [0, -1.2, 0.9], [0, -1.5, 0])
    assert np.allclose(f, [0, -1.5, 0]) and k[2] < -0.5 and abs(k[0]) < 1e-12
    # straight artist leg on the line: theta = 0, the arbitrary law-of-cosines solution
    k, f = solve_two_joint(H, [0, -1, 0], [0, -2, 0], [0, -1.5, 0])
    assert np.isfinite(k).all() and np.isclose(np.linalg.norm(k), 1) and np.allclose(f, [0, -1.5, 0])


# --------------------------------------------------------------------------- batched pose maths


def test_shortest_arc_hand_derived_cases():
    from passkit_footik.pose import shortest_arc

    # a quarter turn about +Z takes +X to +Y (row vectors: x @ R = y)
    R = shortest_arc([1.0, 0, 0], [0, 2.0, 0])[0]
    np.testing.assert_allclose(R, [[0, 1, 0], [-1, 0, 0], [0, 0, 1]], atol=1e-15)
    # 60 degrees in the XZ plane, about -Y: the Rodrigues matrix for that angle
    a, b = np.array([1.0, 0, 0]), np.array([0.5, 0, -np.sqrt(3) / 2])
    c, s = 0.5, np.sqrt(3) / 2
    rot_y = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])  # column form, +60 degrees about +Y
    np.testing.assert_allclose(shortest_arc(a, b)[0], rot_y.T, atol=1e-15)
    # degenerate: zero vectors and parallel ones give the identity; opposite ones a half turn
    np.testing.assert_array_equal(shortest_arc(np.zeros((2, 3)), [[1.0, 0, 0], [0, 0, 1]]), np.broadcast_to(np.eye(3), (2, 3, 3)))
    np.testing.assert_array_equal(shortest_arc([0, 0, 1.0], [0, 0, 3.0])[0], np.eye(3))
    half = shortest_arc([0, 1.0, 0], [0, -1.0, 0])[0]
    np.testing.assert_allclose(np.array([0, 1.0, 0]) @ half, [0, -1, 0], atol=1e-15)
    np.testing.assert_allclose(half @ half.T, np.eye(3), atol=1e-15)
    assert np.isclose(np.linalg.det(half), 1.0)


def test_shortest_arc_properties_on_random_pairs():
    from passkit_footik.pose import shortest_arc

    rng = np.random.default_rng(4)
    a, b = rng.standard_normal((500, 3)), rng.standard_normal((500, 3)) * rng.uniform(0.1, 3, (500, 1))
    R = shortest_arc(a, b)
    ua, ub = a / np.linalg.norm(a, axis=1, keepdims=True), b / np.linalg.norm(b, axis=1, keepdims=True)
    np.testing.assert_allclose(np.einsum("ni,nij->nj", ua, R), ub, atol=1e-12)  # a onto b
    np.testing.assert_allclose(R @ R.transpose(0, 2, 1), np.broadcast_to(np.eye(3), R.shape), atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-12)
    axis = np.cross(a, b)
    np.testing.assert_allclose(np.einsum("ni,nij->nj", axis, R), axis, atol=1e-12)  # no turn about anything but a x b
    angle = np.arccos(np.clip(np.einsum("ij,ij->i", ua, ub), -1, 1))
    np.testing.assert_allclose(np.arccos(np.clip((np.trace(R, axis1=1, axis2=2) - 1) / 2, -1, 1)), angle, atol=1e-7)


def test_joint_levels_match_a_recursive_composition():
    from passkit_footik.pose import JointLevels

    rng = np.random.default_rng(6)
    roots, depth_of = 2, [-1, -1]
    parent = [0, 0]
    for level in range(4):  # joints sorted by depth, each under a root or a joint of the level above
        above = [s for s, d in enumerate(depth_of) if d == level - 1] if level else [0, 1]
        for _ in range(3):
            parent.append(int(rng.choice(above)))
            depth_of.append(level)
    S = len(parent)
    local = np.tile(np.eye(4), (S, 1, 1))
    local[:, :3, :3] = rng.standard_normal((S, 3, 3))
    local[:, 3, :3] = rng.standard_normal((S, 3))
    world = np.empty_like(local)
    world[:roots] = local[:roots]

    def composed(s):  # row vectors: local @ parent's world
        return world[s] if s < roots else local[s] @ composed(parent[s])

    levels = JointLevels(roots, np.array(parent), np.array(depth_of))
    levels.concat(local, world)
    for s in range(roots, S):
        np.testing.assert_allclose(world[s], composed(s), rtol=1e-12, atol=1e-12)
    changed = world.copy()
    local[roots + 3] = np.eye(4)  # a depth-1 joint: recomposing from level 1 must match a full pass
    levels.concat(local, changed, first=1)
    levels.concat(local, world)
    np.testing.assert_array_equal(changed, world)


# --------------------------------------------------------------------------- modifier on the demo


def _pose(stage, time):
    cache = UsdSkel.Cache()
    root = UsdSkel.Root(stage.GetPrimAtPath("/World/Walker"))
    cache.Populate(root, Usd.PrimDefaultPredicate)
    query = cache.GetSkelQuery(UsdSkel.Skeleton(stage.GetPrimAtPath("/World/Walker/Skel")))
    world = np.array(query.ComputeJointWorldTransforms(UsdGeom.XformCache(time)))[:, 3, :3]  # Y-up metres: passkit world
    order = [str(j) for j in query.GetJointOrder()]
    return {name: world[i] for i, name in enumerate(order)}


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.mark.skipif(not DEMO.exists(), reason="stages/footik_demo.usda not generated")
def test_demo_ankles_on_target_no_knee_flips_inputs_unchanged():
    before = _digest(DEMO)
    stage = Usd.Stage.Open(str(DEMO))
    artist_stage = Usd.Stage.Open(str(DEMO))
    artist_stage.SetEditTarget(artist_stage.GetSessionLayer())
    terrain = terrain_from_stage(artist_stage, Usd.TimeCode(1))
    mpu = UsdGeom.GetStageMetersPerUnit(stage)
    modifier = FootIK()
    prev_bend = None
    frames = range(int(stage.GetStartTimeCode()), int(stage.GetEndTimeCode()) + 1)
    assert len(frames) >= 24
    drops = []
    for frame in frames:
        t = Usd.TimeCode(frame)
        assert apply_modifiers(stage, [modifier], t, {}) == ["footik"]
        drops.append(modifier.state(stage).last["/World/Walker"]["pelvis_drop"])
        artist, posed = _pose(artist_stage, t), _pose(stage, t)
        bends = []
        for hip, knee, ankle in LEGS:
            # the target, independently: down from above the artist's ankle
            hit, point, normal = terrain.raycast_down([artist[ankle] + [0, 2, 0]])
            assert hit[0]
            target = point[0] + ANKLE_HEIGHT * mpu * normal[0]
            assert np.linalg.norm(posed[ankle] - target) < 1e-3 * mpu, (frame, ankle)
            # bone lengths kept
            for a, b in ((hip, knee), (knee, ankle)):
                assert abs(np.linalg.norm(posed[a] - posed[b]) - np.linalg.norm(artist[a] - artist[b])) < 1e-6
            line = posed[ankle] - posed[hip]
            line /= np.linalg.norm(line)
            off = posed[knee] - posed[hip]
            bend = off - (off @ line) * line
            bends.append(bend / np.linalg.norm(bend))
            assert bend[2] > 0  # knees bend forward (+Z, the walking direction)
        if prev_bend is not None:
            for b0, b1 in zip(prev_bend, bends):
                assert b0 @ b1 > 0.8  # no knee flip between consecutive frames
        prev_bend = bends
    assert max(drops) > 0.01  # the terrain made the pelvis go down somewhere
    for layer in stage.GetUsedLayers():
        if layer != stage.GetSessionLayer():
            assert not layer.dirty
    assert stage.GetSessionLayer().GetAttributeAtPath("/World/Walker/Skel/Walk.rotations") is not None
    assert _digest(DEMO) == before


@pytest.mark.skipif(not DEMO.exists(), reason="stages/footik_demo.usda not generated")
def test_repeated_frames_do_not_feed_back_and_other_times_keep_the_animation():
    stage = Usd.Stage.Open(str(DEMO))
    reference = Usd.Stage.Open(str(DEMO))
    rotations = stage.GetAttributeAtPath("/World/Walker/Skel/Walk.rotations")
    ref_rot = reference.GetAttributeAtPath("/World/Walker/Skel/Walk.rotations")
    modifier = FootIK()
    apply_modifiers(stage, [modifier], Usd.TimeCode(5), {})
    first = rotations.Get(5)
    apply_modifiers(stage, [modifier], Usd.TimeCode(5), {})
    assert rotations.Get(5) == first  # solved from the artist's pose again, not from the override
    assert first != ref_rot.Get(5)
    assert rotations.Get(6) == ref_rot.Get(6) and rotations.Get(30) == ref_rot.Get(30)


@pytest.mark.skipif(not DEMO.exists(), reason="stages/footik_demo.usda not generated")
def test_zup_centimetre_wrapper_gives_the_same_world_result(tmp_path):
    """The demo referenced into a Z-up cm stage (scaled and rotated back): same passkit-world ankles."""
    wrapper = Usd.Stage.CreateNew(str(tmp_path / "zup.usda"))
    UsdGeom.SetStageUpAxis(wrapper, UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(wrapper, 0.01)
    xf = UsdGeom.Xform.Define(wrapper, "/World")
    xf.AddRotateXOp().Set(90.0)  # Y-up content in a Z-up stage
    xf.AddScaleOp().Set(Gf.Vec3f(100.0))
    xf.GetPrim().GetReferences().AddReference(str(DEMO), "/World")
    wrapper.GetPrimAtPath("/World/Walker").CreateAttribute("passkit:footik:ankleHeight", Sdf.ValueTypeNames.Float).Set(ANKLE_HEIGHT * 100)
    wrapper.SetStartTimeCode(1)
    wrapper.SetEndTimeCode(48)
    wrapper.GetRootLayer().Save()
    plain = Usd.Stage.Open(str(DEMO))
    zup = Usd.Stage.Open(str(tmp_path / "zup.usda"))
    m1, m2 = FootIK(), FootIK()
    for frame in (3, 17):
        t = Usd.TimeCode(frame)
        apply_modifiers(plain, [m1], t, {})
        apply_modifiers(zup, [m2], t, {})
        a = m1.state(plain).last["/World/Walker"]["targets"]
        b = m2.state(zup).last["/World/Walker"]["targets"]
        np.testing.assert_allclose(a, b, atol=1e-5)  # targets in passkit world (metres, +Y up)


def _leg_stage(tmp_path, legs, **extra):
    layer = Sdf.Layer.CreateNew(str(tmp_path / f"bad{len(list(tmp_path.iterdir()))}.usda"))
    layer.subLayerPaths.append(str(DEMO))
    stage = Usd.Stage.Open(layer)
    prim = stage.GetPrimAtPath("/World/Walker")
    prim.CreateAttribute("passkit:footik:legs", Sdf.ValueTypeNames.TokenArray).Set(legs)
    for name, (type_name, value) in extra.items():
        prim.CreateAttribute(f"passkit:footik:{name}", type_name).Set(value)
    return stage


@pytest.mark.skipif(not DEMO.exists(), reason="stages/footik_demo.usda not generated")
def test_malformed_attributes_are_errors_naming_the_prim(tmp_path):
    with pytest.raises(PasskitError, match=r"/World/Walker: passkit:footik:legs must list hip, knee and ankle"):
        FootIK().applies(_leg_stage(tmp_path, ["root/pelvis/L_hip"]), {})
    with pytest.raises(PasskitError, match=r"no Skeleton under it has all the joints"):
        FootIK().applies(_leg_stage(tmp_path, ["a", "b", "c"]), {})
    with pytest.raises(PasskitError, match=r"must descend from"):
        FootIK().applies(_leg_stage(tmp_path, [LEGS[0][1], LEGS[0][0], LEGS[0][2]]), {})
    with pytest.raises(PasskitError, match=r"passkit:footik:pelvis nope is not a joint"):
        FootIK().applies(_leg_stage(tmp_path, [j for leg in LEGS for j in leg], pelvis=(Sdf.ValueTypeNames.Token, "nope")), {})


@pytest.mark.skipif(not DEMO.exists(), reason="stages/footik_demo.usda not generated")
def test_enable_setting_and_registration():
    from passkit.core.registry import build_registry

    reg = build_registry()
    assert "footik" in reg.modifiers and "footik.enable" in reg.declared_settings()
    stage = Usd.Stage.Open(str(DEMO))
    assert apply_modifiers(stage, [FootIK()], Usd.TimeCode(1), {"footik.enable": False}) == []


@pytest.mark.gl
@pytest.mark.skipif(not DEMO.exists(), reason="stages/footik_demo.usda not generated")
def test_render_save_modified_exports_the_override(tmp_path):
    from passkit.core.renderer import render

    before = _digest(DEMO)
    saved = tmp_path / "modified.usda"
    result = render(str(DEMO), str(tmp_path / "f_#.png"), times=[2, 3], save_modified=str(saved))
    assert result.outputs[-1] == str(saved) and saved.exists()
    assert _digest(DEMO) == before
    out = Usd.Stage.Open(str(saved))
    ref = Usd.Stage.Open(str(DEMO))
    rot, ref_rot = (s.GetAttributeAtPath("/World/Walker/Skel/Walk.rotations") for s in (out, ref))
    assert rot.Get(2) != ref_rot.Get(2) and rot.Get(3) != ref_rot.Get(3)
    assert rot.Get(10) == ref_rot.Get(10)
    with pytest.raises(PasskitError, match="that is the input stage"):
        render(str(DEMO), str(tmp_path / "x.png"), save_modified=str(DEMO))


@pytest.mark.skipif(not DEMO.exists(), reason="stages/footik_demo.usda not generated")
def test_align_foot_turns_the_foot_to_the_terrain_normal(tmp_path):
    stage = _leg_stage(tmp_path, [j for leg in LEGS for j in leg])
    stage.GetPrimAtPath("/World/Walker").GetAttribute("passkit:footik:alignFoot").Set(True)
    artist_stage = Usd.Stage.Open(str(DEMO))
    modifier = FootIK()
    t = Usd.TimeCode(9)
    apply_modifiers(stage, [modifier], t, {})
    normals = modifier.state(stage).last["/World/Walker"]["normals"]

    def rotations(s):
        cache = UsdSkel.Cache()
        cache.Populate(UsdSkel.Root(s.GetPrimAtPath("/World/Walker")), Usd.PrimDefaultPredicate)
        q = cache.GetSkelQuery(UsdSkel.Skeleton(s.GetPrimAtPath("/World/Walker/Skel")))
        w = np.array(q.ComputeJointWorldTransforms(UsdGeom.XformCache(t)))
        order = [str(j) for j in q.GetJointOrder()]
        return [w[order.index(leg[2])][:3, :3].T for leg in LEGS]  # column-vector rotations

    for new, old, n in zip(rotations(stage), rotations(artist_stage), normals):
        turned = new @ old.T @ np.array([0.0, 1.0, 0.0])
        np.testing.assert_allclose(turned, n, atol=1e-5)
        assert n[1] < 0.9999  # the terrain is not flat there


# --------------------------------------------------------------------------- vectorised modifier vs a per-leg reference

SEED = ROOT / "stages" / "iphone_demo.usda"


def _arc_reference(a, b):
    """Shortest-arc rotation (3x3, column vectors) taking direction a onto b, one pair at a time."""
    na, nb = np.linalg.norm(a), np.linalg.norm(b)
    if na < 1e-12 or nb < 1e-12:
        return np.eye(3)
    a, b = a / na, b / nb
    axis = np.cross(a, b)
    s = np.linalg.norm(axis)
    c = float(np.clip(a @ b, -1.0, 1.0))
    if s < 1e-12:
        if c > 0:
            return np.eye(3)
        e = np.eye(3)[int(np.argmin(np.abs(a)))]
        p = e - (e @ a) * a
        p /= np.linalg.norm(p)
        return 2.0 * np.outer(p, p) - np.eye(3)
    k = axis / s
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + s * kx + (1 - c) * kx @ kx


def _reference_frame(stage: Usd.Stage, terrain, time: Usd.TimeCode) -> dict:
    """Foot IK computed the straightforward way (docs/footik.md section 2): per SkelRoot, per leg, one
    ray, one solve and one joint at a time, world matrices from UsdSkel.ConcatJointTransforms after
    every stage. Returns {SkelAnimation path: (translations, rotations)} of what the modifier must
    write at ``time`` (rigs whose rays all miss are left out)."""
    from passkit.stage import stage_up_axis_matrix
    from passkit_footik.modifier import MAX_REACH

    artist_stage = Usd.Stage.Open(stage.GetRootLayer())  # the input files only
    to_world = stage_up_axis_matrix(stage)
    xforms = UsdGeom.XformCache(time)
    mpu = UsdGeom.GetStageMetersPerUnit(stage)
    up = np.array([0.0, 1.0, 0.0])
    out = {}
    for prim in artist_stage.Traverse():
        if not prim.IsA(UsdSkel.Root) or not prim.GetAttribute("passkit:footik:legs").HasAuthoredValue():
            continue
        names = [str(n) for n in prim.GetAttribute("passkit:footik:legs").Get()]
        height = float(prim.GetAttribute("passkit:footik:ankleHeight").Get() or 0.0) * mpu
        pelvis_name = str(prim.GetAttribute("passkit:footik:pelvis").Get() or "")
        align = bool(prim.GetAttribute("passkit:footik:alignFoot").Get())
        cache = UsdSkel.Cache()
        cache.Populate(UsdSkel.Root(prim), Usd.PrimDefaultPredicate)
        skel = next(UsdSkel.Skeleton(p) for p in Usd.PrimRange(prim) if p.IsA(UsdSkel.Skeleton))
        query = cache.GetSkelQuery(skel)
        order = [str(j) for j in query.GetJointOrder()]
        anim = UsdSkel.Animation(query.GetAnimQuery().GetPrim())
        anim_order = [str(j) for j in anim.GetJointsAttr().Get()]
        topology = query.GetTopology()
        parents = list(topology.GetParentIndices())
        root = to_world @ np.array(xforms.GetLocalToWorldTransform(stage.GetPrimAtPath(skel.GetPath())), np.float64).T
        local = [np.array(m, np.float64).T for m in query.ComputeJointLocalTransforms(time)]  # column vectors

        def world():
            skel_space = UsdSkel.ConcatJointTransforms(topology, Vt.Matrix4dArray([Gf.Matrix4d(*m.T.flatten()) for m in local]))
            return [root @ np.array(m, np.float64).T for m in skel_space]

        def parent_world(w, j):
            return root if parents[j] < 0 else w[parents[j]]

        legs = [tuple(order.index(n) for n in names[i:i + 3]) for i in range(0, len(names), 3)]
        artist = world()
        reach = [np.linalg.norm(artist[k][:3, 3] - artist[h][:3, 3]) + np.linalg.norm(artist[a][:3, 3] - artist[k][:3, 3]) for h, k, a in legs]
        longest = max(3 * (r + height) + 1e-6 for r in reach)
        rays = [terrain.raycast_down([artist[a][:3, 3] + (r + height) * up], max_distance=longest) for (h, k, a), r in zip(legs, reach)]
        hits = [(bool(hit[0]), point[0] + height * normal[0], normal[0]) for hit, point, normal in rays]
        if not any(hit for hit, _, _ in hits):
            continue
        changed = set()
        if pelvis_name:
            p = order.index(pelvis_name)
            drop = 0.0
            for (h, k, a), r, (hit, target, _) in zip(legs, reach, hits):
                if hit:
                    w = artist[h][:3, 3] - target
                    disc = w[1] ** 2 - w @ w + (MAX_REACH * r) ** 2
                    drop = max(drop, w[1] - np.sqrt(disc) if disc >= 0 else max(w[1], 0.0))
            if drop > 0:
                moved = artist[p].copy()
                moved[1, 3] -= drop
                local[p] = np.linalg.inv(parent_world(artist, p)) @ moved
                changed.add(p)
        current = world()
        solved = {}
        for n, ((h, k, a), (hit, target, _)) in enumerate(zip(legs, hits)):
            if hit:
                solved[n] = solve_two_joint(current[h][:3, 3], current[k][:3, 3], current[a][:3, 3], target)
        for stage_joints in ((0, 1, 0), (1, 2, 1)):  # hips aim knees, then knees aim ankles
            joint, child, which = stage_joints
            for n, leg in enumerate(legs):
                if n in solved:
                    j, c = leg[joint], leg[child]
                    turned = current[j].copy()
                    origin = turned[:3, 3]
                    turned[:3, :3] = _arc_reference(current[c][:3, 3] - origin, solved[n][which] - origin) @ turned[:3, :3]
                    local[j] = np.linalg.inv(parent_world(current, j)) @ turned
                    changed.add(j)
            current = world()
        for n, (h, k, a) in enumerate(legs):
            if n in solved:
                foot = current[a].copy()
                foot[:3, :3] = (_arc_reference(up, hits[n][2]) if align else np.eye(3)) @ artist[a][:3, :3]
                local[a] = np.linalg.inv(parent_world(current, a)) @ foot
                changed.add(a)
        translations = np.array(anim.GetTranslationsAttr().Get(time), np.float64)
        rotations = [Gf.Quatf(q) for q in anim.GetRotationsAttr().Get(time)]
        for j in changed:
            i = anim_order.index(order[j])
            t, r, _ = UsdSkel.DecomposeTransform(Gf.Matrix4d(*local[j].T.flatten()))
            if pelvis_name and j == order.index(pelvis_name):
                translations[i] = t
            q = Gf.Quatf(r)
            if q.GetReal() * rotations[i].GetReal() + Gf.Dot(q.GetImaginary(), rotations[i].GetImaginary()) < 0:
                q = -q
            rotations[i] = q
        out[str(anim.GetPrim().GetPath())] = (translations, np.array([[q.GetReal(), *q.GetImaginary()] for q in rotations]))
    return out


def _variant(tmp_path, base: Path, name: str) -> Usd.Stage:
    """``base`` under a sublayer that changes every SkelRoot: alignFoot on; no pelvis (legs that cannot
    reach stay fully extended); or the first walker moved onto the terrain's +X edge (one foot off it)."""
    layer = Sdf.Layer.CreateNew(str(tmp_path / f"{base.stem}_{name}.usda"))
    layer.subLayerPaths.append(str(base))
    stage = Usd.Stage.Open(layer)
    source = Usd.Stage.Open(str(base))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.GetStageUpAxis(source))
    UsdGeom.SetStageMetersPerUnit(stage, UsdGeom.GetStageMetersPerUnit(source))
    roots = [p for p in stage.Traverse() if p.IsA(UsdSkel.Root)]
    for prim in roots:
        if name == "align":
            prim.GetAttribute("passkit:footik:alignFoot").Set(True)
        elif name == "no_pelvis":
            prim.GetAttribute("passkit:footik:pelvis").Set("")
    if name == "edge":
        hi = terrain_from_stage(stage, Usd.TimeCode(1)).hi
        op = UsdGeom.Xformable(roots[0]).GetOrderedXformOps()[0]
        op.Set(Gf.Vec3d(float(hi[0]), 0.0, op.Get()[2]))
    return stage


@pytest.mark.skipif(not (DEMO.exists() and SEED.exists()), reason="stages not generated")
@pytest.mark.parametrize("variant", ["as_authored", "align", "no_pelvis", "edge"])
@pytest.mark.parametrize("base", [DEMO, SEED], ids=["footik_demo", "iphone_demo"])
def test_vectorised_modifier_matches_a_per_leg_reference(tmp_path, base, variant):
    stage = Usd.Stage.Open(str(base)) if variant == "as_authored" else _variant(tmp_path, base, variant)
    terrain = terrain_from_stage(stage, Usd.TimeCode(1))  # static terrain: one for every time code
    modifier = FootIK()
    drops, misses, unreachable, tilted = [], 0, 0, 0
    for time in (1, 6.5, 12, 30, 45):
        t = Usd.TimeCode(time)
        apply_modifiers(stage, [modifier], t, {})
        expected = _reference_frame(stage, terrain, t)
        assert expected, (variant, time)
        for anim, (translations, rotations) in expected.items():
            got_t = np.array(stage.GetAttributeAtPath(anim + ".translations").Get(t), np.float64)
            got_r = np.array([[q.GetReal(), *q.GetImaginary()] for q in stage.GetAttributeAtPath(anim + ".rotations").Get(t)])
            np.testing.assert_allclose(got_t, translations, atol=1e-6, err_msg=f"{anim} {time}")
            np.testing.assert_allclose(got_r, rotations, atol=1e-6, err_msg=f"{anim} {time}")
        for rig in modifier.state(stage).rigs:
            last = modifier.state(stage).last[rig.root]
            drops.append(last["pelvis_drop"])
            misses += int((~last["hit"]).sum())
            tilted += int((last["normals"][last["hit"], 1] < 0.9999).sum())
            if variant == "no_pelvis":
                pose = _pose_of(stage, rig, t)
                for leg, target, hit in zip(rig.legs, last["targets"], last["hit"]):
                    reach = np.linalg.norm(pose[leg.knee] - pose[leg.hip]) + np.linalg.norm(pose[leg.ankle] - pose[leg.knee])
                    unreachable += int(hit and np.linalg.norm(target - pose[leg.hip]) > reach - 1e-9)
    # the cases the variants are for were exercised
    if variant in ("as_authored", "align"):
        assert max(drops) > 0.03
    if variant == "align":
        assert tilted > 0
    if variant == "no_pelvis":
        assert max(drops) == 0.0 and unreachable > 0
    if variant == "edge":
        assert misses > 0


def _pose_of(stage, rig, time):
    """World joint positions (passkit world, Y-up metres stages only) after the modifier, by skeleton joint index."""
    cache = UsdSkel.Cache()
    cache.Populate(UsdSkel.Root(stage.GetPrimAtPath(rig.root)), Usd.PrimDefaultPredicate)
    query = cache.GetSkelQuery(UsdSkel.Skeleton(stage.GetPrimAtPath(rig.skeleton)))
    return np.array(query.ComputeJointWorldTransforms(UsdGeom.XformCache(time)))[:, 3, :3]
