"""AOV display views: every AOV in a PNG is a readable picture, the same AOV in an EXR keeps its raw values.

Each render check computes the documented view (docs/aovs.md) in numpy from the
EXR's raw layer and holds the PNG against it within 1/255, then checks what the
picture means on a stage whose answer is known: a 6 x 6 m ground with a 1 m box
at the origin and a shadowing sun, seen from (0, 3, 3) looking at the origin.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest
from pxr import Gf, Usd, UsdGeom, UsdLux

import passkit
from passkit import Pass, PasskitError, Pipeline
from passkit import display
from passkit.color import srgb_encode
from passkit.depth import linear_depth
from passkit.core.graph.compile import compile_graph
from passkit.resources import BACKBUFFER, Size
from passkit.core.output.image import read_image
from passkit.core.config.profile import ProfileRegistry
from passkit.core.renderer import Session
from passkit.core.config.settings import resolve_settings
from passkit import packing
from passkit_lpp.encoding import decode_normal
from scenes import tiny_profile

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "stages"))
import make_stages  # noqa: E402

HALF = 3.0  # ground half size, metres
EYE = (0.0, 3.0, 3.0)
SUN = (-0.4, 1.0, -0.6)  # toward the light: the box's shadow falls toward the camera, to its right
#: the view-depth span of the scene's box [-HALF, HALF] x [0, 1] x [-HALF, HALF] from EYE looking at the origin:
#: a corner (x, y, z) lies at depth ((3 - y) + (3 - z)) / sqrt 2, nearest at (x, 1, HALF), farthest at (x, 0, -HALF)
DEPTH_RANGE = ((2.0 + 3.0 - HALF) / math.sqrt(2.0), (3.0 + 3.0 + HALF) / math.sqrt(2.0))
STEP = 1.0 / 255.0


def aov_stage(tmp_path: Path) -> Path:
    path = tmp_path / "aov.usda"
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    grey = make_stages.material(stage, "/Looks/Grey", (0.5, 0.5, 0.5), 0.7)
    make_stages.plane(stage, "/Ground", HALF, grey)
    make_stages.box(stage, "/Box", (0.0, 0.5, 0.0), (1.0, 1.0, 1.0), grey)
    sun = UsdLux.DistantLight.Define(stage, "/Sun")
    sun.CreateNormalizeAttr(True)  # colour = intensity (no solid-angle factor)
    UsdLux.ShadowAPI.Apply(sun.GetPrim()).CreateShadowEnableAttr(True)
    sun.CreateIntensityAttr(1.0)
    d = np.asarray(SUN) / np.linalg.norm(SUN)
    sun.AddTransformOp().Set(Gf.Matrix4d().SetLookAt(Gf.Vec3d(*d), Gf.Vec3d(0, 0, 0), Gf.Vec3d(0, 1, 0)).GetInverse())
    make_stages.camera(stage, "/Camera", EYE, (0.0, 0.0, 0.0))
    stage.GetRootLayer().Save()
    return path


@pytest.fixture(scope="module")
def stage(tmp_path_factory) -> Path:
    return aov_stage(tmp_path_factory.mktemp("aovs"))


def render_both(tmp_path, stage, pipeline, aovs, profile_inherits="desktop", **overrides):
    """(exr layers {name: raw}, {aov: png pixels}) of one frame rendered twice, to .exr and to .png."""
    profile = str(tiny_profile(tmp_path, inherits=profile_inherits))
    kwargs = dict(profile=profile, pipeline=pipeline, camera="/Camera", aovs=list(aovs), overrides=overrides)
    passkit.render(str(stage), str(tmp_path / "out.exr"), **kwargs)
    passkit.render(str(stage), str(tmp_path / "out.png"), **kwargs)
    exr, spec = read_image(str(tmp_path / "out.exr"))
    names = list(spec.channelnames)
    layers = {}
    for aov in aovs:
        idx = [i for i, n in enumerate(names) if n.startswith(aov + ".")]
        layers[aov] = exr[..., idx]
    pngs = {aov: read_image(str(tmp_path / f"out.{aov}.png"))[0] for aov in aovs}
    return layers, pngs, spec


def camera_projection(stage, profile_path) -> np.ndarray:
    session = Session(str(stage), str(profile_path), None, "/Camera")
    w, h = session.profile.backbuffer
    return session.scene_at(session.default_time()).camera.projection(w / h)


def assert_view(png, expected, what):
    assert png.shape == expected.shape, what
    err = np.abs(png - np.clip(expected, 0.0, 1.0))
    assert err.max() <= STEP + 1e-6, f"{what}: PNG differs from the documented view of the EXR by {err.max() * 255:.2f}/255"


def expected_normal(n):
    """docs/aovs.md "normal": n * 0.5 + 0.5, black where |n| is not 1 within 0.25."""
    unit = np.abs(np.linalg.norm(n, axis=-1) - 1.0) <= 0.25
    return np.where(unit[..., None], n * 0.5 + 0.5, 0.0)


def expected_depth(d, proj):
    """docs/aovs.md "depth": linear view depth over the scene's depth range; 1 where nothing was drawn."""
    lo, hi = DEPTH_RANGE
    t = np.clip((linear_depth(d, proj) - lo) / (hi - lo), 0.0, 1.0)
    return np.repeat(np.where(d >= 1.0, 1.0, t)[..., None], 3, -1)


