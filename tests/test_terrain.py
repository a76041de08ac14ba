"""passkit.terrain: the uniform-grid, vectorised ray-terrain query against a brute-force reference."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom

from passkit.terrain import Terrain, terrain_from_stage

ROOT = Path(__file__).resolve().parents[1]
DEMO = ROOT / "stages" / "footik_demo.usda"


def _heightfield(n=12, size=6.0, seed=3):
    rng = np.random.default_rng(seed)
    xs = np.linspace(-size / 2, size / 2, n + 1)
    gx, gz = np.meshgrid(xs, xs)
    gy = 0.2 * np.sin(1.3 * gx) * np.cos(0.9 * gz) + 0.02 * rng.standard_normal(gx.shape)
    verts = np.stack([gx, gy, gz], -1).reshape(-1, 3)
    tris = []
    for r in range(n):
        for c in range(n):
            i = r * (n + 1) + c
            tris += [[i, i + n + 1, i + n + 2], [i, i + n + 2, i + 1]]
    return verts, np.array(tris)


def _brute(verts, tris, o, d, tmax=np.inf):
    """Every ray against every triangle (no grid), nearest t; the reference."""
    v0, v1, v2 = verts[tris[:, 0]], verts[tris[:, 1]], verts[tris[:, 2]]
    e1, e2 = v1 - v0, v2 - v0
    best = np.full(len(o), np.inf)
    for i in range(len(o)):
        p = np.cross(d[i], e2)
        det = np.einsum("ij,ij->i", e1, p)
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = 1 / det
            tv = o[i] - v0
            u = np.einsum("ij,ij->i", tv, p) * inv
            q = np.cross(tv, e1)
            v = (q @ d[i]) * inv
            t = np.einsum("ij,ij->i", e2, q) * inv
        ok = (np.abs(det) > 1e-14) & (u >= 0) & (v >= 0) & (u + v <= 1) & (t >= 0) & (t <= tmax)
        if ok.any():
            best[i] = t[ok].min()
    return best


def test_vertical_rays_on_a_flat_grid_hit_with_up_normals():
    verts, tris = _heightfield()
    verts[:, 1] = 0.25
    terrain = Terrain(verts, tris)
    o = np.array([[0.1, 2.0, -0.3], [2.9, 5.0, 2.9], [-2.99, 1.0, 0.0]])
    hit, point, normal = terrain.raycast_down(o)
    assert hit.all()
    np.testing.assert_allclose(point[:, 1], 0.25, atol=1e-12)
    np.testing.assert_allclose(point[:, [0, 2]], o[:, [0, 2]], atol=1e-12)
    np.testing.assert_allclose(normal, [[0, 1, 0]] * 3, atol=1e-12)


def test_random_rays_match_brute_force():
    verts, tris = _heightfield()
    terrain = Terrain(verts, tris)
    rng = np.random.default_rng(0)
    n = 600
    o = np.column_stack([rng.uniform(-4, 4, n), rng.uniform(-1, 2, n), rng.uniform(-4, 4, n)])
    d = rng.standard_normal((n, 3))
    d[: n // 2] = [0, -1, 0] + 0.3 * rng.standard_normal((n // 2, 3))  # mostly downward, some not
    hit, point, normal = terrain.raycast(o, d)
    ref = _brute(verts, tris, o, d)
    assert np.array_equal(hit, np.isfinite(ref))
    assert hit.sum() > n // 4
    t = np.einsum("ij,ij->i", point[hit] - o[hit], d[hit]) / np.einsum("ij,ij->i", d[hit], d[hit])
    np.testing.assert_allclose(t, ref[hit], rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(normal[hit], axis=1), 1.0, atol=1e-12)
    assert np.all(np.einsum("ij,ij->i", normal[hit], d[hit]) <= 1e-12)  # normals face the ray
    assert np.isnan(point[~hit]).all() and np.isnan(normal[~hit]).all()


def test_max_distance_horizontal_rays_and_misses():
    verts, tris = _heightfield()
    terrain = Terrain(verts, tris)
    o = np.array([[0.0, 1.0, 0.0], [0.0, 1.0, 0.0], [10.0, 1.0, 0.0], [-5.0, 0.0, 0.3], [0.0, -1.0, 0.0]])
    d = np.array([[0, -1, 0], [0, -1, 0], [0, -1, 0], [1, 0, 0], [0, -1, 0]], float)
    hit, point, _ = terrain.raycast(o, d, max_distance=np.inf)
    assert hit.tolist() == [True, True, False, True, False]  # off the terrain; below it looking down
    ref = _brute(verts, tris, o[3:4], d[3:4])
    assert abs((point[3, 0] + 5.0) - ref[0]) < 1e-9  # a horizontal ray crossing many cells
    hit2, _, _ = terrain.raycast(o[:1], d[:1], max_distance=0.5)
    assert not hit2[0]  # the ground is about 1 m below


def test_rays_from_below_get_downward_normals():
    verts, tris = _heightfield()
    verts[:, 1] = 0.0
    hit, _, normal = Terrain(verts, tris).raycast([[0.2, -1.0, 0.1]], [0.0, 1.0, 0.0])
    assert hit[0] and np.allclose(normal[0], [0, -1, 0])


def test_smooth_normals_interpolate_vertex_normals():
    verts = np.array([[0, 0, 0], [0, 0, 1], [1, 0, 0]], float)
    tris = np.array([[0, 1, 2]])
    normals = np.array([[0, 1, 0], [0, 1, 0], [np.sin(0.4), np.cos(0.4), 0]])
    terrain = Terrain(verts, tris, normals)
    _, _, n = terrain.raycast_down([[0.5, 1, 0.25], [0.01, 1, 0.01]])
    assert n[0, 0] > 0.1 and abs(np.linalg.norm(n[0]) - 1) < 1e-12
    assert n[1, 0] < 0.01


def test_empty_terrain_misses():
    hit, point, normal = Terrain(np.zeros((0, 3)), np.zeros((0, 3), int)).raycast_down([[0, 1, 0]])
    assert not hit.any() and np.isnan(point).all()


def _zup_cm_stage(path: Path) -> Usd.Stage:
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(stage, 0.01)
    mesh = UsdGeom.Mesh.Define(stage, "/Ground")
    mesh.CreatePointsAttr([Gf.Vec3f(-100, -100, 20), Gf.Vec3f(100, -100, 20), Gf.Vec3f(100, 100, 20), Gf.Vec3f(-100, 100, 20)])
    mesh.CreateFaceVertexCountsAttr([4])
    mesh.CreateFaceVertexIndicesAttr([0, 1, 2, 3])
    mesh.GetPrim().CreateAttribute("passkit:terrain", Sdf.ValueTypeNames.Bool).Set(True)
    other = UsdGeom.Mesh.Define(stage, "/NotTerrain")
    other.CreatePointsAttr([Gf.Vec3f(-100, -100, 50), Gf.Vec3f(100, -100, 50), Gf.Vec3f(100, 100, 50)])
    other.CreateFaceVertexCountsAttr([3])
    other.CreateFaceVertexIndicesAttr([0, 1, 2])
    stage.GetRootLayer().Save()
    return stage


def test_terrain_from_stage_folds_up_axis_and_units(tmp_path):
    stage = _zup_cm_stage(tmp_path / "zup.usda")
    cache: dict = {}
    terrain = terrain_from_stage(stage, Usd.TimeCode.Default(), _cache=cache)
    assert terrain.triangle_count == 2  # only the passkit:terrain mesh
    hit, point, normal = terrain.raycast_down([[0.3, 5.0, -0.2]])
    assert hit[0]
    np.testing.assert_allclose(point[0], [0.3, 0.2, -0.2], atol=1e-9)  # z = 20 cm up -> world y = 0.2 m
    np.testing.assert_allclose(normal[0], [0, 1, 0], atol=1e-9)
    assert terrain_from_stage(stage, Usd.TimeCode.Default(), _cache=cache) is terrain  # unchanged: cached


@pytest.mark.skipif(not DEMO.exists(), reason="stages/footik_demo.usda not generated")
def test_demo_terrain_from_stage_matches_extracted_meshes():
    from passkit.core.scene.extract import extract_scene

    stage = Usd.Stage.Open(str(DEMO))
    a = terrain_from_stage(stage, Usd.TimeCode(1))
    b = Terrain.from_meshes(extract_scene(stage, Usd.TimeCode(1)).meshes)
    assert a.triangle_count == b.triangle_count >= 300
    rng = np.random.default_rng(1)
    o = np.column_stack([rng.uniform(-3.9, 3.9, 200), np.full(200, 2.0), rng.uniform(-3.9, 3.9, 200)])
    ha, pa, na = a.raycast_down(o)
    hb, pb, nb = b.raycast_down(o)
    assert ha.all() and hb.all()
    np.testing.assert_allclose(pa, pb, atol=1e-6)
    np.testing.assert_allclose(na, nb, atol=1e-5)


def _cluster_terrain(seed=5):
    """The heightfield plus 600 tiny triangles in one corner: one grid cell far fuller than the rest."""
    verts, tris = _heightfield()
    rng = np.random.default_rng(seed)
    centres = np.column_stack([rng.uniform(2.6, 2.9, 600), rng.uniform(0.3, 0.4, 600), rng.uniform(2.6, 2.9, 600)])
    small = np.concatenate([centres, centres + [0.01, 0, 0], centres + [0, 0, 0.01]])
    n = len(verts)
    extra = np.column_stack([np.arange(600), np.arange(600) + 1200, np.arange(600) + 600]) + n
    return np.concatenate([verts, small]), np.concatenate([tris, extra])


@pytest.mark.parametrize("make", [_heightfield, _cluster_terrain], ids=["even grid", "one crowded cell"])
def test_raycast_down_is_raycast_straight_down(make):
    verts, tris = make()
    rng = np.random.default_rng(2)
    normals = rng.standard_normal(verts.shape) * 0.2 + [0, 1, 0]
    terrain = Terrain(verts, tris, normals / np.linalg.norm(normals, axis=1, keepdims=True))
    n = 400
    o = np.column_stack([rng.uniform(-3.5, 3.5, n), rng.uniform(-0.5, 2.0, n), rng.uniform(-3.5, 3.5, n)])
    o[:40, ::2] = verts[rng.integers(0, len(verts), 40)][:, ::2]  # over vertices and edges: ties between triangles
    o[40:60, ::2] = rng.uniform(2.6, 2.9, (20, 2))  # over the crowded cell
    o[60:65, 0] = 7.0  # off the grid
    for max_distance in (np.inf, 0.8, rng.uniform(0.0, 2.5, n)):
        down = terrain.raycast_down(o, max_distance)
        ref = terrain.raycast(o, [0.0, -1.0, 0.0], max_distance)
        for a, b in zip(down, ref):
            np.testing.assert_array_equal(a, b)
        assert 0 < down[0].sum() < n
    t = o[down[0], 1] - down[1][down[0], 1]
    np.testing.assert_allclose(t, _brute(verts, tris, o[down[0]], np.tile([0.0, -1.0, 0.0], (int(down[0].sum()), 1)))[np.arange(int(down[0].sum()))], atol=1e-9)


def _ground_stage(path: Path) -> Usd.Stage:
    """A Y-up metre stage: a 4 m square terrain mesh at height 0 under /World/Ground (an Xform) under /World."""
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    UsdGeom.Xform.Define(stage, "/World")
    ground = UsdGeom.Mesh.Define(stage, "/World/Ground/Mesh")
    ground.CreatePointsAttr([Gf.Vec3f(-2, 0, -2), Gf.Vec3f(2, 0, -2), Gf.Vec3f(2, 0, 2), Gf.Vec3f(-2, 0, 2)])
    ground.CreateFaceVertexCountsAttr([4])
    ground.CreateFaceVertexIndicesAttr([0, 1, 2, 3])
    ground.GetPrim().CreateAttribute("passkit:terrain", Sdf.ValueTypeNames.Bool).Set(True)
    UsdGeom.Xform.Define(stage, "/World/Ground")
    stage.GetRootLayer().Save()
    return stage


def _height_under(terrain, x=0.3, z=0.1):
    hit, point, _ = terrain.raycast_down([[x, 10.0, z]])
    return float(point[0, 1]) if hit[0] else None


def test_stage_terrain_is_kept_while_static_and_follows_edits(tmp_path):
    from pxr import UsdLux

    from passkit.terrain import StageTerrain

    stage = _ground_stage(tmp_path / "ground.usda")
    cache = StageTerrain(stage)
    first = cache.at(stage, Usd.TimeCode(1))
    assert cache.at(stage, Usd.TimeCode(7)) is first  # static: one terrain for every frame
    assert _height_under(first) == 0.0
    stage.SetEditTarget(stage.GetSessionLayer())
    UsdLux.DistantLight.Define(stage, "/World/Sun").CreateIntensityAttr(2.0)  # not terrain: kept
    stage.GetPrimAtPath("/World/Sun").GetAttribute("inputs:intensity").Set(3.0)
    assert cache.at(stage, Usd.TimeCode(2)) is first
    UsdGeom.Xformable(stage.GetPrimAtPath("/World/Ground")).AddTranslateOp().Set(Gf.Vec3d(0, 0.5, 0))  # an ancestor moves
    moved = cache.at(stage, Usd.TimeCode(2))
    assert moved is not first and _height_under(moved) == 0.5
    raised = UsdGeom.Mesh.Define(stage, "/World/Sun/Shelf")  # a new terrain mesh under a prim that was not watched
    raised.CreatePointsAttr([Gf.Vec3f(0, 1, 0), Gf.Vec3f(1, 1, 0), Gf.Vec3f(1, 1, 1), Gf.Vec3f(0, 1, 1)])
    raised.CreateFaceVertexCountsAttr([4])
    raised.CreateFaceVertexIndicesAttr([0, 1, 2, 3])
    raised.GetPrim().CreateAttribute("passkit:terrain", Sdf.ValueTypeNames.Bool).Set(True)
    assert _height_under(cache.at(stage, Usd.TimeCode(2))) == 1.0


def test_stage_terrain_is_kept_when_a_crate_gets_its_first_xform_op(tmp_path):
    """A non-terrain mesh gaining an attribute (the physics modifier's first xformOp on a crate: a property
    resync) adds no mesh: the terrain is kept; the same mesh gaining ``passkit:terrain = true`` is picked up."""
    from passkit.terrain import StageTerrain

    stage = _ground_stage(tmp_path / "ground.usda")
    crate = UsdGeom.Mesh.Define(stage, "/World/Crate")
    crate.CreatePointsAttr([Gf.Vec3f(0, 2, 0), Gf.Vec3f(1, 2, 0), Gf.Vec3f(1, 2, 1), Gf.Vec3f(0, 2, 1)])
    crate.CreateFaceVertexCountsAttr([4])
    crate.CreateFaceVertexIndicesAttr([0, 1, 2, 3])
    cache = StageTerrain(stage)
    first = cache.at(stage, Usd.TimeCode(1))
    stage.SetEditTarget(stage.GetSessionLayer())
    op = UsdGeom.Xformable(crate.GetPrim()).AddTransformOp(opSuffix="physics")
    op.Set(Gf.Matrix4d().SetTranslate(Gf.Vec3d(0, -0.5, 0)), Usd.TimeCode(2))
    assert cache.at(stage, Usd.TimeCode(2)) is first
    assert _height_under(first, 0.5, 0.5) == 0.0
    crate.GetPrim().CreateAttribute("passkit:terrain", Sdf.ValueTypeNames.Bool).Set(True)
    assert _height_under(cache.at(stage, Usd.TimeCode(2)), 0.5, 0.5) == 1.5


def test_stage_terrain_rebuilds_time_varying_terrain_every_frame(tmp_path):
    from passkit.terrain import StageTerrain

    stage = _ground_stage(tmp_path / "ground.usda")
    op = UsdGeom.Xformable(stage.GetPrimAtPath("/World")).AddTranslateOp()
    op.Set(Gf.Vec3d(0, 0, 0), Usd.TimeCode(1))
    op.Set(Gf.Vec3d(0, 1, 0), Usd.TimeCode(11))
    cache = StageTerrain(stage)
    for frame in (1, 6, 11, 6):
        t = Usd.TimeCode(frame)
        assert _height_under(cache.at(stage, t)) == pytest.approx(_height_under(terrain_from_stage(stage, t)))
        assert _height_under(cache.at(stage, t)) == pytest.approx((frame - 1) / 10)
