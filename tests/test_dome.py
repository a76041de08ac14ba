"""DomeLight: the lat-long convention (passkit.dome) by hand, the dome's frame, and the shlight.dome background on the GPU.

The background pass writes the map's radiance where nothing was drawn; its lookup direction
(Storm's sky dome: the far-plane point of the pixel, turned into the dome's frame) is held to
its numpy twin ``background_uv`` on a block-coloured map, under both pipelines.
"""

from __future__ import annotations

import math

import numpy as np
import OpenImageIO as oiio
import pytest
from pxr import Usd
from scenes import tiny_profile

import passkit
from passkit.core.renderer import Session
from passkit.core.scene.extract import extract_scene
from passkit.dome import Z_POLE, dome_frame, latlong_direction, latlong_uv, view_directions
from passkit.core.scene.stage_file import open_stage
from passkit_shlight import background_uv
from passkit_shlight.projection import latlong_directions

W, H = 48, 32  # render size
BLOCKS = (8, 4)  # the map's blocks across, down
MAP = (64, 32)  # the map's texels (width, height): 8 x 8 texels a block


def test_latlong_uv_by_hand():
    """Storm's ProjectToLatLong: +Z at the image centre, +X a quarter width left of it, +Y the top row."""
    dirs = [(0, 0, 1), (1, 0, 0), (-1, 0, 0), (0, 0, -1), (0, 1, 0), (0, -1, 0), (0, math.sqrt(0.5), math.sqrt(0.5))]
    uv = latlong_uv(dirs)
    np.testing.assert_allclose(uv[:4], [[0.5, 0.5], [0.25, 0.5], [0.75, 0.5], [0.0, 0.5]], atol=1e-12)
    assert uv[4, 1] == 0.0 and uv[5, 1] == 1.0
    np.testing.assert_allclose(uv[6], [0.5, 0.25], atol=1e-12)  # 45 degrees up from +Z
    rng = np.random.default_rng(3)
    d = rng.normal(size=(50, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    np.testing.assert_allclose(latlong_direction(latlong_uv(d)), d, atol=1e-12)


def test_one_convention_with_the_sh_projection():
    """shlight projects texel (row i, column j) from the direction latlong_uv maps back to that texel's centre."""
    h, w = 6, 12
    dirs, _ = latlong_directions(h, w)
    uv = latlong_uv(dirs)
    np.testing.assert_allclose(uv[..., 0], np.broadcast_to((np.arange(w) + 0.5) / w, (h, w)), atol=1e-12)
    np.testing.assert_allclose(uv[..., 1], np.broadcast_to(((np.arange(h) + 0.5) / h)[:, None], (h, w)), atol=1e-12)


def test_view_directions_and_frames():
    persp = np.array([[1.0, 0, 0, 0], [0, 2.0, 0, 0], [0, 0, -1.02, -0.202], [0, 0, -1, 0]])  # near 0.1, far 10
    d = view_directions([[0.0, 0.0], [1.0, 0.0], [0.0, -1.0]], persp)
    np.testing.assert_allclose(d[0], [0, 0, -1], atol=1e-9)
    np.testing.assert_allclose(d[1], np.array([1, 0, -1]) / math.sqrt(2), atol=1e-9)  # x_ndc 1 at P[0][0] = 1: 45 degrees
    np.testing.assert_allclose(d[2], np.array([0, -0.5, -1]) / math.sqrt(1.25), atol=1e-9)
    np.testing.assert_allclose(Z_POLE @ [0, 1, 0], [0, 0, 1])
    scaled = np.diag([2.0, 2.0, 2.0]) @ np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]])  # rotateX 90, scaled
    stage = Usd.Stage.CreateInMemory()
    np.testing.assert_allclose(dome_frame(scaled, stage.DefinePrim("/D", "DomeLight"), "Z"), scaled / 2, atol=1e-12)  # DomeLight: no pole turn
    dome1 = stage.DefinePrim("/D1", "DomeLight_1")
    np.testing.assert_allclose(dome_frame(np.eye(3), dome1, "Z"), Z_POLE)  # poleAxis "scene" on a Z-up stage
    np.testing.assert_allclose(dome_frame(np.eye(3), dome1, "Y"), np.eye(3))
    from passkit.dome import nearest_rotation
    for degenerate in (np.zeros((3, 3)), np.diag([1.0, 0.0, 1.0]), np.diag([-1.0, 0.0, 1.0]), np.full((3, 3), np.nan)):
        r = nearest_rotation(degenerate)
        assert np.isfinite(r).all() and np.linalg.det(r) == pytest.approx(1.0), degenerate
    np.testing.assert_allclose(nearest_rotation(np.diag([-2.0, 2.0, 2.0])), np.diag([-1.0, 1.0, 1.0]))  # a mirror stays


