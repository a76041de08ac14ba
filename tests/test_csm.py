"""Cascaded shadow maps: analytic shadow of a box, no acne, contact, stable cascades, compare modes, every cascade count."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from pxr import Gf, Usd, UsdGeom, UsdLux

import passkit
from passkit import depth as depth_twin
from passkit.core.gpu.frame import PassContext
from passkit.core.output.image import read_image
from passkit.core.renderer import Session
from passkit_csm import cascades as cz
from passkit_csm import frame_cascades
from passkit_csm.coverage import NOTHING, covered_rect

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "stages"))
import make_stages  # noqa: E402
from scenes import make_orthographic  # noqa: E402

SIZE = (256, 192)


EYE = (-3.0, 4.0, -3.5)  # looking at the shadow side of the box


def shadow_stage(tmp_path: Path, light_dir, *, box: bool = True, eye=EYE, name="shadow.usda") -> Path:
    """A 30 x 30 m ground, a 1 m box at the origin (base on the ground), one shadowing DistantLight."""
    path = tmp_path / name
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    grey = make_stages.material(stage, "/Looks/Grey", (0.5, 0.5, 0.5), 0.7)
    make_stages.plane(stage, "/Ground", 15.0, grey)
    if box:
        make_stages.box(stage, "/Box", (0.0, 0.5, 0.0), (1.0, 1.0, 1.0), grey)
    sun = UsdLux.DistantLight.Define(stage, "/Sun")
    sun.CreateNormalizeAttr(True)  # colour = intensity (no solid-angle factor)
    UsdLux.ShadowAPI.Apply(sun.GetPrim()).CreateShadowEnableAttr(True)
    sun.CreateIntensityAttr(1.0)
    # UsdLux lights shine down -Z: orient +Z along the direction toward the light
    d = np.asarray(light_dir, float) / np.linalg.norm(light_dir)
    look = Gf.Matrix4d().SetLookAt(Gf.Vec3d(*d), Gf.Vec3d(0, 0, 0), Gf.Vec3d(0, 0, 1) if abs(d[1]) > 0.99 else Gf.Vec3d(0, 1, 0)).GetInverse()
    sun.AddTransformOp().Set(look)
    make_stages.camera(stage, "/Camera", eye, (0.0, 0.0, 0.0))
    stage.GetRootLayer().Save()
    return path


def tiny(tmp_path: Path, inherits: str = "iphone4s") -> str:
    p = tmp_path / f"tiny_{inherits}.toml"
    p.write_text(f'inherits = "{inherits}"\n[resolution]\nbackbuffer = [{SIZE[0]}, {SIZE[1]}]\ninternal = [{SIZE[0]}, {SIZE[1]}]\n')
    return str(p)


def run_frame(stage: Path, profile: str, outputs=("shadow_mask", "depth", "shadow_atlas"), **settings):
    session = Session(str(stage), profile, "lpp", "/Camera", {k.replace("_", "."): v for k, v in settings.items()})
    graph = session.compile(list(outputs))
    session.prepare(graph)
    scene = session.scene_at(session.default_time())
    session.draw(graph, scene)
    return session, graph, scene


def world_positions(session, scene) -> np.ndarray:
    """World position per pixel (image rows top first) from the depth read-back and the numpy twins."""
    w, h = SIZE
    d = session.read("depth")[..., 0]
    proj = scene.camera.projection(w / h)
    xs = (np.arange(w) + 0.5) / w * 2 - 1
    ys = 1 - (np.arange(h) + 0.5) / h * 2
    ndc = np.stack(np.meshgrid(xs, ys), -1)
    view_pos = depth_twin.view_position(ndc, depth_twin.linear_depth(d, proj), proj)
    inv = np.linalg.inv(scene.camera.view)
    world = np.concatenate([view_pos, np.ones(view_pos.shape[:2] + (1,))], -1) @ inv.T
    return np.where((d < 1.0)[..., None], world[..., :3], np.nan)


def analytic_shadow(points_xz: np.ndarray, light_dir) -> np.ndarray:
    """Inside the box's shadow on y = 0: the convex hull of its corners projected along the light."""
    from scipy.spatial import Delaunay

    d = np.asarray(light_dir, float) / np.linalg.norm(light_dir)
    corners = np.array([[x, y, z] for x in (-0.5, 0.5) for y in (0.0, 1.0) for z in (-0.5, 0.5)])
    projected = corners - (corners[:, 1:2] / d[1]) * d
    return Delaunay(projected[:, [0, 2]]).find_simplex(points_xz) >= 0