def grey(x):
    return np.repeat(x[..., None], 3, -1)


# --------------------------------------------------------------------------- the PNG is the view of the raw EXR layer


@pytest.mark.gl
def test_lpp_views_are_functions_of_the_exr(tmp_path, stage):
    aovs = ["shadow_mask", "depth", "gbuffer", "light_buffer", "scene_hdr"]
    raw, png, _ = render_both(tmp_path, stage, "lpp", aovs, **{"lpp.gbuffer.layout": "depth"})
    proj = camera_projection(stage, tiny_profile(tmp_path))
    assert_view(png["shadow_mask"], grey(raw["shadow_mask"][..., 0]), "shadow_mask")
    assert_view(png["depth"], expected_depth(raw["depth"][..., 0].astype(np.float64), proj), "depth")
    assert_view(png["gbuffer"], expected_normal(raw["gbuffer"][..., :3]), "gbuffer (depth layout)")
    assert_view(png["light_buffer"], srgb_encode(raw["light_buffer"][..., :3]), "light_buffer")
    assert_view(png["scene_hdr"], srgb_encode(raw["scene_hdr"][..., :3]), "scene_hdr")


@pytest.mark.gl
def test_packed_gbuffer_view_is_the_decoded_normal(tmp_path, stage):
    raw, png, _ = render_both(tmp_path, stage, "lpp", ["gbuffer", "depth"], **{"lpp.gbuffer.layout": "packed"})
    g = raw["gbuffer"].astype(np.float64)
    expected = np.where((g[..., 0] > 0)[..., None], decode_normal(g[..., 1:3]) * 0.5 + 0.5, 0.0)
    assert_view(png["gbuffer"], expected, "gbuffer (packed layout)")
    proj = camera_projection(stage, tiny_profile(tmp_path))
    assert_view(png["depth"], expected_depth(raw["depth"][..., 0].astype(np.float64), proj), "depth (renderbuffer of the packed layout)")


@pytest.mark.gl
def test_forward_views_are_functions_of_the_exr(tmp_path, stage):
    raw, png, _ = render_both(tmp_path, stage, "forward", ["normals", "depth"])
    assert_view(png["normals"], expected_normal(raw["normals"][..., :3]), "normals")
    proj = camera_projection(stage, tiny_profile(tmp_path))
    assert_view(png["depth"], expected_depth(raw["depth"][..., 0].astype(np.float64), proj), "depth")


@pytest.mark.gl
def test_exr_keeps_depth_in_32_bit_float(tmp_path, stage):
    """Half floats step by 1/2048 near depth 1: the depth layer must be 32-bit to be raw."""
    raw, _, spec = render_both(tmp_path, stage, "forward", ["depth", "normals"])
    formats = {name: str(spec.channelformat(i)) for i, name in enumerate(spec.channelnames)}
    assert formats["depth.Z"] == "float" and formats["normals.R"] == "half" and formats["R"] == "half"
    d = raw["depth"][..., 0]
    drawn = d[d < 1.0]
    assert len(np.unique(drawn)) > len(np.unique(drawn.astype(np.float16)))  # more levels than half could hold


# --------------------------------------------------------------------------- what the pictures mean


