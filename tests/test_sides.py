"""Back faces as usdrecord draws them: both faces of every mesh, a single-sided back face lit with its own normal,
a double-sided one with the normal turned toward the viewer; ``scene.cull_back_faces`` culls single-sided backs."""

from __future__ import annotations

import numpy as np
import pytest
from pxr import Gf, Usd, UsdGeom, UsdLux
from scenes import tiny_profile

import passkit
from passkit.core.output.image import read_image
from passkit.core.scene.sides import flips_back_normal, mesh_cull


def test_cull_and_flip_rules():
    assert mesh_cull(double_sided=False, cull_back_faces=False) is None
    assert mesh_cull(double_sided=True, cull_back_faces=False) is None
    assert mesh_cull(double_sided=False, cull_back_faces=True) == "back"
    assert mesh_cull(double_sided=True, cull_back_faces=True) is None
    assert flips_back_normal(True) and not flips_back_normal(False)


def sides_stage(path, *, dome: float = 0.0) -> str:
    """The corpus' meshes/singleSided layout (a front quad on the left, a back-facing one on the right, both
    single-sided) plus a double-sided back-facing quad at the top, seen from +Z with a light behind the camera."""
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    quads = {
        "/Front": ([(-2, -2, 0), (0, -2, 0), (0, 1, 0), (-2, 1, 0)], False),  # counter-clockwise from +Z
        "/Back": ([(0, -2, 0), (0, 1, 0), (2, 1, 0), (2, -2, 0)], False),  # clockwise from +Z: its back faces the camera
        "/BackDouble": ([(-2, 1, 0), (-2, 2, 0), (2, 2, 0), (2, 1, 0)], True),
    }
    for name, (points, double) in quads.items():
        mesh = UsdGeom.Mesh.Define(stage, name)
        mesh.CreatePointsAttr(points)
        mesh.CreateFaceVertexCountsAttr([4])
        mesh.CreateFaceVertexIndicesAttr([0, 1, 2, 3])
        mesh.CreateDoubleSidedAttr(double)
        mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
        mesh.CreateDisplayColorAttr([(0.8, 0.8, 0.8)])
    light = UsdLux.DistantLight.Define(stage, "/Sun")  # shines along -Z (toward the quads from the camera's side)
    light.CreateIntensityAttr(1.0)
    light.CreateNormalizeAttr(True)  # intensity 1 as the colour scale, not weighed by the sun's disc
    if dome:
        UsdLux.DomeLight.Define(stage, "/Sky").CreateIntensityAttr(dome)
    cam = UsdGeom.Camera.Define(stage, "/Camera")
    cam.CreateFocalLengthAttr(20.0)
    cam.CreateHorizontalApertureAttr(24.0)
    cam.CreateVerticalApertureAttr(24.0)
    cam.CreateClippingRangeAttr(Gf.Vec2f(0.1, 100.0))
    cam.AddTranslateOp().Set(Gf.Vec3d(0, 0, 6))
    stage.GetRootLayer().Save()
    return str(path)


def render(tmp_path, stage, pipeline, name, **overrides):
    out = tmp_path / f"{name}.exr"
    passkit.render(stage, str(out), profile=str(tiny_profile(tmp_path, 64, 64)), pipeline=pipeline, camera="/Camera", aovs=["depth"], overrides=overrides)
    return read_image(str(out))[0]


# pixel rows/columns of the three quads in the 64 x 64 image (row 0 at the top)
FRONT, BACK, DOUBLE = (44, 16), (44, 48), (18, 32)


@pytest.mark.gl
@pytest.mark.parametrize("pipeline", ["forward", "lpp"])
def test_both_faces_drawn_and_lit_as_storm(tmp_path, pipeline):
    img = render(tmp_path, sides_stage(tmp_path / "sides.usda"), pipeline, "both")
    depth, rgb = img[..., 3], img[..., :3]
    for where in (FRONT, BACK, DOUBLE):
        assert depth[where] < 1.0, f"{where}: nothing drawn"
    assert rgb[FRONT].min() > 0.05  # lit from the camera's side
    assert rgb[DOUBLE] == pytest.approx(rgb[FRONT], rel=5e-2)  # lit as a front (the specular varies with the view a little)
    assert rgb[BACK].max() < 0.005  # single-sided back: its normal faces away from the light: only the fallback surface's ambient 0.004


@pytest.mark.gl
@pytest.mark.parametrize("pipeline", ["forward", "lpp"])
def test_single_sided_back_takes_the_ambient_along_its_own_normal(tmp_path, pipeline):
    img = render(tmp_path, sides_stage(tmp_path / "sides.usda", dome=0.5), pipeline, "dome")
    assert img[BACK][:3].min() > 0.01  # the dome lights it from behind


@pytest.mark.gl
@pytest.mark.parametrize("pipeline", ["forward", "lpp"])
def test_cull_back_faces_setting(tmp_path, pipeline):
    stage = sides_stage(tmp_path / "sides.usda")
    img = render(tmp_path, stage, pipeline, "culled", **{"scene.cull_back_faces": True})
    depth = img[..., 3]
    assert depth[FRONT] < 1.0 and depth[DOUBLE] < 1.0
    assert depth[BACK] >= 1.0  # culled: the single-sided back face is gone
    both = render(tmp_path, stage, pipeline, "both")
    assert (both[..., 3] < 1.0).sum() > (depth < 1.0).sum() + 400  # the 2 x 3 m quad: about 480 pixels
