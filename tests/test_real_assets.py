"""Every real asset of tests/data renders as USD's own tools show it: lit by default when it authors no
light, black with ``scene.default_light=off`` (only then; Storm's fallback surface keeps its 0.004 ambient), never a traceback.

Two assets are exempt from "non-black", each for a reason the test checks: ``jointInfluences.usda``
(OpenUSD's skinning-query error cases) has no points at all, and ``blendshapes.usda``'s planes are
single-sided and face away from the default framing camera: their back faces are drawn, as usdrecord draws
them, but keep their own normal (``doubleSided = 0``), so the camera headlight leaves them dark.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
from pxr import Usd
from scenes import tiny_profile

import passkit
from passkit.core.output.image import read_image
from passkit.core.renderer import Session
from passkit.core.scene.material import FALLBACK_AMBIENT

DATA = Path(__file__).parent / "data"
PREVIEW = sorted(p.name for p in (DATA / "openusd_previewsurface").glob("testPreviewSurface*.usda") if ".geom." not in p.name)
ASSETS = [
    "box_animated/BoxAnimated.usdz",
    "cesium_man/CesiumMan.usdz",
    "rigged_simple/RiggedSimple.usdz",
    "common/teapot.usda",
    "common/axis.usda",
    "common/animated_cube_translation.usda",
    "mini_car_kit/assets/vehicles/formula/asset/formulaFullAsset.usda",
    "subdiv_pyramids/Creases_SpinningPyramids.usda",
    "openusd_skel_bake/lbs.usda",
    "openusd_skel_bake/dqs.usda",
    "openusd_hdr_dome/test.usda",
    "upaxis_tests/upAxis_X.usda",
    "upaxis_tests/upAxis_Y.usda",
    "upaxis_tests/upAxis_Z.usda",
    "upaxis_tests/upAxis_invalid.usda",
    *(f"openusd_previewsurface/{name}" for name in PREVIEW),
]


def stage_path(tmp_path: Path, asset: str) -> Path:
    """The asset as a user has it; the upAxis tests with their ``../../../_common/axis.usda`` sublayer in reach."""
    if not asset.startswith("upaxis_tests/"):
        return DATA / asset
    deep = tmp_path / "a" / "b" / "c"
    deep.mkdir(parents=True)
    (tmp_path / "_common").mkdir()
    shutil.copy(DATA / "common" / "axis.usda", tmp_path / "_common" / "axis.usda")
    return Path(shutil.copy(DATA / asset, deep))


def render(tmp_path: Path, stage: Path, **overrides) -> np.ndarray:
    out = tmp_path / f"out_{len(list(tmp_path.glob('out_*')))}.png"
    passkit.render(str(stage), str(out), profile=str(tiny_profile(tmp_path, 240, 160, inherits="iphone4s")), overrides=overrides)
    return read_image(str(out))[0][..., :3]


#: assets whose own lights Storm draws dim (docs/attributes.md 2.5): the brightest sRGB value they must still reach
DIM = {
    # one SphereLight of intensity 1 and radius 0.5, 8 units from the plane: L pi r^2 / d^2 = 0.012, seen through
    # UsdPreviewSurface's albedo / pi and its textures: 0.059 measured (iphone4s display)
    "openusd_previewsurface/testPreviewSurfaceTransform2d.usda": 0.04,
}


@pytest.mark.gl
@pytest.mark.slow
@pytest.mark.parametrize("asset", ASSETS)
def test_real_asset_renders_lit(tmp_path, asset):
    stage = stage_path(tmp_path, asset)
    scene = Session(str(stage), "iphone4s").scene_at(Usd.TimeCode.Default())
    authored_lights = [light for light in scene.lights if not light.path.startswith("/passkit/")]
    px = render(tmp_path, stage)
    assert np.isfinite(px).all()
    # not black: the mini car kit reads a quarter of its palette colours, as Storm (docs/attributes.md 2.4): 0.19 at most
    floor = DIM.get(asset, 0.1)
    assert px.max() > floor and (px.max(-1) > min(0.05, floor / 2)).sum() >= 4, f"{asset}: black ({px.max():.3f})"
    off = render(tmp_path, stage, **{"scene.default_light": "off"})
    if authored_lights:  # the stage's own lights: the default ones never joined, nothing changes
        np.testing.assert_array_equal(off, px)
    else:  # no light: black but for Storm's fallback surface's constant ambient (0.004 linear; gamma 2.0 under iphone4s)
        assert off.max() <= np.sqrt(FALLBACK_AMBIENT) + 1.5 / 255, f"{asset}: not black without the default light"


def test_the_exempt_assets_are_exempt_for_their_reasons():
    influences = Session(str(DATA / "openusd_skel_skinningquery" / "jointInfluences.usda"), "iphone4s").scene_at(Usd.TimeCode.Default())
    assert influences.meshes == []  # its meshes author no points
    session = Session(str(DATA / "openusd_skel_bake" / "blendshapes.usda"), "iphone4s")
    scene = session.scene_at(session.default_time())
    assert len(scene.meshes) == 2  # the skinned plane and its ground-truth twin
    for plane in scene.meshes:
        assert not plane.double_sided
        normal = plane.world[:3, :3] @ plane.normals[0]
        toward_eye = scene.camera.world_position - plane.world_bounds.mean(axis=0)
        assert normal @ toward_eye < 0  # its front faces away from the framing camera: a back face, unlit by the headlight
