"""Default lighting for stages without lights: values, the setting's three modes, the one info line."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, UsdLux, UsdShade
from scenes import tiny_profile

import passkit
from passkit.core.image import read_image
from passkit.core.renderer import Session
from passkit.core.scene.default_light import AMBIENT, HEADLIGHT, PATH
from passkit.core.tonemap import luminance, post_display

WARMING = np.array([236, 138, 0]) / 255


def grey_card(path: Path, *, light: bool = False, frames: bool = False, lambertian: bool = False) -> Path:
    """A 2 x 2 grey (UsdPreviewSurface's default albedo 0.18) card facing +Z, a camera in front of it.

    ``lambertian``: a material with no specular (specular workflow, specularColor 0); else no
    material (the display-colour fallback: 0.18 and the dielectric specular 0.04).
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


@pytest.mark.parametrize("gamma, want", [(2.0, 0.50), (0.0, 0.54)], ids=["iphone4s", "desktop"])
def test_the_documented_values_read_mid_grey_after_post(gamma, want):
    radiance = 0.18 * (HEADLIGHT + AMBIENT)
    shown = post_display(np.full((1, 3), radiance), tint=WARMING, density=0.25, gamma=gamma)
    assert luminance(shown)[0] == pytest.approx(want, abs=0.005)


@pytest.mark.parametrize("profile, lambertian, want", [("iphone4s", True, 0.50), ("desktop", True, 0.54), ("iphone4s", False, 0.536)])
def test_a_grey_card_facing_the_camera_reads_mid_grey(tmp_path, profile, lambertian, want):
    """Lambertian: the documented mid-grey; the default material adds its 0.04 specular, the headlight on its highlight.

    The values are the Blinn-Phong model's (a light of colour c on a white surface shows c): ``surface.model = blinn-phong``."""
    out = tmp_path / "card.png"
    passkit.render(str(grey_card(tmp_path / "card.usda", lambertian=lambertian)), str(out), profile=str(tiny_profile(tmp_path, 96, 64, inherits=profile)),
                   overrides={"surface.model": "blinn-phong"})
    px = read_image(str(out))[0][..., :3]
    centre = px[24:40, 40:56].reshape(-1, 3)  # the card fills the middle of the frame
    assert luminance(centre).mean() == pytest.approx(want, abs=0.02)


def test_auto_on_and_off(tmp_path):
    unlit = str(grey_card(tmp_path / "unlit.usda"))
    lit = str(grey_card(tmp_path / "lit.usda", light=True))

    def lights(stage, mode):
        scene = Session(stage, "desktop", overrides={"scene.default_light": mode}).scene_at(Usd.TimeCode.Default())
        return [light.path for light in scene.lights], scene.ambient

    assert lights(unlit, "auto")[0] == [PATH] and np.allclose(lights(unlit, "auto")[1], AMBIENT)
    assert lights(lit, "auto") [0] == ["/Lamp"]  # the stage's own light: nothing added
    assert lights(lit, "on")[0] == ["/Lamp", PATH]
    assert lights(unlit, "off")[0] == [] and np.allclose(lights(unlit, "off")[1], 0.0)
    headlight = Session(unlit, "desktop").scene_at(Usd.TimeCode.Default())
    toward_eye = headlight.camera.world_position / np.linalg.norm(headlight.camera.world_position)
    np.testing.assert_allclose(headlight.lights[0].direction, toward_eye, atol=1e-6)  # along the view, toward the eye


def test_off_renders_what_the_stage_has_black(tmp_path):
    out = tmp_path / "off.png"
    passkit.render(str(grey_card(tmp_path / "c.usda")), str(out), profile=str(tiny_profile(tmp_path, 48, 32)), overrides={"scene.default_light": "off"})
    assert read_image(str(out))[0][..., :3].max() == 0.0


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
