"""Rect, disk and cylinder lights and ShapingAPI spots: the emission twin by hand, both pipelines against closed forms.

Every scene is the 6 x 6 m plane of ``scenes.y_up_stage`` (diffuse albedo (0.6, 0.5, 0.4), no
specular) under one light at height ``H`` above the origin, rendered to a linear EXR. A plane
point at distance ``d`` from the light, ``h / d`` the cosine of its angle to the vertical, gets
``albedo * colour * shape * (h / d) * (1 - d / range)``: ``h / d`` is its N.L and ``shape`` the
light's angular factor, derived by hand in each test.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scenes import plane_points, tiny_profile, y_up_stage

import passkit
from passkit import lighting
from passkit.core.output.image import read_image
from passkit.core.renderer import Session
from passkit_forward import VECTORS_PER_SHAPED_LIGHT, light_arrays, lights_per_batch

ALBEDO = np.array([0.6, 0.5, 0.4])
H, RANGE = 1.0, 3.0
SIZE = (96, 64)
PIPELINES = ["forward", "lpp"]
DOWN, UP = "(-90, 0, 0)", "(90, 0, 0)"  # rotateXYZ taking the light's -Z to world -Y / +Y


def light_prim(kind: str, rotate: str = DOWN, body: str = "", schemas: str = "", scale=None) -> str:
    api = f' (prepend apiSchemas = ["{schemas}"])' if schemas else ""
    ops = ["xformOp:translate", "xformOp:rotateXYZ"] + (["xformOp:scale"] if scale else [])
    return (
        f'def {kind} "L"{api}\n{{\n{body}'
        f"    float passkit:range = {RANGE}\n"
        f"    double3 xformOp:translate = (0, {H}, 0)\n"
        f"    float3 xformOp:rotateXYZ = {rotate}\n"
        + (f"    float3 xformOp:scale = {scale}\n" if scale else "")
        + f"    uniform token[] xformOpOrder = {ops}\n}}\n".replace("'", '"')
    )


def render(tmp_path, pipeline: str, light: str, name: str = "out"):
    """(radiance (H, W, 3), plane point per pixel, on-plane mask, the extracted light).

    The emission is held against Lambert closed forms (a light of colour c on a white surface shows c):
    ``surface.model = blinn-phong``; UsdPreviewSurface's albedo / pi lies in tests/test_preview_surface.py."""
    folder = tmp_path / name
    folder.mkdir()
    stage = y_up_stage(folder, light)
    profile = tiny_profile(folder)
    out = folder / "out.exr"
    passkit.render(str(stage), str(out), pipeline=pipeline, profile=str(profile), camera="/Cam", overrides={"surface.model": "blinn-phong"})
    px, _ = read_image(str(out))
    session = Session(str(stage), str(profile), pipeline, camera="/Cam")
    scene = session.scene_at(session.default_time())
    p, mask = plane_points(scene, SIZE)
    return px[..., :3].astype(np.float64), p, mask, scene.lights[0]


def geometry(p):
    """Distance to the light at (0, H, 0), cosine to the vertical, and the unit direction light -> point."""
    to_point = p - np.array([0.0, H, 0.0])
    d = np.linalg.norm(to_point, axis=-1)
    return d, H / d, to_point / d[..., None]


def assert_matches(px, want, mask, floor=0.02):
    lit = mask & (want.max(-1) > floor)
    assert lit.sum() > 300
    rel = np.abs(px - want)[lit] / np.maximum(want[lit], floor)
    assert np.percentile(rel, 99) < 1e-2, np.percentile(rel, 99)
    return lit


# -- the numpy twin by hand ------------------------------------------------------------------


def direction(theta_deg: float, azimuth_deg: float = 0.0) -> np.ndarray:
    """Unit vector at ``theta`` from the light's -Z axis (light frame)."""
    t, a = math.radians(theta_deg), math.radians(azimuth_deg)
    return np.array([math.sin(t) * math.cos(a), math.sin(t) * math.sin(a), -math.cos(t)])