LIGHT = (0.5, 1.0, 0.35)


@pytest.mark.gl
@pytest.mark.parametrize("cascades, bound", [(4, 0.95), (1, 0.6)])
def test_box_shadow_matches_the_analytic_projection(tmp_path, cascades, bound):
    """IoU >= 0.95 with 4 cascades; the basic map spreads 256 texels over 40 m, so its bound is 0.6."""
    stage = shadow_stage(tmp_path, LIGHT)
    session, _, scene = run_frame(stage, tiny(tmp_path), csm_cascades=str(cascades), csm_blur="false")
    mask = session.read("shadow_mask")[..., 0]
    world = world_positions(session, scene)
    ground = np.abs(world[..., 1]) < 1e-2
    want = analytic_shadow(world[..., [0, 2]][ground], LIGHT)
    got = mask[ground] < 0.5
    iou = (want & got).sum() / (want | got).sum()
    assert want.sum() > 500
    assert iou >= bound, f"IoU {iou:.3f}"


@pytest.mark.gl
@pytest.mark.parametrize("light_dir", [(0.0, 1.0, 0.0), (0.3, 1.0, -0.2), (1.0, 0.8, 0.5)])
def test_plane_facing_the_light_has_no_acne(tmp_path, light_dir):
    stage = shadow_stage(tmp_path, light_dir, box=False)
    session, _, _ = run_frame(stage, tiny(tmp_path), csm_blur="false")
    mask = session.read("shadow_mask")[..., 0]
    depth = session.read("depth")[..., 0]
    ground = depth < 1.0
    false_shadow = (mask[ground] < 0.99).mean()
    assert false_shadow < 0.005, f"{false_shadow:.4%} falsely shadowed"


@pytest.mark.gl
def test_box_shadow_under_an_orthographic_camera(tmp_path):
    """Cascades fitted to the box-shaped slices of an orthographic view (6 x 4.5 m window) still
    match the analytic shadow, and the mask is finite, in [0, 1], and lit away from the box."""
    stage = shadow_stage(tmp_path, LIGHT)
    make_orthographic(stage, "/Camera", 60.0, 45.0)
    session, _, scene = run_frame(stage, tiny(tmp_path), csm_blur="false")
    assert scene.camera.orthographic
    mask = session.read("shadow_mask")[..., 0]
    assert np.isfinite(mask).all() and mask.min() >= 0.0 and mask.max() <= 1.0
    world = world_positions(session, scene)
    ground = np.abs(world[..., 1]) < 1e-2
    want = analytic_shadow(world[..., [0, 2]][ground], LIGHT)
    got = mask[ground] < 0.5
    iou = (want & got).sum() / (want | got).sum()
    assert want.sum() > 500 and (~got).sum() > 10 * want.sum()
    assert iou >= 0.95, f"IoU {iou:.3f}"


@pytest.mark.gl
def test_shadows_reach_contact(tmp_path):
    """No peter-panning: the ground right next to the box base on the shadow side is shadowed.

    Bound: the band checked is 2 texels of cascade 0 wide (about 4 cm here); at least 95% of
    its ground pixels must be in shadow.
    """
    stage = shadow_stage(tmp_path, LIGHT, eye=(-2.5, 3.0, -2.5))
    session, _, scene = run_frame(stage, tiny(tmp_path), csm_blur="false")
    mask = session.read("shadow_mask")[..., 0]
    world = world_positions(session, scene)
    w, h = SIZE
    ctx = PassContext(next(n for n in session._resources.graph.passes if n.name == "csm.mask"), session._resources, session._geometry, scene)
    texel = frame_cascades(ctx, scene)[0].texel
    band = 2 * texel
    x, y, z = world[..., 0], world[..., 1], world[..., 2]
    # the light comes from +x +z: the shadow side of the base is -x and -z; take the -x face's strip
    near_face = (np.abs(y) < 1e-2) & (x < -0.5) & (x > -0.5 - band) & (np.abs(z) < 0.4)
    assert near_face.sum() >= 10
    assert (mask[near_face] < 0.5).mean() >= 0.95