@pytest.mark.gl
def test_shadow_mask_png_is_grey_and_dark_where_the_sun_is_blocked(tmp_path, stage):
    profile = str(tiny_profile(tmp_path))
    passkit.render(str(stage), str(tmp_path / "lit.exr"), profile=profile, pipeline="lpp", camera="/Camera", overrides={"csm.enable": "false"})
    passkit.render(str(stage), str(tmp_path / "shadowed.png"), profile=profile, pipeline="lpp", camera="/Camera", aovs=["shadow_mask"])
    passkit.render(str(stage), str(tmp_path / "shadowed.exr"), profile=profile, pipeline="lpp", camera="/Camera")
    mask = read_image(str(tmp_path / "shadowed.shadow_mask.png"))[0]
    assert np.array_equal(mask[..., 0], mask[..., 1]) and np.array_equal(mask[..., 0], mask[..., 2])
    without = read_image(str(tmp_path / "lit.exr"))[0][..., :3].sum(-1)
    with_ = read_image(str(tmp_path / "shadowed.exr"))[0][..., :3].sum(-1)
    blocked = (without > 0.05) & (with_ < 0.3 * without)
    open_ = (without > 0.05) & (np.abs(with_ - without) < 0.01 * without)
    assert blocked.sum() > 20 and open_.sum() > 1000
    assert mask[blocked, 0].mean() < 0.25 and mask[open_, 0].min() > 0.9


@pytest.mark.gl
@pytest.mark.parametrize("inherits", ["desktop", "iphone4"])  # rgba16f raw normals; rgba8 n * 0.5 + 0.5
def test_normals_png_of_the_ground_is_up(tmp_path, stage, inherits):
    profile = str(tiny_profile(tmp_path, inherits=inherits))
    passkit.render(str(stage), str(tmp_path / "out.png"), profile=profile, pipeline="forward", camera="/Camera", aovs=["normals"])
    normals = read_image(str(tmp_path / "out.normals.png"))[0][..., :3]
    ground = normals[-12:]  # the bottom rows see the ground in front of the box
    np.testing.assert_allclose(ground.reshape(-1, 3).mean(0), [0.5, 1.0, 0.5], atol=1.5 * STEP)
    assert np.all(normals[0] == 0.0)  # the top row sees past the ground: background, black


@pytest.mark.gl
@pytest.mark.parametrize("layout", ["depth", "packed"])
def test_gbuffer_png_shows_the_view_space_normal(tmp_path, stage, layout):
    """The ground's normal in view space, camera pitched 45 degrees down: (0, cos 45, sin 45)."""
    profile = str(tiny_profile(tmp_path))
    passkit.render(str(stage), str(tmp_path / "out.png"), profile=profile, pipeline="lpp", camera="/Camera", aovs=["gbuffer"],
                   overrides={"lpp.gbuffer.layout": layout})
    g = read_image(str(tmp_path / "out.gbuffer.png"))[0][..., :3]
    c = 0.5 + 0.5 * math.sqrt(0.5)
    np.testing.assert_allclose(g[-12:].reshape(-1, 3).mean(0), [0.5, c, c], atol=2 * STEP)


@pytest.mark.gl
def test_depth_png_increases_with_distance(tmp_path, stage):
    profile = str(tiny_profile(tmp_path))
    passkit.render(str(stage), str(tmp_path / "out.png"), profile=profile, pipeline="lpp", camera="/Camera", aovs=["depth"])
    depth = read_image(str(tmp_path / "out.depth.png"))[0][..., 0]
    column = depth[::-1, 4]  # left edge, bottom row first: the ground, farther up the image, then background
    ground = column[column < 1.0]
    assert len(ground) > 20
    assert np.all(np.diff(ground) >= 0.0) and ground[-1] - ground[0] > 0.4
    assert np.all(depth[0] == 1.0)  # nothing drawn: white