def test_emission_shape_hand_cases():
    shape = lighting.emission_shape
    none, cosine, sine = (lighting.LOBES[k] for k in ("none", "cosine", "sine"))
    no_cone = lighting.NO_CONE
    # cosine lobe: one-sided Lambertian emitter about -Z
    assert shape(direction(0), [cosine, 0, no_cone, no_cone]) == pytest.approx(1.0)
    assert shape(direction(60, 33), [cosine, 0, no_cone, no_cone]) == pytest.approx(0.5)
    assert shape(direction(120), [cosine, 0, no_cone, no_cone]) == 0.0
    # sine lobe: the sine of the angle to the local X axis (a cylinder's projected width)
    assert shape([1.0, 0.0, 0.0], [sine, 0, no_cone, no_cone]) == pytest.approx(0.0)
    assert shape([0.0, 0.6, -0.8], [sine, 0, no_cone, no_cone]) == pytest.approx(1.0)
    assert shape([math.cos(math.radians(30)), 0.5, 0.0], [sine, 0, no_cone, no_cone]) == pytest.approx(0.5)
    # a hard 30-degree cone
    hard = [none, 0, math.radians(30), lighting.cone_smooth_start(math.radians(30), 0.0)]
    assert shape(direction(29.9), hard) == 1.0 and shape(direction(30.1), hard) == 0.0
    # softness 0.5 of a 40-degree cone: smooth from 20 to 40 degrees; halfway (30) is 1 - smoothstep = 0.5
    soft = [none, 0, math.radians(40), lighting.cone_smooth_start(math.radians(40), 0.5)]
    assert soft[3] == pytest.approx(math.radians(20))
    assert shape(direction(19), soft) == 1.0 and shape(direction(30), soft) == pytest.approx(0.5)
    assert shape(direction(25), soft) == pytest.approx(1 - (0.25**2 * (3 - 2 * 0.25)))
    assert shape(direction(41), soft) == 0.0
    # focus |cos|^focus, both ways along the axis (no cone)
    assert shape(direction(60), [none, 2.0, no_cone, no_cone]) == pytest.approx(0.25)
    assert shape(direction(120), [none, 2.0, no_cone, no_cone]) == pytest.approx(0.25)
    assert shape(direction(180), [none, 0.0, no_cone, no_cone]) == 1.0


def test_quaternion_of_the_light_frame_rotates_world_into_light_space():
    c, s = math.cos(0.7), math.sin(0.7)
    frame = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]) @ np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]])  # a turn and a quarter turn
    q = lighting.quat_from_rotation(frame)
    assert np.linalg.norm(q) == pytest.approx(1.0)
    v = np.array([0.3, -0.5, 0.8])
    np.testing.assert_allclose(lighting.quat_rotate_inverse(q, frame @ v), v, atol=1e-12)
    np.testing.assert_allclose(lighting.quat_rotate_inverse(q, frame[:, 2]), [0, 0, 1], atol=1e-12)  # the light's Z axis


def test_shaped_lights_take_four_vectors_and_smaller_batches():
    assert lights_per_batch(64) == 22 and lights_per_batch(64, VECTORS_PER_SHAPED_LIGHT) == 11  # iphone4s: 64 - 20 reserved
    from passkit.model import Light

    spot = Light("/S", "point", np.ones(3, np.float32), position=np.zeros(3, np.float32), range=2.0, cone_angle=0.5, cone_softness=0.2)
    plain = Light("/P", "point", np.ones(3, np.float32), position=np.zeros(3, np.float32), range=2.0)
    assert spot.shaped and not plain.shaped
    assert len(light_arrays([spot, plain])) == 2
    a, b, c, d = light_arrays([spot, plain], shaped=True)
    np.testing.assert_allclose(c, [[0, 0, 0, 1], [0, 0, 0, 1]])  # identity frames
    np.testing.assert_allclose(d[0], [0, 0, 0.5, 0.4], rtol=1e-6)  # (lobe none, focus 0, cone, (1 - 0.2) * cone)
    np.testing.assert_allclose(d[1], [0, 0, lighting.NO_CONE, lighting.NO_CONE])


# -- both pipelines against closed forms -----------------------------------------------------------