@pytest.mark.gl
def test_cascades_are_stable_under_sub_texel_camera_motion(tmp_path):
    """Texel snapping: a camera moved by 0.3 texel gives the same shadow lookups at fixed world points."""
    def lookups(eye):
        stage = shadow_stage(tmp_path, LIGHT, eye=eye, name=f"s_{eye[0]:.4f}.usda")
        session, graph, scene = run_frame(stage, tiny(tmp_path), csm_blur="false")
        ctx = PassContext(next(n for n in graph.passes if n.name == "csm.mask"), session._resources, session._geometry, scene)
        cascades = frame_cascades(ctx, scene)
        atlas = session.read("shadow_atlas")[..., 0][::-1]  # GL order: row 0 at v = 0
        rng = np.random.default_rng(3)
        pts = np.c_[rng.uniform(-2.5, 1.0, 4000), np.zeros(4000), rng.uniform(-2.5, 1.0, 4000), np.ones(4000)]
        out = []
        for c in cascades:
            a = pts @ c.world_to_atlas.T
            inside = (np.abs(a[:, 0] - (c.index + 0.5) / len(cascades)) < 0.45 / len(cascades)) & (np.abs(a[:, 1] - 0.5) < 0.45)
            out.append((inside, cz.pcf_2x2(atlas, a[:, :2], a[:, 2]), c.texel))
        return out

    base = lookups(EYE)
    moved = lookups((EYE[0] + 0.3 * base[0][2], EYE[1], EYE[2]))
    compared = 0
    for (in_a, lit_a, _), (in_b, lit_b, _) in zip(base, moved):
        both = in_a & in_b
        if both.any():
            assert np.abs(lit_a[both] - lit_b[both]).max() < 1e-6
        compared += both.sum()
    assert compared > 2000
    assert any((lit_a[in_a] < 0.5).any() for in_a, lit_a, _ in base)  # the lookups do see the shadow


@pytest.mark.gl
def test_hardware_and_shader_compare_agree(tmp_path):
    stage = shadow_stage(tmp_path, LIGHT)
    a = run_frame(stage, tiny(tmp_path), csm_blur="false", csm_compare="hardware")[0].read("shadow_mask")[..., 0]
    b = run_frame(stage, tiny(tmp_path), csm_blur="false", csm_compare="shader")[0].read("shadow_mask")[..., 0]
    assert (a < 0.5).mean() > 0.01
    assert np.abs(a - b).max() <= 1.0 / 255 + 1e-6


@pytest.mark.gl
def test_packed_atlas_without_depth_textures(tmp_path):
    """No depth textures: depth packed into RGBA8, compared in the shader; same mask as the depth atlas."""
    stage = shadow_stage(tmp_path, LIGHT)
    nodepth = tmp_path / "nodepth.toml"
    nodepth.write_text(f'inherits = "{tiny(tmp_path)}"\n[caps]\ndepth_texture = false\n')
    session, graph, _ = run_frame(stage, str(nodepth), outputs=("shadow_mask",), csm_blur="false")
    assert graph.resources["shadow_atlas"].decl.format == "rgba8"
    packed = session.read("shadow_mask")[..., 0]
    ref = run_frame(stage, tiny(tmp_path), outputs=("shadow_mask",), csm_blur="false", csm_compare="shader")[0].read("shadow_mask")[..., 0]
    assert (ref < 0.5).mean() > 0.01
    assert np.mean(np.abs(packed - ref) > 0.02) < 0.01  # 32-bit packed vs 24-bit depth: a few edge texels may differ