@pytest.mark.gl
def test_iphone4_range_encoded_targets_are_decoded(tmp_path, stage):
    """No float targets: the light buffer and scene target hold value / 4, the 8-bit normals n * 0.5 + 0.5."""
    profile = str(tiny_profile(tmp_path, inherits="iphone4"))
    session = Session(str(stage), profile, "lpp", "/Camera")
    graph = session.compile(["light_buffer", "scene_hdr", "gbuffer"])
    assert {graph.resources[n].decl.format for n in ("light_buffer", "scene_hdr", "gbuffer")} == {"rgba8"}
    session.prepare(graph)
    try:
        session.draw(graph, session.scene_at(session.default_time()))
        raw = {name: session.read(name).astype(np.float64) for name in ("light_buffer", "scene_hdr", "gbuffer")}
    finally:
        session.close()
    passkit.render(str(stage), str(tmp_path / "out.png"), profile=profile, pipeline="lpp", camera="/Camera",
                   aovs=["light_buffer", "scene_hdr", "gbuffer"])
    png = {n: read_image(str(tmp_path / f"out.{n}.png"))[0][..., :3] for n in raw}
    assert_view(png["light_buffer"], srgb_encode(4.0 * raw["light_buffer"][..., :3]), "light_buffer (rgba8)")
    assert_view(png["scene_hdr"], srgb_encode(4.0 * raw["scene_hdr"][..., :3]), "scene_hdr (rgba8)")
    assert_view(png["gbuffer"], expected_normal(raw["gbuffer"][..., :3] * 2.0 - 1.0), "gbuffer (rgba8)")


# --------------------------------------------------------------------------- csm's packed atlas: twin against the GPU


@pytest.mark.gl
def test_packed_shadow_atlas_unpacks_to_its_depth_attachment(tmp_path, stage):
    """Without depth textures the atlas is depth packed in RGBA8 beside a depth24 attachment of the same draw."""
    profile = tiny_profile(tmp_path, inherits="iphone4s", extra="[caps]\ndepth_texture = false\n")
    session = Session(str(stage), str(profile), "lpp", "/Camera")
    graph = session.compile(["shadow_atlas", "shadow_atlas_depth"])
    session.prepare(graph)
    try:
        session.draw(graph, session.scene_at(session.default_time()))
        packed, depth = session.read("shadow_atlas"), session.read("shadow_atlas_depth")[..., 0]
    finally:
        session.close()
    drawn = depth < 1.0
    assert drawn.mean() > 0.05
    np.testing.assert_allclose(packing.unpack_depth(packed)[drawn], depth[drawn], atol=2e-5)
    passkit.render(str(stage), str(tmp_path / "out.png"), profile=str(profile), pipeline="lpp", camera="/Camera", aovs=["shadow_atlas"])
    assert_view(read_image(str(tmp_path / "out.shadow_atlas.png"))[0][..., :3], grey(packing.unpack_depth(packed)), "shadow_atlas (packed)")


def test_depth_pack_hand_values():
    np.testing.assert_allclose(packing.pack_depth(0.5), [0.5 - 0.5 / 255] * 3 + [0.5])
    assert packing.unpack_depth(packing.pack_depth(0.5)) == pytest.approx(0.5, abs=1e-15)
    d = np.linspace(0.0, 0.999, 1001)
    stored = np.round(packing.pack_depth(d) * 255.0) / 255.0  # what an RGBA8 target keeps
    np.testing.assert_allclose(packing.unpack_depth(stored), d, atol=255.0**-3)
    stored3 = np.round(packing.pack_unit3(d) * 255.0) / 255.0
    np.testing.assert_allclose(packing.unpack_unit3(stored3), d, atol=255.0**-2)


# --------------------------------------------------------------------------- built-in views, hand values


def info(fmt="rgba16f", proj=None, depth_range=(1.0, 3.0)):
    prof = ProfileRegistry().resolve("desktop")
    return display.ViewInfo(fmt, prof, 1.0, 3.0, proj if proj is not None else np.eye(4), np.zeros((2, 3)), depth_range)


def px(*values):
    return np.array(values, np.float32).reshape(1, -1, len(values[0]))