def test_z_up_dome_rotated_like_the_thumbnail_generator_keeps_its_sky_up(tmp_path):
    """A Z-up stage's DomeLight with rotateX 90 (generate_thumbnail.py's rule): the map's +Y is world up."""
    path = tmp_path / "d.usda"
    path.write_text('#usda 1.0\n(\n    upAxis = "Z"\n)\ndef DomeLight "Dome"\n{\n    asset inputs:texture:file = @sky.exr@\n'
                    '    float xformOp:rotateX = 90\n    uniform token[] xformOpOrder = ["xformOp:rotateX"]\n}\n')
    dome = extract_scene(open_stage(path)).lights[0]
    assert dome.kind == "dome" and dome.texture.endswith("sky.exr")
    np.testing.assert_allclose(dome.frame @ [0, 1, 0], [0, 1, 0], atol=1e-6)  # dome +Y -> world +Y (up)
    np.testing.assert_allclose(np.linalg.det(dome.frame), 1.0)


def _block_map(path) -> np.ndarray:
    """A MAP lat-long EXR (top row first in the file) whose BLOCKS are coloured (column / 8, row / 4, 1 - column / 8)."""
    w, h = MAP
    j = np.arange(w) // (w // BLOCKS[0])
    i = np.arange(h) // (h // BLOCKS[1])
    img = np.zeros((h, w, 3), np.float32)
    img[..., 0] = (j[None, :] + 1) / BLOCKS[0]
    img[..., 1] = (i[:, None] + 1) / BLOCKS[1]
    img[..., 2] = 1.0 - j[None, :] / BLOCKS[0]
    out = oiio.ImageOutput.create(str(path))
    out.open(str(path), oiio.ImageSpec(w, h, 3, oiio.HALF))
    out.write_image(img)
    out.close()
    return img


STAGE = """#usda 1.0
(
    upAxis = "Y"
    metersPerUnit = 1
)
def Camera "Cam"
{
    float focalLength = 18
    float horizontalAperture = 36
    float verticalAperture = 24
    float2 clippingRange = (0.1, 100)
    float3 xformOp:rotateXYZ = (20, -35, 0)
    uniform token[] xformOpOrder = ["xformOp:rotateXYZ"]
}
def Mesh "Card"
{
    int[] faceVertexCounts = [4]
    int[] faceVertexIndices = [0, 1, 2, 3]
    point3f[] points = [(-1, -1, -4), (1, -1, -4), (1, 1, -4), (-1, 1, -4)]
    color3f[] primvars:displayColor = [(1, 1, 1)]
    uniform token subdivisionScheme = "none"
    float3 xformOp:rotateXYZ = (20, -35, 0)
    uniform token[] xformOpOrder = ["xformOp:rotateXYZ"]
}
def DomeLight "Dome"
{
    asset inputs:texture:file = @map.exr@
    float inputs:intensity = 0.25
    float xformOp:rotateY = 30
    uniform token[] xformOpOrder = ["xformOp:rotateY"]
}
"""