@pytest.mark.gl
@pytest.mark.parametrize("pipeline", PIPELINES)
@pytest.mark.parametrize("kind, size_body, scale, area, default_area", [
    ("RectLight", "    float inputs:width = 0.5\n    float inputs:height = 0.4\n", None, 0.5 * 0.4, 1.0),
    ("DiskLight", "    float inputs:radius = 0.2\n", (1.5, 1.5, 1), math.pi * 0.2**2 * 1.5**2, math.pi / 4),
])
def test_rect_and_disk_lights_emit_a_one_sided_cosine_lobe(tmp_path, pipeline, kind, size_body, scale, area, default_area):
    light = light_prim(kind, DOWN, "    float inputs:intensity = 10\n" + size_body, scale=scale)
    px, p, mask, extracted = render(tmp_path, pipeline, light, "down")
    color = 10 * area / default_area  # L times the area, relative to the schema-default size's
    assert extracted.color[0] == pytest.approx(color, rel=1e-6)
    d, cos_t, _ = geometry(p)
    # the lobe cos(theta) times N.L = cos(theta) times the linear falloff
    want = ALBEDO * color * (cos_t**2 * np.clip(1 - d / RANGE, 0, 1))[..., None]
    lit = assert_matches(px, want, mask)
    # inputs:normalize divides by the surface area: off / on = the area
    px_norm, *_ = render(tmp_path, pipeline, light.replace("{\n", "{\n    bool inputs:normalize = 1\n", 1), "normalized")
    np.testing.assert_allclose(np.median(px[lit] / px_norm[lit]), area, rtol=2e-3)
    # facing up: one-sided, the plane below stays black
    px_up, *_ = render(tmp_path, pipeline, light.replace(DOWN, UP), "up")
    assert px[mask].max() > 0.5 and np.abs(px_up[mask]).max() < 1e-3


@pytest.mark.gl
@pytest.mark.parametrize("pipeline", PIPELINES)
@pytest.mark.parametrize("kind, body, scale, storm_area, half_space", [
    ("RectLight", "    float inputs:width = 0.5\n    float inputs:height = 0.4\n", (2, 1, 1), 0.5 * 0.4, True),  # Storm ignores the scale
    ("DiskLight", "    float inputs:radius = 0.2\n", None, math.pi * 0.2**2, True),
    ("SphereLight", "    float inputs:radius = 0.2\n", None, math.pi * 0.2**2, False),
    ("CylinderLight", "    float inputs:length = 1.2\n    float inputs:radius = 0.1\n", None, 1.2 * 0.1, False),
])
def test_storm_lights_fall_off_with_the_inverse_square(tmp_path, pipeline, kind, body, scale, storm_area, half_space):
    """Without passkit:range a light is Storm's: colour L * A, 1 / d^2 (metres on this metre stage), rect and disk
    into the half space below them with no lobe, sphere and cylinder every way."""
    light = light_prim(kind, DOWN, "    float inputs:intensity = 10\n" + body, scale=scale).replace(f"    float passkit:range = {RANGE}\n", "")
    px, p, mask, extracted = render(tmp_path, pipeline, light, "down")
    color = 10 * storm_area
    assert extracted.falloff == "inverse-square" and extracted.color[0] == pytest.approx(color, rel=1e-6)
    assert extracted.range == pytest.approx(math.sqrt(256 * color))
    d, cos_t, _ = geometry(p)
    want = ALBEDO * color * (cos_t / d**2)[..., None]  # N.L / d^2, no lobe
    assert_matches(px, want, mask)
    px_up, *_ = render(tmp_path, pipeline, light.replace(DOWN, UP), "up")
    if half_space:  # facing up: the plane is behind it, black
        assert np.abs(px_up[mask]).max() < 1e-3
    else:  # every way: turning it changes nothing
        np.testing.assert_allclose(px_up[mask], px[mask], atol=2e-3)


@pytest.mark.gl
@pytest.mark.parametrize("pipeline", PIPELINES)
def test_cylinder_light_emits_the_sine_of_the_angle_to_its_axis(tmp_path, pipeline):
    # turned 30 degrees about Y: its axis (local X) is (cos 30, 0, -sin 30); length 1.2 m, radius 0.1 m
    light = light_prim("CylinderLight", "(0, 30, 0)", "    float inputs:intensity = 8\n    float inputs:length = 1.2\n    float inputs:radius = 0.1\n")
    px, p, mask, extracted = render(tmp_path, pipeline, light)
    color = 8 * 2 * 0.1 * 1.2 / 1.0  # L times the projected area 2 r length, over the default's 2 * 0.5 * 1
    assert extracted.color[0] == pytest.approx(color, rel=1e-6)
    d, cos_t, e = geometry(p)
    axis = np.array([math.cos(math.radians(30)), 0.0, -math.sin(math.radians(30))])
    sine = np.sqrt(1 - (e @ axis) ** 2)
    want = ALBEDO * color * (sine * cos_t * np.clip(1 - d / RANGE, 0, 1))[..., None]
    lit = assert_matches(px, want, mask)
    assert sine[lit].min() < 0.6  # the lit area reaches well along the axis, where the lobe has faded