@pytest.mark.gl
def test_blur_softens_but_keeps_the_shadow(tmp_path):
    stage = shadow_stage(tmp_path, LIGHT)
    sharp = run_frame(stage, tiny(tmp_path), csm_blur="false")[0].read("shadow_mask")[..., 0]
    soft = run_frame(stage, tiny(tmp_path), csm_blur="true")[0].read("shadow_mask")[..., 0]
    grey = lambda m: ((m > 0.05) & (m < 0.95)).sum()  # noqa: E731
    assert grey(soft) > grey(sharp)
    assert abs((soft < 0.5).mean() - (sharp < 0.5).mean()) < 0.01


@pytest.mark.gl
@pytest.mark.parametrize("profile", ["iphone4s", "desktop"])
@pytest.mark.parametrize("cascades", [1, 2, 3, 4])
def test_every_cascade_count_renders(tmp_path, profile, cascades):
    out = tmp_path / "out.png"
    passkit.render(str(ROOT / "stages" / "basic.usda"), str(out), profile=profile, aovs=["shadow_mask", "shadow_cascades"],
                   overrides={"csm.cascades": str(cascades)})
    mask = read_image(str(tmp_path / "out.shadow_mask.png"))[0][..., 0]
    cascade_aov = read_image(str(tmp_path / "out.shadow_cascades.png"))[0][..., :3]
    assert (mask < 0.5).mean() > 0.005  # the boxes cast shadows
    palette = [(1.0, 0.2, 0.2), (0.2, 1.0, 0.2), (0.2, 0.4, 1.0), (1.0, 1.0, 0.2)]
    colours = {tuple(round(float(v), 1) for v in c) for c in np.unique(cascade_aov.reshape(-1, 3), axis=0)} - {(0.0, 0.0, 0.0)}
    # the nearest cascade may hold no geometry from this camera; the others all show, and no more
    assert colours <= set(palette[:cascades]) and len(colours) >= min(cascades, 2) if cascades > 1 else colours == {palette[0]}


def test_split_scheme_hand_values():
    np.testing.assert_allclose(cz.split_distances(1.0, 100.0, 2, 1.0), [1.0, 10.0, 100.0])
    np.testing.assert_allclose(cz.split_distances(1.0, 100.0, 2, 0.0), [1.0, 50.5, 100.0])
    np.testing.assert_allclose(cz.split_distances(1.0, 100.0, 2, 0.5), [1.0, 30.25, 100.0])


@pytest.mark.gl
def test_shadow_proxy_is_drawn_instead_of_the_mesh(tmp_path):
    """``passkit:shadowProxy``: the shadow comes from the proxy's shape, and the proxy itself is not rendered."""
    from pxr import Sdf

    stage_path = shadow_stage(tmp_path, LIGHT, box=False, name="proxy.usda")
    stage = Usd.Stage.Open(str(stage_path))
    grey = stage.GetPrimAtPath("/Looks/Grey")
    from pxr import UsdShade

    mat = UsdShade.Material(grey)
    thin = make_stages.box(stage, "/Pole", (0.0, 0.5, 0.0), (0.1, 1.0, 0.1), mat)  # a thin pole ...
    wide = make_stages.box(stage, "/PoleProxy", (0.0, 0.5, 0.0), (1.0, 1.0, 1.0), mat)  # ... with a 1 m proxy
    UsdGeom.Imageable(wide.GetPrim()).CreatePurposeAttr(UsdGeom.Tokens.proxy)
    thin.GetPrim().CreateRelationship("passkit:shadowProxy", custom=True).SetTargets([Sdf.Path("/PoleProxy")])
    stage.GetRootLayer().Save()
    session, _, scene = run_frame(stage_path, tiny(tmp_path), csm_blur="false")
    assert [m.path for m in scene.meshes] == ["/Ground", "/Pole"]  # the proxy (purpose proxy) is not drawn
    assert scene.meshes[1].shadow_proxy.path == "/PoleProxy"
    mask = session.read("shadow_mask")[..., 0]
    world = world_positions(session, scene)
    ground = np.abs(world[..., 1]) < 1e-2
    want = analytic_shadow(world[..., [0, 2]][ground], LIGHT)  # the 1 m box's shadow, not the pole's
    got = mask[ground] < 0.5
    assert (want & got).sum() / (want | got).sum() >= 0.9