def test_builtin_views_hand_values():
    srgb_half = 1.055 * 0.5 ** (1 / 2.4) - 0.055  # 0.7354
    np.testing.assert_allclose(display.apply("radiance", px([0.5, 0.0, 2.0, 1.0]), info(), pass_name="p", resource="r"), [[[srgb_half, 0, 1]]], atol=1e-6)
    np.testing.assert_allclose(display.apply("radiance", px([0.125, 0.0, 0.0, 1.0]), info("rgba8"), pass_name="p", resource="r")[0, 0, 0], srgb_half, atol=1e-6)
    up = [[[0.5, 1.0, 0.5]]]
    np.testing.assert_allclose(display.apply("normal", px([0.0, 1.0, 0.0, 0.3], [0.0, 0.0, 0.0, 0.0]), info(), pass_name="p", resource="r"), [[up[0][0], [0, 0, 0]]])
    np.testing.assert_allclose(display.apply("normal", px([0.5, 1.0, 0.5, 1.0], [0.0, 0.0, 0.0, 0.0]), info("rgba8"), pass_name="p", resource="r"), [[up[0][0], [0, 0, 0]]])
    np.testing.assert_allclose(display.apply("mask", px([0.25, 0.9, 0.1, 0.7]), info("rgba8"), pass_name="p", resource="r"), [[[0.25] * 3]])
    np.testing.assert_allclose(display.apply("color", px([0.2, 0.4]), info(), pass_name="p", resource="r"), [[[0.2, 0.4, 0.0]]], atol=1e-7)
    # glFrustum n = 1, f = 3: view depth 2 is clip z = -2 * -2 - 3 = 1 over w = 2, ndc 0.5, depth-buffer value 0.75
    from passkit.model import frustum_matrix

    proj = frustum_matrix(-1, 1, -1, 1, 1.0, 3.0)
    out = display.apply("depth", px([0.75], [1.0], [0.0]), info("depth24", proj), pass_name="p", resource="r")
    np.testing.assert_allclose(out[0, :, 0], [0.5, 1.0, 0.0], atol=1e-9)


def test_depth_range_is_the_bounds_seen_by_the_camera():
    view = np.eye(4)  # camera at the origin looking down -Z
    assert display.bounds_depth_range(view, [[-1, -1, -5], [1, 1, -2]], 0.1, 100.0) == (2.0, 5.0)
    assert display.bounds_depth_range(view, [[-1, -1, -5], [1, 1, 4]], 0.1, 3.0) == (0.1, 3.0)  # clamped to near, far
    assert display.bounds_depth_range(view, np.zeros((2, 3)), 0.1, 100.0) == (0.1, 100.0)  # empty: the clip range


# --------------------------------------------------------------------------- the contract: declaring, errors, plugins


class _Declares(Pass):
    name = "t.declares"
    view: object = "color"

    def setup(self, builder, settings, profile):
        builder.create("t_out", "rgba8", Size.internal(), view=self.view)
        builder.framebuffer("fb", color=["t_out"])
        builder.side_effect()


def _compile(view):
    cls = type("P", (_Declares,), {"view": view})
    return compile_graph(Pipeline("t", (cls.name,)), {cls.name: cls}, ProfileRegistry().resolve("desktop"), resolve_settings({}, []), ("t_out",))


def test_graph_records_the_declared_view():
    graph = _compile("mask")
    assert graph.resources["t_out"].decl.view == "mask"
    assert graph.as_dict()["resources"]["t_out"]["view"] == "mask"
    assert graph.resources[BACKBUFFER].decl.view == "color"


def test_unknown_view_names_the_pass():
    with pytest.raises(PasskitError, match=r"pass 't.declares' creates resource 't_out' with unknown view 'fancy'"):
        _compile("fancy")


def test_broken_view_callable_is_one_line_naming_pass_and_resource():
    with pytest.raises(PasskitError, match=r"pass 'my.pass': view .* of resource 'r' returned shape \(1, 1\), expected \(1, 1, 3\)"):
        display.apply(lambda p, i: p[..., 0], px([0.1, 0.2, 0.3, 1.0]), info(), pass_name="my.pass", resource="r")
    with pytest.raises(PasskitError, match=r"pass 'my.pass': view .* of resource 'r' failed: ZeroDivisionError"):
        display.apply(lambda p, i: 1 / 0, px([0.1, 0.2, 0.3, 1.0]), info(), pass_name="my.pass", resource="r")


@pytest.mark.gl
@pytest.mark.slow
def test_third_party_plugin_view(with_testplugin, tmp_path):
    """testplugin_b declares its own view (channel B as grey: white in the upper half)."""
    out = tmp_path / "mrt.png"
    passkit.render(str(aov_stage(tmp_path)), str(out), profile="testplugin_tiny", pipeline="testplugin.mrt_demo", camera="/Camera",
                   aovs=["testplugin_a", "testplugin_b"])
    b = read_image(str(tmp_path / "mrt.testplugin_b.png"))[0]
    h = b.shape[0]
    assert np.all(b[: h // 2 - 1] == 1.0) and np.all(b[h // 2 + 1 :] == 0.0)
    a = read_image(str(tmp_path / "mrt.testplugin_a.png"))[0]
    assert np.all(a[..., 0] == 1.0) and np.all(a[..., 1:3] == 0.0)
