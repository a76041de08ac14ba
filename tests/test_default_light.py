"""usdrecord's camera light and Storm's fallback surface: values, the setting's three modes, the one info line."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, UsdLux, UsdShade
from scenes import tiny_profile

import passkit
from passkit.core.output.image import read_image
from passkit.core.renderer import Session
from passkit.color import display_encode, srgb_encode
from passkit.core.scene.default_light import CAMERA_LIGHT, PATH
from passkit.core.scene.material import FALLBACK_AMBIENT, FALLBACK_GREY, FALLBACK_SPECULAR


def grey_card(path: Path, *, light: bool = False, frames: bool = False, lambertian: bool = False) -> Path:
    """A 2 x 2 card facing +Z, a camera in front of it.

    ``lambertian``: a UsdPreviewSurface with no specular (specular workflow, specularColor 0) and the
    default albedo 0.18; else no material (Storm's fallback surface: 0.5 grey, specular 0.1).
    """
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    card = UsdGeom.Mesh.Define(stage, "/Card")
    card.CreatePointsAttr([(-1, -1, 0), (1, -1, 0), (1, 1, 0), (-1, 1, 0)])
    card.CreateFaceVertexCountsAttr([4])
    card.CreateFaceVertexIndicesAttr([0, 1, 2, 3])
    card.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    if lambertian:
        material = UsdShade.Material.Define(stage, "/Matte")
        shader = UsdShade.Shader.Define(stage, "/Matte/S")
        shader.CreateIdAttr("UsdPreviewSurface")
        shader.CreateInput("useSpecularWorkflow", Sdf.ValueTypeNames.Int).Set(1)
        shader.CreateInput("specularColor", Sdf.ValueTypeNames.Color3f).Set(Gf.Vec3f(0, 0, 0))
        material.CreateSurfaceOutput().ConnectToSource(shader.ConnectableAPI(), "surface")
        UsdShade.MaterialBindingAPI.Apply(card.GetPrim()).Bind(material)
    UsdGeom.Camera.Define(stage, "/Cam").AddTranslateOp().Set(Gf.Vec3d(0, 0, 4))
    if light:
        UsdLux.SphereLight.Define(stage, "/Lamp").AddTranslateOp().Set(Gf.Vec3d(0, 0, 1))
    if frames:
        stage.SetStartTimeCode(1)
        stage.SetEndTimeCode(3)
    stage.GetRootLayer().Save()
    return path


@pytest.mark.gl
def test_a_bare_cube_reads_storms_value(tmp_path):
    """Storm (usdrecord) shows a bare Cube's face toward the camera at 0.80: 0.5 grey + 0.1 specular + 0.004 ambient, sRGB."""
    want = float(srgb_encode(FALLBACK_GREY + FALLBACK_SPECULAR + FALLBACK_AMBIENT))
    assert want == pytest.approx(0.80, abs=0.005)  # the hand-derived value is Storm's
    stage = Usd.Stage.CreateNew(str(tmp_path / "cube.usda"))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.Cube.Define(stage, "/Cube")
    UsdGeom.Camera.Define(stage, "/Cam").AddTranslateOp().Set(Gf.Vec3d(0, 0, 6))
    stage.GetRootLayer().Save()
    for pipeline in ("forward", "lpp"):
        out = tmp_path / f"{pipeline}.png"
        passkit.render(str(tmp_path / "cube.usda"), str(out), profile=str(tiny_profile(tmp_path, 64, 64, inherits="desktop")), pipeline=pipeline, camera="/Cam")
        face = read_image(str(out))[0][28:36, 28:36, :3]
        assert face.mean() == pytest.approx(0.80, abs=0.02), pipeline
        assert np.ptp(face) < 2 / 255  # the highlight is at the centre: head-on, as Storm's


@pytest.mark.gl
@pytest.mark.parametrize("profile, lambertian, want", [("desktop", True, 0.5), ("desktop", False, 0.604), ("iphone4s", False, 0.604)])
def test_a_card_facing_the_camera_light(tmp_path, profile, lambertian, want):
    """The camera light has no falloff: a Lambertian 0.18 card (UsdPreviewSurface, specularColor 0) reads Storm's
    0.18 / pi linear, the fallback surface Storm's 0.5 + 0.1 + 0.004 (its simple lighting), under every profile's
    display encode."""
    out = tmp_path / "card.png"
    prof = tiny_profile(tmp_path, 96, 64, inherits=profile)
    passkit.render(str(grey_card(tmp_path / "card.usda", lambertian=lambertian)), str(out), profile=str(prof))
    px = read_image(str(out))[0][..., :3]
    centre = px[24:40, 40:56].reshape(-1, 3)  # the card fills the middle of the frame
    radiance = 0.18 / np.pi if lambertian else want  # the card faces the light: fresnel 0, F0 = 0
    gamma = 2.0 if profile == "iphone4s" else 0.0
    assert centre.mean() == pytest.approx(float(display_encode(np.float64(radiance), gamma)), abs=0.02)


def test_auto_on_and_off(tmp_path):
    unlit = str(grey_card(tmp_path / "unlit.usda"))
    lit = str(grey_card(tmp_path / "lit.usda", light=True))

    def lights(stage, mode):
        scene = Session(stage, "desktop", overrides={"scene.default_light": mode}).scene_at(Usd.TimeCode.Default())
        return [light.path for light in scene.lights], scene.ambient

    assert lights(unlit, "auto")[0] == [PATH] and np.allclose(lights(unlit, "auto")[1], 0.0)  # usdrecord adds no ambient light
    assert lights(lit, "auto")[0] == ["/Lamp"]  # the stage's own light: nothing added
    assert lights(lit, "on")[0] == ["/Lamp", PATH]  # usdrecord's rule: every stage
    assert lights(unlit, "off")[0] == []
    scene = Session(unlit, "desktop").scene_at(Usd.TimeCode.Default())
    light = scene.lights[0]
    assert light.kind == "point" and light.falloff_exponent == 0.0 and not light.casts_shadow
    np.testing.assert_allclose(light.position, scene.camera.world_position, atol=1e-6)  # at the eye
    np.testing.assert_allclose(light.color, CAMERA_LIGHT)
    assert light.range >= 2.0 * scene.camera.far  # past every visible surface


@pytest.mark.gl
def test_off_renders_what_the_stage_has(tmp_path):
    """No light: only the fallback surface's constant ambient (0.004 linear) remains."""
    out = tmp_path / "off.png"
    passkit.render(str(grey_card(tmp_path / "c.usda")), str(out), profile=str(tiny_profile(tmp_path, 48, 32, inherits="desktop")), overrides={"scene.default_light": "off"})
    assert read_image(str(out))[0][..., :3].max() == pytest.approx(float(srgb_encode(FALLBACK_AMBIENT)), abs=1 / 255)


@pytest.mark.gl
def test_the_info_line_appears_once_for_a_sequence(tmp_path):
    stage = grey_card(tmp_path / "seq.usda", frames=True)
    proc = subprocess.run(
        [sys.executable, "-m", "passkit", "render", str(stage), "--frames", "1:3", "-o", str(tmp_path / "f_#.png"), "--profile", str(tiny_profile(tmp_path, 48, 32))],
        capture_output=True, text=True,
    )
    assert proc.returncode == 0, proc.stderr
    lines = [ln for ln in proc.stderr.splitlines() if "no light" in ln]
    assert len(lines) == 1 and lines[0].startswith("passkit: info:") and "scene.default_light=off" in lines[0]


def test_the_setting_is_listed_by_passkit_passes():
    proc = subprocess.run([sys.executable, "-m", "passkit", "passes"], capture_output=True, text=True)
    assert proc.returncode == 0
    assert "scene.default_light = 'auto'" in proc.stdout