@pytest.mark.gl
def test_bad_shadow_proxy_is_a_clear_error(tmp_path):
    from pxr import Sdf

    from passkit.errors import PasskitError

    stage_path = shadow_stage(tmp_path, LIGHT, name="badproxy.usda")
    stage = Usd.Stage.Open(str(stage_path))
    stage.GetPrimAtPath("/Box").CreateRelationship("passkit:shadowProxy", custom=True).SetTargets([Sdf.Path("/Sun")])
    stage.GetRootLayer().Save()
    with pytest.raises(PasskitError, match="/Box: passkit:shadowProxy target /Sun is not a Mesh"):
        run_frame(stage_path, tiny(tmp_path))


def test_shared_basis_is_each_cascades_atlas_transform():
    """One light basis, then a per-cascade scale and offset (what the mask applies), reproduce world_to_atlas."""
    view = np.eye(4)
    view[:3, 3] = (0.3, -1.2, -4.0)
    proj = np.array([[1.5, 0, 0, 0], [0, 2, 0, 0], [0, 0, -1.002, -0.2002], [0, 0, -1, 0]])
    cascades = cz.fit_cascades(view, proj, np.array(LIGHT), 0.1, 40.0, 4, 0.75, 256, np.array([[-15, -1, -15], [15, 3, 15]]))
    basis, scale, offset = cz.shared_basis(cascades)
    np.testing.assert_array_equal(basis[:3, 3], 0.0)
    points = np.c_[np.random.default_rng(0).uniform(-20, 20, (200, 3)), np.ones(200)]
    for i, c in enumerate(cascades):
        np.testing.assert_allclose((points @ basis.T)[:, :3] * scale[i] + offset[i], (points @ c.world_to_atlas.T)[:, :3], atol=1e-12)
    # the pick: the first cascade whose far end lies past the depth; none beyond the last
    coords, index = cz.cascade_coords(np.zeros((4, 3)), np.array([0.05, cascades[0].far, 39.0, 41.0]), basis, scale, offset,
                                      np.array([c.far for c in cascades]))
    assert index.tolist() == [0, 1, 3, -1]
    np.testing.assert_array_equal(coords[3], 0.0)
    np.testing.assert_allclose(coords[1], offset[1])
    tilted = cz.Cascade(**{**cascades[1].__dict__, "light_view": cascades[1].light_view @ np.diag([1.0, -1.0, -1.0, 1.0])})
    with pytest.raises(ValueError, match="light basis"):
        cz.shared_basis([cascades[0], tilted])


@pytest.mark.gl
def test_mask_matches_its_numpy_twin(tmp_path):
    """The GPU mask against cascade_coords + lit_in_tile on the read-back depth and atlas."""
    stage = shadow_stage(tmp_path, LIGHT)
    session, graph, scene = run_frame(stage, tiny(tmp_path), csm_blur="false")
    ctx = PassContext(next(n for n in graph.passes if n.name == "csm.mask"), session._resources, session._geometry, scene)
    cascades = frame_cascades(ctx, scene)
    w, h = SIZE
    d = session.read("depth")[..., 0]
    proj = scene.camera.projection(w / h)
    xs, ys = (np.arange(w) + 0.5) / w * 2 - 1, 1 - (np.arange(h) + 0.5) / h * 2
    depth = depth_twin.linear_depth(d, proj)
    view_pos = depth_twin.view_position(np.stack(np.meshgrid(xs, ys), -1), depth, proj)
    basis, scale, offset = cz.shared_basis(cascades)
    offset[:, 2] -= [c.texel / c.depth_range for c in cascades]  # csm.bias.receiver = 1 texel
    coords, index = cz.cascade_coords(view_pos.reshape(-1, 3), depth.ravel(), basis @ np.linalg.inv(scene.camera.view), scale, offset,
                                      np.array([c.far for c in cascades]))
    atlas = session.read("shadow_atlas")[..., 0][::-1]  # GL order: row 0 at v = 0
    twin = cz.lit_in_tile(atlas, coords, index, len(cascades)).reshape(h, w)
    mask = session.read("shadow_mask")[..., 0]
    drawn = d < 1.0
    assert (mask[drawn] < 0.5).mean() > 0.01 and len(set(index[drawn.ravel()].tolist())) >= 2
    assert np.all(mask[~drawn] == 1.0)
    close = np.abs(mask - twin)[drawn] <= 2.0 / 255
    assert close.mean() >= 0.995  # float32 against float64: a compare at a texel's depth may flip