@pytest.mark.gl
@pytest.mark.parametrize("pipeline", PIPELINES)
@pytest.mark.parametrize("softness, focus", [(0.4, 0.0), (0.0, 3.0)])
def test_spot_light_cone_edge_softness_and_focus(tmp_path, pipeline, softness, focus):
    body = (
        "    bool treatAsPoint = 1\n    float inputs:intensity = 2\n"
        f"    float inputs:shaping:cone:angle = 35\n    float inputs:shaping:cone:softness = {softness}\n"
        f"    float inputs:shaping:focus = {focus}\n"
    )
    px, p, mask, extracted = render(tmp_path, pipeline, light_prim("SphereLight", DOWN, body, "ShapingAPI"))
    assert extracted.color[0] == pytest.approx(2.0)  # treatAsPoint: L, no area
    d, cos_t, _ = geometry(p)
    theta = np.degrees(np.arccos(cos_t))
    start = 35 * (1 - softness)
    t = np.clip((theta - start) / max(35 - start, 1e-6), 0, 1)
    cone = np.where(theta > 35, 0.0, 1 - t * t * (3 - 2 * t))
    want = ALBEDO * 2 * (cone * cos_t**focus * cos_t * np.clip(1 - d / RANGE, 0, 1))[..., None]
    away_from_edge = mask & (np.abs(theta - 35) > 1.0)  # a hard edge splits pixels; its neighbours are exact
    assert_matches(px, want, away_from_edge)
    outside = mask & (theta > 36)
    assert outside.sum() > 1000 and np.abs(px[outside]).max() < 1e-3
    assert (mask & (theta < 34)).sum() > 300


def rect_row(count: int) -> str:
    """``count`` small rect lights facing down in a row across the plane."""
    return "".join(
        light_prim("RectLight", DOWN, "    float inputs:intensity = 6\n    float inputs:width = 0.3\n    float inputs:height = 0.3\n").replace('"L"', f'"L{i}"').replace(
            f"(0, {H}, 0)", f"({-2.0 + 4.0 * i / (count - 1):.3f}, 0.7, 0)"
        )
        for i in range(count)
    )


@pytest.mark.gl
def test_more_shaped_lights_than_one_batch_add_up(tmp_path):
    """Forward's shaped batches (four vec4 a light) split and add up like the classic ones."""
    stage = y_up_stage(tmp_path, rect_row(6))
    small = tiny_profile(tmp_path, extra="[caps]\nmax_fragment_uniform_vectors = 36").rename(tmp_path / "small.toml")
    assert lights_per_batch(36, VECTORS_PER_SHAPED_LIGHT) == 4  # 6 lights: two draws
    images = []
    for profile in (tiny_profile(tmp_path), small):
        out = tmp_path / f"{profile.stem}.exr"
        passkit.render(str(stage), str(out), pipeline="forward", profile=str(profile), camera="/Cam", overrides={"surface.model": "blinn-phong"})
        images.append(read_image(str(out))[0][..., :3])
    assert images[0].max() > 0.2
    np.testing.assert_allclose(images[0], images[1], atol=2e-3)


@pytest.mark.gl
def test_shaped_light_volumes_on_the_per_draw_path(tmp_path):
    """Without instancing (iOS profiles) the shaped rows go to the volume shader as per-draw uniforms: same image."""
    stage = y_up_stage(tmp_path, rect_row(3) + light_prim("SphereLight", DOWN, "    bool treatAsPoint = 1\n    float inputs:shaping:cone:angle = 30\n", "ShapingAPI"))
    images = []
    for inherits in ("desktop", "iphone4s"):
        profile = tiny_profile(tmp_path, inherits=inherits)
        out = tmp_path / f"{inherits}.exr"
        result = passkit.render(str(stage), str(out), pipeline="lpp", profile=str(profile), camera="/Cam")
        assert result.graph.profile.caps["instancing"] == (inherits == "desktop")
        images.append(read_image(str(out))[0][..., :3])
    assert images[0].max() > 0.2
    np.testing.assert_allclose(images[0], images[1], atol=2e-3)
