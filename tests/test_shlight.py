"""passkit_shlight: SH basis, projection, dominant light, the stage modifier, SH ambient and light multipliers in both pipelines."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import scipy.special
from pxr import Usd
from scenes import sphere_light, tiny_profile, y_up_stage

import passkit
import passkit_shlight as shl
from passkit import lighting
from passkit import sh as core_sh
from passkit.core.output.image import read_image
from passkit.core.scene.extract import extract_scene
from passkit_lpp import encoding

ROOT = Path(__file__).resolve().parents[1]
DOME = ROOT / "tests" / "data" / "openusd_hdr_dome"
SETTINGS = {
    "shlight.enable": True,
    "shlight.mode": "both",
    "shlight.glossiness": 0.0,
    "shlight.turntable": 0.0,
    "shlight.subtract": False,
    "shlight.light_diffuse": False,
}


def _unit(rng, n):
    d = rng.normal(size=(n, 3))
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def _scipy_real_sh(l, m, d):
    theta, phi = np.arccos(np.clip(d[:, 2], -1, 1)), np.arctan2(d[:, 1], d[:, 0])
    if hasattr(scipy.special, "sph_harm_y"):
        y = scipy.special.sph_harm_y(l, abs(m), theta, phi)
    else:  # older scipy: sph_harm(m, l, azimuth, polar)
        y = scipy.special.sph_harm(abs(m), l, phi, theta)
    if m == 0:
        return y.real
    return math.sqrt(2.0) * (y.real if m > 0 else y.imag)


# -- the basis -----------------------------------------------------------------------------


def test_basis_matches_scipy_real_form_with_condon_shortley_phase():
    d = _unit(np.random.default_rng(1), 200)
    ours = shl.sh_basis(d)
    for l in range(3):
        for m in range(-l, l + 1):
            np.testing.assert_allclose(ours[:, l * l + l + m], _scipy_real_sh(l, m, d), atol=1e-12)
    # Sloan's / Google's constants and signs
    np.testing.assert_allclose(shl.sh_basis([1.0, 0.0, 0.0])[3], -0.4886025119, atol=1e-9)
    np.testing.assert_allclose(shl.sh_basis([0.0, 0.0, 1.0])[[0, 2, 6]], [0.2820947918, 0.4886025119, 0.6307831305], atol=1e-9)


def test_basis_is_orthonormal_by_texel_quadrature():
    dirs, solid = shl.latlong_directions(256, 512)
    assert solid.sum() * 512 == pytest.approx(4 * math.pi, rel=1e-12)  # exact solid angles
    b = shl.sh_basis(dirs.reshape(-1, 3))
    w = np.repeat(solid, 512)
    gram = (b * w[:, None]).T @ b
    np.testing.assert_allclose(gram, np.eye(9), atol=1e-4)


def test_latlong_orientation_is_openexr():
    """Image centre looks down +Z, a quarter from the left +X, top row +Y (UsdLux DomeLight)."""
    dirs, _ = shl.latlong_directions(64, 128)
    assert dirs[32, 64] @ [0, 0, 1] > 0.99
    assert dirs[32, 32] @ [1, 0, 0] > 0.99
    assert dirs[0, 10] @ [0, 1, 0] > 0.99


# -- dominant light ------------------------------------------------------------------------


def test_normalisation_factor_is_16pi_over_17():
    assert shl.NORMALISATION == pytest.approx(16 * math.pi / 17)
    d = np.array([0.2, -0.5, 0.8]) / np.linalg.norm([0.2, -0.5, 0.8])
    color = np.array([1.5, 0.7, 0.2])
    # the normalised light shows its colour on a white Lambertian surface facing it (clamped cosine up to band 2)
    np.testing.assert_allclose(core_sh.irradiance(shl.project_directional(d, color), d), color, rtol=1e-12)


def test_directional_light_is_recovered():
    rng = np.random.default_rng(7)
    for d in _unit(rng, 20):
        color = rng.uniform(0.1, 3.0, 3)
        light = shl.dominant_light(shl.project_directional(d, color))
        assert light.valid
        assert np.abs(light.direction - d).max() < 1e-6
        np.testing.assert_allclose(light.color, color, rtol=1e-4)


def test_light_plus_constant_ambient_recovers_the_direction():
    d = np.array([-0.3, 0.6, 0.74]) / np.linalg.norm([-0.3, 0.6, 0.74])
    env = shl.project_directional(d, (2.0, 1.8, 1.5)) + shl.project_constant((0.4, 0.5, 0.7))
    light = shl.dominant_light(env)
    assert light.valid and np.abs(light.direction - d).max() < 1e-6


def test_zero_environment_gives_no_light_and_no_nan():
    for env in (np.zeros((9, 3)), shl.project_constant((1.0, 0.5, 0.2))):
        light = shl.dominant_light(env)
        assert not light.valid
        assert np.all(np.isfinite(light.direction)) and np.all(np.isfinite(light.color))


def test_channel_without_band_one_energy_is_skipped():
    d = np.array([0.0, 0.6, 0.8])
    env = shl.project_directional(d, (0.0, 1.0, 0.0))  # only green has l = 1 energy
    env[:, 0] = shl.project_constant((0.5, 0, 0))[:, 0]
    light = shl.dominant_light(env)
    assert light.valid and np.abs(light.direction - d).max() < 1e-9


def test_bright_texel_region_recovers_its_direction():
    h, w = 64, 128
    dirs, _ = shl.latlong_directions(h, w)
    texel = math.pi / h  # angular size of a texel
    for i, j in [(10, 20), (32, 64), (40, 100), (5, 3)]:
        img = np.full((h, w, 3), 0.05, np.float32)
        img[i : i + 2, j : j + 2] = 500.0
        want = dirs[i : i + 2, j : j + 2].reshape(-1, 3).mean(axis=0)
        want /= np.linalg.norm(want)
        light = shl.dominant_light(shl.project_latlong(img))
        assert light.valid
        assert math.acos(min(1.0, float(light.direction @ want))) < texel


def test_rotate_is_exact_for_bands_0_to_2():
    rng = np.random.default_rng(3)
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    q *= np.sign(np.linalg.det(q))
    d = _unit(rng, 1)[0]
    env = shl.project_directional(d, (1.0, 2.0, 3.0)) + shl.project_constant((0.1, 0.2, 0.3))
    want = shl.project_directional(q @ d, (1.0, 2.0, 3.0)) + shl.project_constant((0.1, 0.2, 0.3))
    np.testing.assert_allclose(shl.rotate(env, q), want, atol=1e-10)


# -- SH ambient packing (shaders' twin) ------------------------------------------------------


def test_packed_irradiance_matches_the_convolution():
    rng = np.random.default_rng(5)
    env = rng.normal(size=(9, 3))
    n = _unit(rng, 100)
    np.testing.assert_allclose(core_sh.eval_packed(core_sh.pack_irradiance(env), n), core_sh.irradiance(env, n), atol=1e-5)
    # a constant environment of radiance c shows c; the DomeLight-constant path is exact
    c = np.array([0.3, 0.2, 0.1])
    np.testing.assert_allclose(core_sh.irradiance(shl.project_constant(c), n), np.broadcast_to(c, n.shape), rtol=1e-12)
    np.testing.assert_array_equal(core_sh.eval_packed(core_sh.pack_irradiance(None, c), n), np.broadcast_to(c.astype(np.float32), n.shape))


def test_light_entries_encode_the_usdlux_multipliers():
    c = np.array([1.0, 0.5, 0.25])
    assert [(e[1], e[2]) for e in lighting.light_entries(c, 1, 1)] == [(True, True)]
    assert [(e[1], e[2]) for e in lighting.light_entries(c, 0, 1)] == [(False, True)]
    assert lighting.light_entries(c, 0, 0) == []
    entries = lighting.light_entries(c, 0.5, 2.0)
    decoded = [lighting.decode_entry(*lighting.encode_entry(col, 1.5, dd, ss)) for col, dd, ss in entries]
    diffuse = sum(col * wd for col, _, wd, _ in decoded)
    specular = sum(col * ws for col, _, _, ws in decoded)
    np.testing.assert_allclose(diffuse, 0.5 * c)
    np.testing.assert_allclose(specular, 2.0 * c)
    assert all(e == pytest.approx(1.5) for _, e, _, _ in decoded)
    # the light buffer: RGB * diffuse, A * specular; a specular-only light takes its own chroma
    lb = encoding.accumulate(0.5, 0.25, 1.0, c, diffuse=0.0, specular=1.0)
    assert np.all(lb[:3] == 0) and lb[3] > 0

    class L:
        kind, diffuse, specular, color = "distant", 0.0, 1.0, c

    out = encoding.resolve(lb, albedo=[0.5] * 3, specular=[1.0] * 3, spec_chroma=encoding.specular_chroma([L]))
    np.testing.assert_allclose(out, 0.25 * c)


# -- the modifier on the real stage ----------------------------------------------------------


def _modified(path, time=Usd.TimeCode.Default(), **settings):
    stage = Usd.Stage.Open(str(path))
    mod = shl.SHLightModifier()
    s = {**SETTINGS, **settings}
    assert mod.applies(stage, s)
    with Usd.EditContext(stage, stage.GetSessionLayer()):
        mod.modify(stage, time, s)
    assert not stage.GetRootLayer().dirty
    return stage


def test_stinson_beach_light_points_at_the_bright_region():
    stage = _modified(DOME / "test.usda")
    scene = extract_scene(stage)
    light = next(light for light in scene.lights if light.path == shl.LIGHT)
    assert light.kind == "distant" and light.diffuse == 0.0 and light.specular == 1.0
    # the map's brightest texel (the sun), in passkit world space (the dome is rotated to Z-up, then Y-up)
    import OpenImageIO as oiio

    px = oiio.ImageBuf(str(DOME / "StinsonBeach.hdr")).get_pixels(oiio.FLOAT)
    i, j = np.unravel_index(np.argmax(px @ [0.2126, 0.7152, 0.0722]), px.shape[:2])
    dirs, _ = shl.latlong_directions(*px.shape[:2])
    frame = shl.dome_frame(stage.GetPrimAtPath("/lights/DomeLight"), Usd.TimeCode.Default())
    np.testing.assert_allclose(frame, np.eye(3), atol=1e-9)  # rotateX 90 on a Z-up stage = the Y-up map
    sun = frame @ dirs[i, j]
    assert math.degrees(math.acos(float(light.direction @ sun))) < 10.0
    # documented in docs/sh.md: about 45 degrees up, 47 degrees from +Z toward +X
    np.testing.assert_allclose(light.direction, [0.516, 0.706, 0.486], atol=0.02)
    assert scene.sh is not None and scene.sh.shape == (9, 3)
    assert np.all(light.color > 0) and np.all(np.isfinite(light.color))


def test_modes_subtract_glossiness_and_no_dome():
    stage = _modified(DOME / "test.usda", **{"shlight.mode": "diffuse", "shlight.glossiness": 64.0})
    scene = extract_scene(stage)
    assert not any(light.path == shl.LIGHT for light in scene.lights)
    assert np.abs(scene.sh).max() > 0.1
    assert scene.glossiness_override == 64.0
    assert all(p.material.glossiness == 64.0 for m in scene.meshes for p in m.parts)
    stage = _modified(DOME / "test.usda", **{"shlight.mode": "specular"})
    scene = extract_scene(stage)
    assert np.all(scene.sh == 0) and any(light.path == shl.LIGHT for light in scene.lights)
    full = extract_scene(_modified(DOME / "test.usda")).sh
    sub = extract_scene(_modified(DOME / "test.usda", **{"shlight.subtract": True, "shlight.light_diffuse": True}))
    light = next(light for light in sub.lights if light.path == shl.LIGHT)
    assert light.diffuse == 1.0
    np.testing.assert_allclose(sub.sh, full - shl.project_directional(light.direction, light.color), atol=2e-5)
    empty = Usd.Stage.CreateInMemory()
    assert not shl.SHLightModifier().applies(empty, SETTINGS)


def test_turntable_rotates_the_model_about_up(tmp_path):
    stage = _modified(DOME / "test.usda", Usd.TimeCode(3), **{"shlight.turntable": 10.0})
    scene = extract_scene(stage, Usd.TimeCode(3))
    mesh = scene.meshes[0]
    # Z-up stage: world +Y is up; the pyramid's base corner (0.05, -0.05, 0) turned 30 degrees about up
    world = mesh.world[:3, :3] @ np.array([0.05, -0.05, 0.0]) + mesh.world[:3, 3]
    a = math.radians(30.0)
    stage_p = np.array([0.05 * math.cos(a) + 0.05 * math.sin(a), 0.05 * math.sin(a) - 0.05 * math.cos(a), 0.0])
    want = np.array([stage_p[0], stage_p[2], -stage_p[1]]) * 0.01  # Z-up -> Y-up, centimetres
    np.testing.assert_allclose(world, want, atol=1e-9)
    # the dome and its light do not turn
    assert not stage.GetPrimAtPath("/lights").HasAttribute(shl.TURNTABLE_OP)


def test_pole_axis_and_authored_coefficients(tmp_path):
    up = shl.project_directional([0.0, 1.0, 0.0], (1.0, 1.0, 1.0))  # a light along the dome's +Y pole
    coeffs = "[" + ", ".join(f"({a:.9g}, {b:.9g}, {c:.9g})" for a, b, c in up) + "]"
    for schema, extra, want in [
        ("DomeLight_1", "", [0, 1, 0]),  # poleAxis "scene" on a Z-up stage: the pole is up
        ("DomeLight", "", [0, 0, -1]),  # a DomeLight without OrientToStageUpAxis: stage +Y is world -Z
        ("DomeLight_1", 'uniform token poleAxis = "Y"', [0, 0, -1]),
    ]:
        path = tmp_path / f"{schema}_{len(extra)}.usda"
        path.write_text(f'#usda 1.0\n(\n upAxis = "Z"\n)\ndef {schema} "Dome"\n{{\n {extra}\n float3[] passkit:sh:coefficients = {coeffs}\n}}\n')
        light = shl.dominant_light(shl.environment_sh(Usd.Stage.Open(str(path))))
        assert light.valid and np.abs(light.direction - want).max() < 1e-6, schema


# -- rendering -------------------------------------------------------------------------------


def _render(tmp_path, stage, pipeline, name, **overrides):
    out = tmp_path / f"{name}.exr"
    profile = tiny_profile(tmp_path, 96, 64)
    overrides = {"shlight.dome.visible": False, **overrides}  # the lighting alone: no sky behind (tests/test_dome.py)
    passkit.render(str(stage), str(out), pipeline=pipeline, profile=str(profile), overrides=overrides, **({"camera": "/Cam"} if "plane" in str(stage) else {}))
    return read_image(str(out))[0][..., :3]


@pytest.mark.gl
@pytest.mark.parametrize("pipeline", ["forward", "lpp"])
def test_hdr_dome_renders_in_all_three_modes(tmp_path, pipeline):
    stage = DOME / "test.usda"
    both = _render(tmp_path, stage, pipeline, "both", **{"shlight.mode": "both"})
    diffuse = _render(tmp_path, stage, pipeline, "diffuse", **{"shlight.mode": "diffuse"})
    specular = _render(tmp_path, stage, pipeline, "specular", **{"shlight.mode": "specular"})
    assert np.all(np.isfinite(both)) and diffuse.max() > 0.05 and specular.max() > 1e-3
    assert specular.sum() < diffuse.sum()
    # both = SH ambient + dominant-light specular
    np.testing.assert_allclose(both, diffuse + specular, atol=5e-3)


@pytest.mark.gl
@pytest.mark.parametrize("pipeline", ["forward", "lpp"])
def test_sh_ambient_on_a_plane_matches_the_convolution(tmp_path, pipeline):
    rng = np.random.default_rng(11)
    env = shl.project_constant((0.3, 0.35, 0.4)) + 0.1 * rng.normal(size=(9, 3))
    coeffs = "[" + ", ".join(f"({a:.9g}, {b:.9g}, {c:.9g})" for a, b, c in env) + "]"
    dome = f'def DomeLight "Sky"\n{{\n    float3[] passkit:sh:coefficients = {coeffs}\n}}\n'
    # the Blinn-Phong model's ambient is the diffuse alone (UsdPreviewSurface adds the split-sum specular: test_preview_surface)
    px = _render(tmp_path, y_up_stage(tmp_path, dome), pipeline, "plane", **{"surface.model": "blinn-phong"})
    want = np.array([0.6, 0.5, 0.4]) * core_sh.irradiance(env, [0.0, 1.0, 0.0])
    centre = px[28:36, 40:56].reshape(-1, 3)
    np.testing.assert_allclose(centre, np.broadcast_to(want, centre.shape), rtol=5e-3)


@pytest.mark.gl
@pytest.mark.parametrize("pipeline", ["forward", "lpp"])
def test_usdlux_diffuse_and_specular_multipliers(tmp_path, pipeline):
    def stage_with(d, s, name):
        folder = tmp_path / name
        folder.mkdir()
        sun = (
            'def DistantLight "Sun"\n{\n    bool inputs:normalize = 1\n    float inputs:intensity = 0.8\n'
            f"    float inputs:diffuse = {d}\n    float inputs:specular = {s}\n"
            '    float3 xformOp:rotateXYZ = (-60, 20, 0)\n    uniform token[] xformOpOrder = ["xformOp:rotateXYZ"]\n}\n'
        )
        point = sphere_light("P", (0.3, 0.8, 0.2), rng=3.0).replace("{\n", f"{{\n    float inputs:diffuse = {d}\n    float inputs:specular = {s}\n", 1)
        return y_up_stage(folder, sun + point, specular=(0.5, 0.5, 0.5))

    full = _render(tmp_path, stage_with(1, 1, "full"), pipeline, "full")
    diff = _render(tmp_path, stage_with(1, 0, "diff"), pipeline, "diff")
    spec = _render(tmp_path, stage_with(0, 1, "spec"), pipeline, "spec")
    half = _render(tmp_path, stage_with(0.5, 2, "half"), pipeline, "half")
    assert spec.max() > 0.01 and diff.max() > 0.05  # UsdPreviewSurface: albedo / pi
    np.testing.assert_allclose(full, diff + spec, rtol=2e-2, atol=1e-2)  # lpp: the specular takes the pixel's diffuse chroma
    np.testing.assert_allclose(half, 0.5 * diff + 2 * spec, rtol=2e-2, atol=2e-2)


@pytest.mark.slow
@pytest.mark.parametrize("pipeline", ["forward", "lpp"])
@pytest.mark.parametrize("profile", ["iphone4s", "desktop"])
def test_sh_demo_checks(pipeline, profile):
    """The demo stage is clean: no validator or schema warning, every program compiles in the profile's dialect."""
    proc = subprocess.run(
        [sys.executable, "-m", "passkit", "check", str(ROOT / "stages" / "sh_demo.usda"), "--pipeline", pipeline, "--profile", profile],
        capture_output=True, text=True,
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ""
    dialect = {"iphone4s": "glsl_es_100", "desktop": "glsl_330"}[profile]
    assert proc.stdout.startswith(f"ok: pipeline '{pipeline}' under profile '{profile}' ({dialect}): "), proc.stdout


def test_modifier_works_only_when_its_environment_changes(monkeypatch):
    """A static DomeLight is projected and authored at the first frame only; an edit to the dome, a
    change of settings or a cleared session layer make the next frame author again."""
    from pxr import UsdLux

    from passkit.core.scene.modifiers import apply_modifiers
    from passkit.core.renderer import Session

    session = Session(str(ROOT / "stages" / "sh_demo.usda"), "desktop", "forward")
    mod = session.registry.modifiers["shlight"]
    runs = []
    real = type(mod)._environment
    monkeypatch.setattr(type(mod), "_environment", lambda self, *a: (runs.append(a[1]), real(self, *a))[1])
    stage = session.stage
    from passkit.core.config.settings import resolve_settings

    def settings_with(**values):
        return resolve_settings(session.registry.declared_settings(), [("test", {k.replace("_", ".", 1): v for k, v in values.items()})])

    still = settings_with(shlight_turntable=0.0)

    def frame(t, settings=still):
        apply_modifiers(stage, [mod], Usd.TimeCode(t), settings)

    frame(1)
    frame(2)
    frame(3)
    assert len(runs) == 1
    env = stage.GetPrimAtPath(shl.ENVIRONMENT).GetAttribute("passkit:sh:ambient").Get()
    dome = next(p for p in stage.Traverse() if p.IsA(UsdLux.DomeLight) or p.IsA(getattr(UsdLux, "DomeLight_1", UsdLux.DomeLight)))
    UsdLux.LightAPI(dome).GetIntensityAttr().Set(UsdLux.LightAPI(dome).GetIntensityAttr().Get() * 2)
    frame(4)
    assert len(runs) == 2
    brighter = stage.GetPrimAtPath(shl.ENVIRONMENT).GetAttribute("passkit:sh:ambient").Get()
    assert np.allclose(np.array(brighter)[0], 2 * np.array(env)[0], rtol=1e-5)
    stage.GetSessionLayer().Clear()
    frame(5)
    assert len(runs) == 3 and stage.GetPrimAtPath(shl.ENVIRONMENT)
    frame(6, settings_with(shlight_mode="diffuse"))
    assert len(runs) == 4
    frame(7, settings_with(shlight_mode="diffuse", shlight_turntable=15.0))  # the model turns, the environment stays
    frame(8, settings_with(shlight_mode="diffuse", shlight_turntable=15.0))
    assert len(runs) == 4


def test_projection_cache_is_bounded_and_least_recently_used():
    cache = shl.ProjectionCache(entries=2)
    made = []

    def make(tag):
        return lambda: made.append(tag) or np.full(1, tag)

    assert cache.get(("a",), make(1))[0] == 1 and cache.get(("b",), make(2))[0] == 2
    assert cache.get(("a",), make(9))[0] == 1  # kept: not made again, and now the most recent
    cache.get(("c",), make(3))  # evicts b, the least recently used
    assert len(cache) == 2 and made == [1, 2, 3]
    assert cache.get(("b",), make(4))[0] == 4 and made == [1, 2, 3, 4]
    assert cache.get(("x",), lambda: None) is None and len(cache) == 2  # nothing cached for a failure