def _render(tmp_path, pipeline, **overrides) -> np.ndarray:
    out = tmp_path / f"{pipeline}_{len(overrides)}.exr"
    passkit.render(str(tmp_path / "dome.usda"), str(out), profile=str(tiny_profile(tmp_path, W, H)), pipeline=pipeline, overrides=overrides)
    buf = oiio.ImageBuf(str(out))
    return buf.get_pixels(oiio.FLOAT)[..., :3]  # top row first


@pytest.mark.gl
@pytest.mark.parametrize("pipeline", ["forward", "lpp"])
def test_background_is_the_map_along_the_twins_directions(tmp_path, pipeline):
    img = _block_map(tmp_path / "map.exr")
    (tmp_path / "dome.usda").write_text(STAGE)
    px = _render(tmp_path, pipeline)
    scene = Session(str(tmp_path / "dome.usda"), "desktop").scene_at(Usd.TimeCode.Default())
    dome = next(light for light in scene.lights if light.kind == "dome")
    x = (np.arange(W) + 0.5) / W * 2 - 1
    y = 1 - (np.arange(H) + 0.5) / H * 2
    ndc = np.stack(np.meshgrid(x, y), axis=-1)
    uv = background_uv(ndc, scene.camera.view, scene.camera.projection(W / H), dome.frame)
    col = np.floor(uv[..., 0] * MAP[0]).astype(int) % MAP[0]
    row = np.clip(np.floor(uv[..., 1] * MAP[1]).astype(int), 0, MAP[1] - 1)
    want = img[row, col]  # the map's texel under each pixel, unscaled by the light's 0.25 (Storm draws the map itself)
    fu, fv = (uv[..., 0] * BLOCKS[0]) % 1.0, (uv[..., 1] * BLOCKS[1]) % 1.0
    margin = 1.5 / 8  # 1.5 texels of a block from its edges: bilinear filtering cannot reach across
    inside = (fu > margin) & (fu < 1 - margin) & (fv > margin) & (fv < 1 - margin)
    off = _render(tmp_path, pipeline, **{"shlight.dome.visible": False})
    card = off.max(-1) > 0.0  # without the sky only the card (lit by the dome's SH) is not black
    assert 40 < card.sum() < W * H / 3
    np.testing.assert_allclose(px[card], off[card], atol=1e-3)  # the card is drawn over the sky, not painted over
    sky = inside & ~card
    assert sky.sum() > W * H / 5
    np.testing.assert_allclose(px[sky], want[sky], atol=2e-3)
    assert len({tuple(c) for c in want[sky].round(3)}) >= 4  # several blocks seen: the test can tell directions apart


@pytest.mark.parametrize("pipeline", ["forward", "lpp"])
def test_the_pass_costs_one_scene_load_and_store_and_nothing_when_off(pipeline):
    """On: after the opaque shading, before forward.transparent, loading and storing the scene target; off: culled."""
    from passkit.core.graph.compile import compile_graph
    from passkit.core.registry import build_registry
    from passkit.core.config.settings import resolve_settings

    reg = build_registry()
    prof = reg.profiles.resolve("iphone4s")
    pipe = reg.pipelines[pipeline]
    plans = {}
    for visible in (True, False):
        settings = resolve_settings(reg.declared_settings(), [("pipeline", pipe.settings), ("profile", prof.settings), ("test", {"shlight.dome.visible": visible})])
        plans[visible] = compile_graph(pipe, reg.passes, prof, settings, ()).load_store()
    names = [t.name for t in plans[True].passes]
    assert names.index("shlight.dome") == names.index("forward.transparent") - 1
    dome = next(t for t in plans[True].passes if t.name == "shlight.dome")
    scene = 360 * 300 * 8  # iphone4s: the internal size, rgba16f
    assert dome.bytes_stored == scene and dome.bytes_loaded == scene + 360 * 300 * 4  # the scene target, and the depth it samples
    assert "shlight.dome" not in [t.name for t in plans[False].passes]
    assert plans[True].bytes_per_frame - plans[False].bytes_per_frame == dome.bytes_loaded + dome.bytes_stored
