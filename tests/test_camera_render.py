"""Cameras through the pipelines: orthographic windows, aperture offsets, exposure, the camera choice rule."""

from __future__ import annotations

import logging
import sys
from pathlib import Path

import numpy as np
import pytest
from pxr import Gf, Usd, UsdGeom, UsdLux
from scenes import tiny_profile

import passkit
from passkit.core.output.image import read_image
from passkit.core.renderer import Session
from passkit.core.scene.camera import framing_camera, orbit_direction
from passkit.resources import BACKBUFFER

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "stages"))
import make_stages  # noqa: E402

W, H = 480, 320


def quad_stage(tmp_path: Path, *, orthographic: bool, offsets=(0.0, 0.0), name="quad.usda") -> Path:
    """A 2 x 2 m quad (y = 0) lit by a shadowing sun, seen straight down from 10 m.

    Apertures 40 x 20 (tenths of a metre), expanded to 40 x 26.67 on a 3:2 image. Orthographic:
    a 4 m wide window, so the quad covers half the width. Perspective with a 100 mm focal
    length: the same 4 m at the quad's 10 m distance.
    """
    path = tmp_path / name
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    make_stages.plane(stage, "/Quad", 1.0, make_stages.material(stage, "/Looks/Grey", (0.6, 0.6, 0.6), 0.7))
    sun = UsdLux.DistantLight.Define(stage, "/Sun")
    sun.CreateNormalizeAttr(True)  # colour = intensity (no solid-angle factor)
    sun.CreateIntensityAttr(1.0)  # UsdLux's fallback is 50000
    UsdLux.ShadowAPI.Apply(sun.GetPrim()).CreateShadowEnableAttr(True)
    sun.AddRotateXYZOp().Set(Gf.Vec3f(-70, 15, 0))
    cam = UsdGeom.Camera.Define(stage, "/Cam")
    cam.CreateProjectionAttr(UsdGeom.Tokens.orthographic if orthographic else UsdGeom.Tokens.perspective)
    cam.CreateFocalLengthAttr(0.0 if orthographic else 100.0)  # ortho ignores it: 0 is fine
    cam.CreateHorizontalApertureAttr(40.0)
    cam.CreateVerticalApertureAttr(20.0)
    cam.CreateHorizontalApertureOffsetAttr(offsets[0])
    cam.CreateVerticalApertureOffsetAttr(offsets[1])
    cam.CreateClippingRangeAttr(Gf.Vec2f(0.5, 50.0))
    cam.AddTranslateOp().Set(Gf.Vec3d(0, 10, 0))
    cam.AddRotateXOp().Set(-90.0)  # look down -Y; image up is world -Z
    stage.GetRootLayer().Save()
    return path