def test_covered_rect_hand_cases():
    """covered_rect: a box's projected bounds rounded outward plus a pixel; empty when nothing can show; whole
    target when a box reaches behind the camera."""
    n, f = 1.0, 100.0  # a 90-degree frustum, near 1, far 100, looking down -Z from the origin
    view_proj = np.array([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, -(f + n) / (f - n), -2 * f * n / (f - n)], [0, 0, -1, 0]], float)

    def rect(lo, hi):
        return covered_rect(cz.aabb_corners(np.array([lo], float), np.array([hi], float)), view_proj, (100, 80))

    # x, y in [-1, 1] at depths 9..10: ndc +-1/9 -> pixels x 44.4..55.6, y 35.6..44.4
    assert rect((-1, -1, -10), (1, 1, -9)) == (43, 34, 14, 12)
    assert rect((-1, -1, 5), (1, 1, 6)) == (0, 0, 0, 0)  # behind the camera
    assert rect((50, -1, -10), (51, 1, -9)) == (0, 0, 0, 0)  # beside the frustum
    assert rect((-1, -1, -5), (1, 1, 5)) == (0, 0, 100, 80)  # through the camera plane
    assert rect((-100, -100, -50), (100, 100, -20)) == (0, 0, 100, 80)  # clamped to the target
    assert covered_rect(np.zeros((0, 8, 4)), view_proj, (100, 80)) == (0, 0, 0, 0)


@pytest.mark.gl
def test_covered_rectangle_changes_no_pixel(tmp_path, monkeypatch):
    """The mask and blur drawn inside the covered rectangle equal them drawn over the whole target, channel for channel."""
    import passkit_csm

    stage = shadow_stage(tmp_path, LIGHT, eye=(-3.0, 1.2, -3.5))  # low: the sky above the ground's far edge
    rects = []
    real = passkit_csm.covered_rect
    monkeypatch.setattr(passkit_csm, "covered_rect", lambda *a: rects.append(real(*a)) or rects[-1])
    for blur in ("true", "false"):
        part = run_frame(stage, tiny(tmp_path), outputs=("shadow_mask",), csm_blur=blur)[0].read("shadow_mask")
        x, y, w, h = rects[-1]
        assert 0 < h < SIZE[1] - 10 and w > 0  # the sky rows are left out
        monkeypatch.setattr(passkit_csm, "covered_rect", lambda corners, view_proj, size: (0, 0, *size))
        whole = run_frame(stage, tiny(tmp_path), outputs=("shadow_mask",), csm_blur=blur)[0].read("shadow_mask")
        monkeypatch.setattr(passkit_csm, "covered_rect", lambda *a: rects.append(real(*a)) or rects[-1])
        assert (whole[..., 0] < 0.5).mean() > 0.01
        np.testing.assert_array_equal(part, whole)
        outside = np.ones(SIZE[::-1], bool)
        outside[SIZE[1] - (y + h): SIZE[1] - y, x: x + w] = False  # image rows top first
        np.testing.assert_array_equal(part[outside], np.broadcast_to(NOTHING, part[outside].shape))


@pytest.mark.gl
@pytest.mark.parametrize("blur", ["true", "false"])
def test_without_a_shadow_light_the_mask_is_lit(tmp_path, blur):
    stage_path = shadow_stage(tmp_path, LIGHT, name=f"unlit_{blur}.usda")
    stage = Usd.Stage.Open(str(stage_path))
    UsdLux.ShadowAPI(stage.GetPrimAtPath("/Sun")).GetShadowEnableAttr().Set(False)
    stage.GetRootLayer().Save()
    mask = run_frame(stage_path, tiny(tmp_path), outputs=("shadow_mask",), csm_blur=blur)[0].read("shadow_mask")
    np.testing.assert_array_equal(mask[..., 0], 1.0)
