"""The forward reference pipeline: closed-form radiance, light batching, golden images, every profile."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from passkit_forward import lights_per_batch
from scenes import (
    PLANE_STAGE,
    expected_radiance,
    sphere_light,
    tiny_profile,
    y_up_stage,
)

import passkit
from passkit.core.output.image import read_image
from passkit.core.renderer import Session

pytestmark = pytest.mark.gl

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("exponent", [1.5, 0.0, 1e-4], ids=["exponent-1.5", "exponent-0", "exponent-1e-4"])
@pytest.mark.parametrize("specular", [(0.0, 0.0, 0.0), (0.5, 0.5, 0.5)])
def test_point_light_radiance_matches_closed_form(tmp_path, specular, exponent):
    """``passkit:falloffExponent`` 0 is no falloff inside the range (GLSL's pow(0, 0) kept out), tiny ones approach it.

    Held against the Blinn-Phong closed form (``surface.model = blinn-phong``); UsdPreviewSurface's lobes are held in
    tests/test_preview_surface.py."""
    light = dict(pos=(0.4, 1.0, -0.3), color=(1.0, 0.9, 0.8), intensity=2.0, rng=3.0, exponent=exponent)
    stage = y_up_stage(tmp_path, sphere_light("L", **light), specular)
    profile = tiny_profile(tmp_path)
    out = tmp_path / "out.exr"
    passkit.render(str(stage), str(out), pipeline="forward", profile=str(profile), camera="/Cam", overrides={"surface.model": "blinn-phong"})
    px, spec = read_image(str(out))
    assert spec.channelnames[:3] == ("R", "G", "B")
    session = Session(str(stage), str(profile), "forward", camera="/Cam")
    scene = session.scene_at(session.default_time())
    gloss = scene.meshes[0].parts[0].material.glossiness
    color = np.array(light["color"]) * light["intensity"]
    want, mask = expected_radiance(session, scene, (96, 64), (0.6, 0.5, 0.4), specular, gloss, [(light["pos"], color, light["rng"], light["exponent"])])
    lit = mask & (want.max(-1) > 0.02)
    assert lit.sum() > 500
    rel = np.abs(px[..., :3] - want)[lit] / np.maximum(want[lit], 0.02)
    assert np.percentile(rel, 99) < 1e-2, np.percentile(rel, 99)
    # beyond the range nothing is lit: the falloff is exactly zero there
    dark = mask & (want.max(-1) == 0)
    assert dark.sum() > 100 and np.abs(px[..., :3][dark]).max() < 1e-3


def test_more_lights_than_one_batch_add_up(tmp_path):
    """Lights beyond one uniform batch are drawn in extra additive passes with the same result."""
    profile = tiny_profile(tmp_path)
    positions = [(x, 0.6, z) for x in (-1.5, -0.5, 0.5, 1.5) for z in (-1.5, -0.5, 0.5, 1.5)]
    lights = "".join(sphere_light(f"L{i}", p, intensity=0.3, rng=1.5) for i, p in enumerate(positions))
    stage = y_up_stage(tmp_path, lights)
    many = tmp_path / "many.exr"
    passkit.render(str(stage), str(many), pipeline="forward", profile=str(profile), camera="/Cam")
    # the same stage under a profile with a 3-light batch draws 6 batches
    small = tiny_profile(tmp_path, inherits="desktop", extra="[caps]\nmax_fragment_uniform_vectors = 26")
    small = small.rename(tmp_path / "small_batches.toml")
    assert lights_per_batch(26) == 3  # (26 - 20 reserved vectors) // 2
    batched = tmp_path / "batched.exr"
    passkit.render(str(stage), str(batched), pipeline="forward", profile=str(small), camera="/Cam")
    a, _ = read_image(str(many))
    b, _ = read_image(str(batched))
    assert a[..., :3].max() > 0.04  # lit (UsdPreviewSurface's albedo / pi under 16 lights of 0.3)
    np.testing.assert_allclose(a[..., :3], b[..., :3], atol=2e-3)


def test_z_up_centimetre_stage_renders_like_y_up_metres(tmp_path):
    """upAxis and metersPerUnit are honoured: the same scene authored Z-up in cm gives the same radiance."""
    from pxr import Gf

    profile = tiny_profile(tmp_path)
    y_stage = y_up_stage(tmp_path, sphere_light("L", (0.4, 1.0, -0.3)))
    # Z-up: passkit maps stage +Z to +Y and stage +Y to -Z; the same camera and light, in centimetres.
    to_z = lambda x, y, z: (100 * x, -100 * z, 100 * y)  # noqa: E731
    look = Gf.Matrix4d().SetLookAt(Gf.Vec3d(*to_z(0, 3, 3)), Gf.Vec3d(0, 0, 0), Gf.Vec3d(0, 0, 1)).GetInverse()
    rows = "(" + ", ".join("(" + ", ".join(f"{look[r][c]:.17g}" for c in range(4)) + ")" for r in range(4)) + ")"
    pts = "[" + ", ".join(str(to_z(*p)) for p in [(-3, 0, 3), (3, 0, 3), (3, 0, -3), (-3, 0, -3)]) + "]"
    light = sphere_light("L", to_z(0.4, 1.0, -0.3), rng=300.0)
    z_path = tmp_path / "plane_z.usda"
    z_path.write_text(PLANE_STAGE.format(up="Z", mpu=0.01, points=pts, specular=(0.0, 0.0, 0.0), lights=light, camera=rows))
    a_out, b_out = tmp_path / "y.exr", tmp_path / "z.exr"
    passkit.render(str(y_stage), str(a_out), pipeline="forward", profile=str(profile), camera="/Cam")
    passkit.render(str(z_path), str(b_out), pipeline="forward", profile=str(profile), camera="/Cam")
    a, _ = read_image(str(a_out))
    b, _ = read_image(str(b_out))
    assert a[..., :3].max() > 0.1
    np.testing.assert_allclose(a[..., :3], b[..., :3], atol=3e-3)


@pytest.mark.passkit_profiles("iphone4s", "iphone4", "ipad2")
def test_basic_stage_golden(passkit_render, passkit_assert_matches, passkit_profile):
    """The basic stage against its reference images (tests/references/<profile>/basic/forward.png)."""
    result = passkit_render(ROOT / "stages" / "basic.usda", pipeline="forward")
    assert result.refused is None and result.profile.name == passkit_profile
    assert result.image.shape == (320, 480, 3)  # the stage's UsdRender resolution
    internal = (360, 300) if passkit_profile != "ipad2" else (360, 267)
    if passkit_profile == "iphone4":  # rgba8 range-encoded scene target: no linear radiance to hand out
        assert result.radiance is None
    else:
        assert result.radiance.shape == (internal[1], internal[0], 3)
    passkit_assert_matches(result, "basic/forward")


def test_golden_comparison_detects_a_change(passkit_render, passkit_assert_matches):
    """The reference check is not vacuous: a one-stop exposure change fails it."""
    result = passkit_render(ROOT / "stages" / "basic.usda", profile="iphone4s", pipeline="forward", settings={"post.exposure": "1"})
    with pytest.raises(AssertionError, match="FLIP mean"):
        passkit_assert_matches(result, "basic/forward")


def test_rendered_file_names_profile_and_pipeline(tmp_path):
    out = tmp_path / "basic.png"
    passkit.render(str(ROOT / "stages" / "basic.usda"), str(out), pipeline="forward", profile="ipad2")
    _, spec = read_image(str(out))
    assert spec.getattribute("passkit:profile") == "ipad2"
    assert spec.getattribute("passkit:pipeline") == "forward"


def test_iphone4_ldr_fallback_close_to_hdr(tmp_path):
    """iphone4's rgba8 range-encoded scene target gives the iphone4s image within its 8-bit precision."""
    a, b = tmp_path / "a.png", tmp_path / "b.png"
    passkit.render(str(ROOT / "stages" / "basic.usda"), str(a), pipeline="forward", profile="iphone4s")
    passkit.render(str(ROOT / "stages" / "basic.usda"), str(b), pipeline="forward", profile="iphone4")
    pa, _ = read_image(str(a))
    pb, _ = read_image(str(b))
    assert np.abs(pa - pb).mean() < 3.0 / 255