def covered(png: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(covered mask, its column range, its row range) of a rendered image on a black background."""
    px = read_image(str(png))[0][..., :3]
    mask = px.max(-1) > 0.05
    cols, rows = np.flatnonzero(mask.any(0)), np.flatnonzero(mask.any(1))
    return mask, np.array([cols.min(), cols.max()]), np.array([rows.min(), rows.max()])


def render_quad(tmp_path, pipeline, **kwargs) -> Path:
    stage = quad_stage(tmp_path, **kwargs)
    out = tmp_path / f"{pipeline}.png"
    passkit.render(str(stage), str(out), profile=str(tiny_profile(tmp_path, W, H)), pipeline=pipeline, overrides={"post.bloom.intensity": 0.0})
    return out


@pytest.mark.gl
@pytest.mark.parametrize(
    "pipeline, orthographic",
    [("forward", True), ("lpp", True), ("lpp", False)],
    ids=["forward-orthographic", "lpp-orthographic", "lpp-perspective"],
)
def test_the_quad_covers_half_the_width(tmp_path, pipeline, orthographic):
    """2 m of a 4 m window at 480 px: 240 columns (120..359), and 240 rows (40..279)."""
    out = render_quad(tmp_path, pipeline, orthographic=orthographic)
    mask, cols, rows = covered(out)
    assert mask.any(0).sum() == 240 and cols.tolist() == [120, 359]
    assert mask.any(1).sum() == 240 and rows.tolist() == [40, 279]
    # the shadowed sun lights the bare quad evenly: no false shadow (acne) in the csm mask
    px = read_image(str(out))[0][..., :3]
    inner = px[45:275, 125:355].mean(-1)
    assert inner.min() > 0.97 * inner.max()


@pytest.mark.gl
@pytest.mark.parametrize("orthographic", [True, False], ids=["orthographic", "perspective"])
def test_aperture_offsets_shift_the_image(tmp_path, orthographic):
    """Offsets (5, 2) tenths move the window by 5/40 of its width and 2/26.67 of its height:
    the image content moves 60 px left and 24 px down (rows are top first)."""
    _, cols, rows = covered(render_quad(tmp_path, "lpp", orthographic=orthographic, offsets=(5.0, 2.0)))
    assert cols.tolist() == [60, 299]
    assert rows.tolist() == [64, 303]


# -- exposure -------------------------------------------------------------------------------------


def exposure_stage(tmp_path: Path, exposure: float) -> Path:
    path = tmp_path / f"exposure_{exposure:g}.usda"
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    grey = make_stages.material(stage, "/Looks/Grey", (0.6, 0.6, 0.6), 0.4, specular=(0.5, 0.5, 0.5))
    make_stages.plane(stage, "/Ground", 3.0, grey)
    make_stages.box(stage, "/Box", (0.0, 0.5, 0.0), (1.0, 1.0, 1.0), grey)
    sphere = UsdLux.SphereLight.Define(stage, "/Lamp")
    sphere.CreateIntensityAttr(3.0)  # bright enough to bloom
    sphere.AddTranslateOp().Set(Gf.Vec3d(0.8, 1.2, 0.8))
    sun = UsdLux.DistantLight.Define(stage, "/Sun")
    sun.CreateNormalizeAttr(True)  # colour = intensity (no solid-angle factor)
    sun.CreateIntensityAttr(0.8)
    sun.AddRotateXYZOp().Set(Gf.Vec3f(-50, 30, 0))
    make_stages.camera(stage, "/Cam", (3.0, 2.5, 4.0), (0.0, 0.4, 0.0))
    UsdGeom.Camera(stage.GetPrimAtPath("/Cam")).CreateExposureAttr(exposure)
    stage.GetRootLayer().Save()
    return path


@pytest.mark.gl
@pytest.mark.parametrize("inherits, combined", [("desktop", True), ("iphone4", False)], ids=["half-float-combined", "rgba8-separate-chain"])
def test_camera_exposure_is_post_exposure(tmp_path, inherits, combined):
    """Camera ``exposure = 1`` doubles the radiance post grades: the image of ``post.exposure = 1``."""
    profile = str(tiny_profile(tmp_path, inherits=inherits))
    common = {"post.combined": combined}

    def png(stage, name, **overrides):
        out = tmp_path / f"{name}.png"
        passkit.render(str(stage), str(out), profile=profile, pipeline="lpp", overrides={**common, **overrides})
        return read_image(str(out))[0]

    one, zero = exposure_stage(tmp_path, 1.0), exposure_stage(tmp_path, 0.0)
    by_camera = png(one, "camera")
    by_setting = png(zero, "setting", **{"post.exposure": 1.0})
    plain = png(zero, "plain")
    np.testing.assert_array_equal(by_camera, by_setting)
    assert np.abs(by_camera - plain).max() > 0.1  # and exposure does brighten it
    if inherits == "desktop":  # the linear EXR is the radiance before exposure
        exrs = []
        for stage in (one, zero):
            out = tmp_path / f"{stage.stem}.exr"
            passkit.render(str(stage), str(out), profile=profile, pipeline="lpp")
            exrs.append(read_image(str(out))[0])
        np.testing.assert_array_equal(exrs[0], exrs[1])


# -- the camera choice rule -----------------------------------------------------------------------


def test_with_two_cameras_and_no_settings_the_default_camera_frames_the_scene(tmp_path, caplog):
    stage = exposure_stage(tmp_path, 0.0)
    edit = Usd.Stage.Open(str(stage))
    make_stages.camera(edit, "/Other", (-3.0, 2.0, 3.0), (0.0, 0.0, 0.0))
    edit.GetRootLayer().Save()
    session = Session(str(stage), str(tiny_profile(tmp_path)), "forward")
    with caplog.at_level(logging.INFO, logger="passkit"):
        scene = session.scene_at(session.default_time())
        session.scene_at(session.default_time())
    assert scene.camera.path is None and scene.camera.focal_length == 50  # the default framing camera
    infos = [r.getMessage() for r in caplog.records if r.levelno == logging.INFO]
    assert infos == [f"{stage}: 2 cameras and no --camera or render settings camera: rendering through the default framing camera (name one with --camera)"]
    # --camera wins over the rule, silently
    caplog.clear()
    chosen = Session(str(stage), str(tiny_profile(tmp_path)), "forward", camera="/Other")
    with caplog.at_level(logging.INFO, logger="passkit"):
        assert chosen.scene_at(chosen.default_time()).camera.path == "/Other"
    assert not caplog.records


def _frame(session: Session) -> np.ndarray:
    graph = session.compile()
    session.prepare(graph)
    try:
        session.draw(graph, session.scene_at(session.default_time()))
        return session.read(BACKBUFFER).copy()
    finally:
        session.close()


@pytest.mark.gl
def test_an_explicit_camera_overrides_the_stages_without_editing_it(tmp_path, caplog):
    """A passkit.model.Camera renders exactly as the prim it was read from, reads no camera from the stage
    (no info line about the choice) and authors nothing: the session layer stays empty."""
    stage = exposure_stage(tmp_path, 0.0)
    edit = Usd.Stage.Open(str(stage))
    make_stages.camera(edit, "/Other", (-3.0, 2.0, 3.0), (0.0, 0.0, 0.0))
    edit.GetRootLayer().Save()
    profile = str(tiny_profile(tmp_path))
    through_prim = Session(str(stage), profile, "forward", camera="/Other")
    camera = through_prim.scene_at(through_prim.default_time()).camera
    through_prim.close()
    explicit = Session(str(stage), profile, "forward", camera=camera)
    with caplog.at_level(logging.INFO, logger="passkit"):
        pixels = _frame(explicit)
    assert not caplog.records
    assert np.array_equal(pixels, _frame(Session(str(stage), profile, "forward", camera="/Other")))
    assert not explicit.stage.GetSessionLayer().rootPrims  # nothing authored
    # and a free camera orbiting the bounds sees something else; replacing it between frames is allowed
    orbiting = Session(str(stage), profile, "forward", camera=camera)
    scene = orbiting.scene_at(orbiting.default_time())
    orbiting.camera = framing_camera(scene.bounds, orbit_direction(120, 30))
    assert not np.array_equal(_frame(orbiting), pixels)


@pytest.mark.gl
def test_a_session_with_other_settings_takes_over_the_extracted_scene(tmp_path):
    """take_scene: the second session starts without extracting again and renders what a fresh one renders;
    one with another default light or camera does not take it."""
    stage = exposure_stage(tmp_path, 0.0)
    profile = str(tiny_profile(tmp_path))
    first = Session(str(stage), profile, "forward")
    first.scene_at(first.default_time())
    brighter = Session(str(stage), profile, "forward", overrides={"post.exposure": "1"}, registry=first.registry, stage=first.stage)
    assert not Session(str(stage), profile, "forward", camera="/Cam", stage=first.stage).take_scene(first)
    assert not Session(str(stage), profile, "forward", overrides={"scene.default_light": "off"}, stage=first.stage).take_scene(first)
    assert brighter.take_scene(first) and first.sync is None
    graph = brighter.compile()
    brighter.prepare(graph)
    brighter.draw(graph, brighter.scene_at(brighter.default_time()))
    assert not brighter.sync.stats.full
    taken = brighter.read(BACKBUFFER).copy()
    brighter.close()
    first.close()
    fresh = _frame(Session(str(stage), profile, "forward", overrides={"post.exposure": "1"}))
    assert np.array_equal(taken, fresh) and fresh.mean() > _frame(Session(str(stage), profile, "forward")).mean()
