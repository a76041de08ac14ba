"""Cameras: default framing rule, authored cameras, errors."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pxr import Gf, Usd, UsdGeom

from passkit.core.scene.camera import DEFAULT_DIRECTION, default_camera, framing_camera, orbit_direction, stage_cameras
from passkit.core.scene.extract import extract_scene
from passkit.core.scene.stage_file import open_stage
from passkit.errors import PasskitError

STAGE = """#usda 1.0
(
    upAxis = "Z"
    metersPerUnit = 0.01
)
def Camera "Cam"
{
    float focalLength = 35
    float horizontalAperture = 20
    float verticalAperture = 10
    float horizontalApertureOffset = 1
    float2 clippingRange = (10, 10000)
    double3 xformOp:translate = (0, -500, 100)
    float3 xformOp:rotateXYZ = (90, 0, 0)
    uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateXYZ"]
}
def Xform "NotACam" {}
def Mesh "Tri"
{
    int[] faceVertexCounts = [3]
    int[] faceVertexIndices = [0, 1, 2]
    point3f[] points = [(-100, 0, 0), (100, 0, 0), (0, 0, 200)]
}
"""


@pytest.fixture
def stage(tmp_path):
    path = tmp_path / "cam.usda"
    path.write_text(STAGE)
    return open_stage(path)


def test_authored_camera_in_metres(stage):
    cam = extract_scene(stage, camera_path="/Cam").camera
    assert cam.path == "/Cam"
    assert (cam.focal_length, cam.horizontal_aperture, cam.vertical_aperture) == (35, 20, 10)
    assert cam.horizontal_aperture_offset == 1
    assert cam.near == pytest.approx(0.1) and cam.far == pytest.approx(100)
    # stage (0, -500, 100) cm, Z-up -> world (0, 1, 5) m
    assert np.allclose(cam.world_position, [0, 1, 5], atol=1e-9)
    # rotated 90 about X in a Z-up stage: looks along stage +Y = world -Z, with world +Y up
    inv = np.linalg.inv(cam.view)
    assert np.allclose(inv[:3, 2], [0, 0, 1], atol=1e-9)  # camera +Z (backwards) = world +Z
    assert np.allclose(inv[:3, 1], [0, 1, 0], atol=1e-9)
    assert np.allclose(np.linalg.det(cam.view[:3, :3]), 1)  # rigid: view space in metres
    p = cam.view @ [0, 1, 0, 1]  # the triangle's centre is in front of the camera
    assert p[2] == pytest.approx(-5)


def test_missing_camera_prim(stage):
    with pytest.raises(PasskitError, match="/Nope"):
        extract_scene(stage, camera_path="/Nope")
    with pytest.raises(PasskitError, match="/NotACam.*not a Camera"):
        extract_scene(stage, camera_path="/NotACam")


def test_default_camera_frames_bounds(stage):
    scene = extract_scene(stage)
    cam = scene.camera
    assert cam.path is None and cam.focal_length == 50
    assert (cam.horizontal_aperture, cam.vertical_aperture) == (36, 24)
    lo, hi = scene.bounds
    assert np.allclose(lo, [-1, 0, -0.0]) and np.allclose(hi, [1, 2, 0])
    centre, r = (lo + hi) / 2, np.linalg.norm(hi - lo) / 2
    eye = cam.world_position
    d = r / math.sin(math.atan(12 / 50))
    assert np.allclose(eye, centre + DEFAULT_DIRECTION * d)
    assert np.allclose((cam.view @ np.r_[centre, 1])[:2], 0, atol=1e-9)
    # the bounding sphere fits the vertical field of view
    proj = cam.projection(36 / 24)
    for corner in np.array(np.meshgrid(*zip(lo, hi))).T.reshape(-1, 3):
        clip = proj @ cam.view @ np.r_[corner, 1]
        ndc = clip[:3] / clip[3]
        assert np.all(np.abs(ndc) <= 1)


def test_default_camera_without_geometry():
    cam = default_camera(None)
    assert np.isfinite(cam.view).all() and cam.near > 0 and cam.far > cam.near


def test_orbit_direction_of_the_default_angles_is_the_default_direction():
    assert np.allclose(orbit_direction(math.degrees(math.atan2(1, 2)), math.degrees(math.asin(1 / math.sqrt(6)))), DEFAULT_DIRECTION)
    assert np.allclose(orbit_direction(0, 0), [0, 0, 1]) and np.allclose(orbit_direction(90, 0), [1, 0, 0])
    assert np.allclose(orbit_direction(0, 90), [0, 1, 0], atol=1e-12)


def test_framing_camera_orbits_zooms_and_pans_about_the_bounds():
    bounds = np.array([[-1.0, 0.0, -2.0], [3.0, 2.0, 2.0]])
    centre, r = np.array([1.0, 1.0, 0.0]), math.sqrt(36) / 2
    d = r / math.sin(math.atan(12 / 50))
    assert np.array_equal(framing_camera(bounds).view, default_camera(bounds).view)
    side = framing_camera(bounds, orbit_direction(90, 0), distance=0.5)
    assert np.allclose(side.world_position, centre + [d / 2, 0, 0])  # half the framing distance, on +X
    assert np.allclose((side.view @ np.r_[centre, 1])[:2], 0, atol=1e-9)  # still looking at the centre
    assert side.near == pytest.approx((d / 2 - r) / 2) and side.far == pytest.approx(2 * (d / 2 + r))
    inside = framing_camera(bounds, distance=0.2)  # 0.86 r from the centre: inside the bounding sphere
    assert inside.near == pytest.approx(r / 1000) and inside.far == pytest.approx(2 * (0.2 * d + r))
    panned = framing_camera(bounds, orbit_direction(90, 0), pan=(1.0, -0.5))
    right, up = panned.view[0, :3], panned.view[1, :3]
    assert np.allclose(right, [0, 0, -1]) and np.allclose(up, [0, 1, 0])  # looking down -X
    assert np.allclose(panned.world_position, centre + [d, 0, 0] + r * (right * 1.0 - up * 0.5))
    assert np.allclose((panned.view @ np.r_[centre + r * (right - 0.5 * up), 1])[:2], 0, atol=1e-9)  # the moved target is centred


# -- projections against Gf.Camera / Gf.Frustum ---------------------------------------------------


def camera_stage(tmp_path, *, mpu=1.0, up="Y", name="cams.usda", **attrs):
    """A stage with one Camera /Cam (attributes as keyword arguments, USD names with ':' as '_')."""
    path = tmp_path / name
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, up)
    UsdGeom.SetStageMetersPerUnit(stage, mpu)
    cam = UsdGeom.Camera.Define(stage, "/Cam")
    for key, value in attrs.items():
        cam.GetPrim().GetAttribute(key.replace("_", ":")).Set(value)
    cam.AddTranslateOp().Set(Gf.Vec3d(1, 2, 30))
    cam.AddRotateXYZOp().Set(Gf.Vec3f(-10, 20, 5))
    stage.GetRootLayer().Save()
    return stage


@pytest.mark.parametrize("projection", ["perspective", "orthographic"])
@pytest.mark.parametrize("mpu, up", [(1.0, "Y"), (0.01, "Z")])
@pytest.mark.parametrize("apertures, aspect, conformed", [((20.0, 10.0), 1.5, (20.0, 20.0 / 1.5)), ((20.0, 20.0), 1.5, (30.0, 20.0))])
def test_projection_matches_gf_frustum(tmp_path, projection, mpu, up, apertures, aspect, conformed):
    """passkit's matrix (metres) maps view points as Gf.Frustum's (scene units) does, after expandAperture.

    usd-core has no CameraUtil, so the conformed apertures are written out by hand: 20 x 10 on a
    1.5 image keeps the horizontal aperture, 20 x 20 keeps the vertical one.
    """
    stage = camera_stage(
        tmp_path, mpu=mpu, up=up, projection=projection, focalLength=35.0, horizontalAperture=apertures[0],
        verticalAperture=apertures[1], horizontalApertureOffset=3.0, verticalApertureOffset=-2.0, clippingRange=Gf.Vec2f(0.5, 80.0),
    )
    cam = extract_scene(stage, camera_path="/Cam").camera
    assert cam.orthographic == (projection == "orthographic")
    gf = UsdGeom.Camera(stage.GetPrimAtPath("/Cam")).GetCamera(Usd.TimeCode.Default())
    gf.horizontalAperture, gf.verticalAperture = conformed
    gf_proj = np.array(gf.frustum.ComputeProjectionMatrix()).T  # column-vector, scene units
    rng = np.random.default_rng(3)
    points_units = np.c_[rng.uniform(-5, 5, (50, 2)), rng.uniform(-70, -1, 50)]
    want = np.c_[points_units, np.ones(50)] @ gf_proj.T
    got = np.c_[points_units * mpu, np.ones(50)] @ cam.projection(aspect).T
    # Gf.Camera holds apertures as float32
    np.testing.assert_allclose(got[:, :3] / got[:, 3:], want[:, :3] / want[:, 3:], rtol=1e-6, atol=1e-7)
    if projection == "orthographic":  # the window itself: tenths of a scene unit, in metres
        window = gf.frustum.window
        left, right, bottom, top = cam.window(aspect)
        s = cam.aperture_unit
        np.testing.assert_allclose([left * s, right * s, bottom * s, top * s], np.array([window.min[0], window.max[0], window.min[1], window.max[1]]) * mpu)


def test_orthographic_window_in_metres(tmp_path):
    # 40 tenths of a centimetre = 4 cm across, offset 5 tenths = 5 mm; focal length 0 is fine for ortho
    stage = camera_stage(tmp_path, mpu=0.01, projection="orthographic", focalLength=0.0, horizontalAperture=40.0, verticalAperture=20.0, horizontalApertureOffset=5.0)
    cam = extract_scene(stage, camera_path="/Cam").camera
    assert cam.aperture_unit == pytest.approx(0.001)
    proj = cam.projection(2.0)
    # x_ndc = (x - 0.005) / 0.02 : the window spans [-0.015, 0.025] m
    np.testing.assert_allclose(proj[0, 0], 2 / 0.04)
    np.testing.assert_allclose((proj @ [0.025, 0.0, -1.0, 1.0])[0], 1.0)
    np.testing.assert_allclose((proj @ [-0.015, 0.0, -1.0, 1.0])[0], -1.0)


def test_exposure_scale(tmp_path):
    # 2^exposure * (time * iso / 100) / fStop^2 * responsivity, UsdGeom's definition: 2 * 1 / 4 * 0.5
    stage = camera_stage(tmp_path, exposure=1.0, exposure_iso=200.0, exposure_time=0.5, exposure_fStop=2.0, exposure_responsivity=0.5)
    assert extract_scene(stage, camera_path="/Cam").camera.exposure_scale == pytest.approx(0.25)
    assert default_camera(None).exposure_scale == 1.0


@pytest.mark.parametrize(
    "attrs, needle",
    [
        ({"horizontalAperture": 0.0}, "horizontalAperture and verticalAperture must be positive"),
        ({"verticalAperture": -24.0}, "horizontalAperture and verticalAperture must be positive"),
        ({"clippingRange": Gf.Vec2f(10.0, 10.0)}, "0 < near < far"),
        ({"clippingRange": Gf.Vec2f(0.0, 10.0)}, "0 < near < far"),
        ({"focalLength": 0.0}, "positive focalLength"),
        ({"exposure_fStop": 0.0}, "exposure scale of inf"),
    ],
)
def test_bad_cameras_name_the_prim(tmp_path, attrs, needle):
    stage = camera_stage(tmp_path, **attrs)
    with pytest.raises(PasskitError, match=f"^camera /Cam: .*{needle}"):
        extract_scene(stage, camera_path="/Cam")


def test_inactive_cameras_are_errors(tmp_path):
    stage = camera_stage(tmp_path)
    UsdGeom.Xform.Define(stage, "/Rig")
    UsdGeom.Camera.Define(stage, "/Rig/Cam")
    stage.GetPrimAtPath("/Rig").SetActive(False)
    with pytest.raises(PasskitError, match="^camera /Rig/Cam: it lies under the inactive prim /Rig$"):
        extract_scene(stage, camera_path="/Rig/Cam")
    stage.GetPrimAtPath("/Cam").SetActive(False)
    with pytest.raises(PasskitError, match=r"^camera /Cam: the prim is inactive"):
        extract_scene(stage, camera_path="/Cam")


def test_stage_cameras_skip_hidden_guide_and_inactive(tmp_path):
    stage = camera_stage(tmp_path)
    for name in ("Hidden", "Guide", "Off", "Render", "Plain"):
        UsdGeom.Camera.Define(stage, f"/Set/{name}")
    UsdGeom.Imageable(stage.GetPrimAtPath("/Set/Hidden")).CreateVisibilityAttr(UsdGeom.Tokens.invisible)
    UsdGeom.Imageable(stage.GetPrimAtPath("/Set/Guide")).CreatePurposeAttr(UsdGeom.Tokens.guide)
    UsdGeom.Imageable(stage.GetPrimAtPath("/Set/Render")).CreatePurposeAttr(UsdGeom.Tokens.render)
    stage.GetPrimAtPath("/Set/Off").SetActive(False)
    assert stage_cameras(stage, Usd.TimeCode.Default()) == ["/Cam", "/Set/Render", "/Set/Plain"]
    # an explicit choice may still name a hidden or guide camera, as usdrecord does
    assert extract_scene(stage, camera_path="/Set/Hidden").camera.path == "/Set/Hidden"
