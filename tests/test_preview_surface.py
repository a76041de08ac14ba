"""UsdPreviewSurface as Storm evaluates it (surface.model = preview): the numpy twin (passkit.preview) against
hand-derived values, and forward's (and lpp's) GPU renders of a sphere of known material under one light against
the twin per pixel, through an orthographic camera (one view direction) and the forward normals AOV."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, UsdLux, UsdShade
from scenes import tiny_profile

import passkit
from passkit import preview, surface_model
from passkit.core.output.image import read_image
from passkit.core.renderer import Session
from passkit.core.shader.variants import surface

# -- the twin against hand-derived values -------------------------------------------------------------


def test_fresnel_distribution_geometric_hand_cases():
    assert preview.fresnel(1.0) == 0.0 and preview.fresnel(0.0) == 1.0
    assert preview.fresnel(0.5) == pytest.approx(0.5**5)
    # roughness 0.5: alpha = 0.25, alpha^2 = 0.0625; at N.H = 1 the denominator is pi * alpha2^2
    assert preview.distribution(0.5, 1.0) == pytest.approx((0.0625 + 0.001) / (math.pi * 0.0625**2), rel=1e-6)
    # at N.H = 0 the denominator is pi: D = (alpha^2 + eps) / pi
    assert preview.distribution(0.5, 0.0) == pytest.approx((0.0625 + 0.001) / math.pi, rel=1e-6)
    # roughness 1: alpha^2 = 1, D = (1 + eps) / pi everywhere (uniform)
    assert preview.distribution(1.0, 0.3) == pytest.approx(1.001 / math.pi, rel=1e-6)
    # G: 1 at normal incidence; k = 0.125 for roughness 0.5, N.L = N.E = 0.5: (0.5 / (0.5 * 0.875 + 0.125))^2
    assert preview.geometric(0.5, 1.0, 1.0) == pytest.approx(1.0)
    assert preview.geometric(0.5, 0.5, 0.5) == pytest.approx((0.5 / 0.5625) ** 2)


def test_workflows_hand_cases():
    albedo, f0, f90 = preview.workflow(np.array([0.8, 0.4, 0.2]), metallic=0.0, ior=1.5)
    np.testing.assert_allclose(albedo, [0.8, 0.4, 0.2])
    np.testing.assert_allclose(f0, 0.04)  # ((1 - 1.5) / 2.5)^2
    np.testing.assert_allclose(f90, 1.0)
    albedo, f0, f90 = preview.workflow(np.array([0.8, 0.4, 0.2]), metallic=1.0)
    np.testing.assert_allclose(albedo, 0.0)
    np.testing.assert_allclose(f0, [0.8, 0.4, 0.2])  # a pure metal: F0 = F90 = its colour
    np.testing.assert_allclose(f90, [0.8, 0.4, 0.2])
    # half metal: spec = 1 + (base - 1) / 2, F0 = 0.04 spec + (spec - 0.04 spec) / 2
    albedo, f0, f90 = preview.workflow(np.array([0.6, 0.6, 0.6]), metallic=0.5)
    np.testing.assert_allclose(albedo, 0.3)
    np.testing.assert_allclose(f90, 0.8)
    np.testing.assert_allclose(f0, 0.04 * 0.8 + 0.5 * 0.96 * 0.8)
    albedo, f0, f90 = preview.workflow(np.array([0.5, 0.5, 0.5]), specular_color=(0.1, 0.2, 0.3), opacity=0.5)
    np.testing.assert_allclose(albedo, 0.25)  # premultiplied by the opacity, as Storm does
    np.testing.assert_allclose(f0, [0.1, 0.2, 0.3])
    np.testing.assert_allclose(f90, 1.0)
    assert preview.coat_f0(1.5) == pytest.approx(0.04)


def test_a_light_at_the_eye_on_a_facing_surface():
    """Normal incidence, light along the view: fresnel 0, G = 1, so diffuse = albedo / pi (1 - F0) and
    specular = F0 D(1) / (4 + 0.001)."""
    n = l = e = np.array([0.0, 0.0, 1.0])
    albedo, f0, f90 = np.array([0.5, 0.25, 0.1]), np.full(3, 0.04), np.ones(3)
    d, s = preview.light(albedo, f0, f90, 0.5, n, l, e)
    np.testing.assert_allclose(d, albedo / math.pi * 0.96, rtol=1e-6)
    np.testing.assert_allclose(s, 0.04 * (0.0635 / (math.pi * 0.0625**2)) / 4.001, rtol=1e-6)
    d, s = preview.light(albedo, f0, f90, 0.5, n, l, e, occlusion=0.25)
    np.testing.assert_allclose(d, albedo / math.pi * 0.96 * 0.25, rtol=1e-6)
    # a light behind the surface adds nothing
    d, s = preview.light(albedo, f0, f90, 0.5, n, -l, e)
    assert not d.any() and not s.any()


def test_grazing_light_fresnel_takes_diffuse_to_specular():
    """Light and eye 60 degrees either side of the normal: E.H = cos 60 = 0.5, fresnel 1/32, N.H = 1."""
    n = np.array([0.0, 0.0, 1.0])
    e = np.array([math.sin(math.pi / 3), 0.0, 0.5])
    l = np.array([-math.sin(math.pi / 3), 0.0, 0.5])
    f = 0.04 + 0.96 / 32
    d, s = preview.light(np.ones(3), np.full(3, 0.04), np.ones(3), 0.5, n, l, e)
    np.testing.assert_allclose(d, 0.5 / math.pi * (1 - f), rtol=1e-6)  # N.L = 0.5
    g = (0.5 / (0.5 * 0.875 + 0.125)) ** 2
    np.testing.assert_allclose(s, 0.5 * f * (0.0635 / (math.pi * 0.0625**2)) * g / (4 * 0.25 + 0.001), rtol=1e-6)


def test_clearcoat_adds_a_second_lobe():
    n = l = e = np.array([0.0, 0.0, 1.0])
    _, base = preview.light(np.zeros(3), np.zeros(3), np.ones(3), 0.5, n, l, e)
    _, coated = preview.light(np.zeros(3), np.zeros(3), np.ones(3), 0.5, n, l, e, coat=(1.0, 0.5, 0.04))
    np.testing.assert_allclose(coated - base, 0.04 * (0.0635 / (math.pi * 0.0625**2)) / 4.001, rtol=1e-6)


def test_ambient_hand_cases():
    """A constant environment of irradiance 1: diffuse albedo (1 - F0); Karis's fit at roughness 0 (floored at
    0.001: r = (0.999, 0.0425 - 0.0000275, 1.04 - 0.000572, -0.04 + 0.000022)), N.E = 1:
    A = r.z - 1.04 a, B = 1.04 a + r.w with a = 0.999 * 2^-9.28 + r.y."""
    n = e = np.array([0.0, 0.0, 1.0])
    d, s = preview.ambient(np.full(3, 0.5), np.full(3, 0.04), 0.0, n, e, np.ones(3), np.ones(3))
    np.testing.assert_allclose(d, 0.5 * 0.96)
    a = 0.999 * 2.0**-9.28 + (0.0425 - 0.0000275)
    np.testing.assert_allclose(s, 0.04 * (1.04 - 0.000572 - 1.04 * a) + (1.04 * a - 0.04 + 0.000022), rtol=1e-9)
    # the fit keeps F0 A + B within [0, 1] and near F0 at normal incidence for a smooth surface
    assert 0.03 < s[0] < 0.06


def test_blinn_phong_model_keeps_the_light_colour_convention():
    """surface.model = blinn-phong: a white surface facing a light of colour c shows c (no 1 / pi)."""
    s = {"diffuse": np.ones(3), "specular": np.zeros(3), "gloss": 16.0}
    n = np.array([0.0, 0.0, 1.0])
    d, sp = surface_model.light(surface_model.BLINN_PHONG, s, n, n, n)
    np.testing.assert_allclose(d, 1.0) and np.testing.assert_allclose(sp, 0.0)


# -- on the GPU ----------------------------------------------------------------------------------------

W = H = 64
LIGHT = np.array([0.4, 0.5, 0.77])  # toward the light, world space
LIGHT = LIGHT / np.linalg.norm(LIGHT)


def sphere_stage(path, *, dome: float = 0.0, **inputs) -> str:
    """A unit sphere at the origin under one DistantLight (intensity 2) seen along -Z by an orthographic camera."""
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    cam = UsdGeom.Camera.Define(stage, "/Cam")
    cam.CreateProjectionAttr(UsdGeom.Tokens.orthographic)
    cam.CreateHorizontalApertureAttr(24.0)
    cam.CreateVerticalApertureAttr(24.0)
    cam.CreateClippingRangeAttr(Gf.Vec2f(0.1, 20.0))
    cam.AddTranslateOp().Set(Gf.Vec3d(0, 0, 5))
    sphere = UsdGeom.Sphere.Define(stage, "/Ball")
    material = UsdShade.Material.Define(stage, "/Looks/M")
    shader = UsdShade.Shader.Define(stage, "/Looks/M/S")
    shader.CreateIdAttr("UsdPreviewSurface")
    for name, value in inputs.items():
        if name in ("diffuseColor", "specularColor", "emissiveColor"):
            shader.CreateInput(name, Sdf.ValueTypeNames.Color3f).Set(Gf.Vec3f(*value))
        elif name == "useSpecularWorkflow":
            shader.CreateInput(name, Sdf.ValueTypeNames.Int).Set(value)
        else:
            shader.CreateInput(name, Sdf.ValueTypeNames.Float).Set(value)
    material.CreateSurfaceOutput().ConnectToSource(shader.ConnectableAPI(), "surface")
    UsdShade.MaterialBindingAPI.Apply(sphere.GetPrim()).Bind(material)
    light = UsdLux.DistantLight.Define(stage, "/Sun")
    light.CreateIntensityAttr(2.0)
    light.CreateNormalizeAttr(True)  # intensity 2 as the light's colour scale (Storm weighs an unnormalized sun by its disc)
    rot = Gf.Matrix4d().SetLookAt(Gf.Vec3d(*LIGHT), Gf.Vec3d(0, 0, 0), Gf.Vec3d(0, 1, 0)).GetInverse()  # -Z toward the origin
    light.AddTransformOp().Set(rot)
    if dome:
        UsdLux.DomeLight.Define(stage, "/Sky").CreateIntensityAttr(dome)
    stage.GetRootLayer().Save()
    return str(path)


def render(tmp_path, stage, pipeline, aovs=()):
    out = tmp_path / f"{pipeline}.exr"
    passkit.render(stage, str(out), profile=str(tiny_profile(tmp_path, W, H)), pipeline=pipeline, camera="/Cam", aovs=list(aovs))
    px, spec = read_image(str(out))
    return px, list(spec.channelnames)


def twin_image(stage, normals, dome: float) -> np.ndarray:
    """The twin's radiance for per-pixel normals (H, W, 3), view along +Z, the stage's light and material."""
    session = Session(stage, "desktop", "forward", camera="/Cam")
    scene = session.scene_at(session.default_time())
    material = scene.meshes[0].parts[0].material
    (light,) = [x for x in scene.lights if x.kind == "distant"]
    s = surface(material)
    s = {k: (v[0] if isinstance(v, np.ndarray) and v.ndim and v.shape[0] == 1 else v) for k, v in s.items()}
    s["roughness"], s["occlusion"] = float(np.asarray(s["roughness"]).reshape(-1)[0]), float(np.asarray(s["occlusion"]).reshape(-1)[0])
    n = normals / np.maximum(np.linalg.norm(normals, axis=-1, keepdims=True), 1e-9)
    e = np.broadcast_to([0.0, 0.0, 1.0], n.shape)
    d, sp = surface_model.light(surface_model.PREVIEW, s, n, np.broadcast_to(light.direction, n.shape), e)
    out = (d + sp) * np.asarray(light.color) + s["emissive"]
    if dome:
        ambient = np.full(n.shape, dome)
        ad, asp = surface_model.ambient(surface_model.PREVIEW, s, n, e, ambient, ambient)
        out = out + ad + asp
    return out


@pytest.mark.gl
@pytest.mark.parametrize(
    "inputs, dome",
    [
        ({"diffuseColor": (0.8, 0.3, 0.1), "roughness": 0.4}, 0.0),
        ({"diffuseColor": (0.9, 0.6, 0.2), "metallic": 1.0, "roughness": 0.3}, 0.0),
        ({"diffuseColor": (0.2, 0.4, 0.8), "useSpecularWorkflow": 1, "specularColor": (0.3, 0.3, 0.1), "roughness": 0.6, "occlusion": 0.5}, 0.0),
        ({"diffuseColor": (0.5, 0.5, 0.5), "roughness": 0.7, "clearcoat": 1.0, "clearcoatRoughness": 0.3, "ior": 1.8}, 0.0),
        ({"diffuseColor": (0.6, 0.6, 0.3), "roughness": 0.5, "metallic": 0.3}, 0.4),
    ],
    ids=["dielectric", "metal", "specular-workflow-occluded", "clearcoat-ior", "dome"],
)
def test_forward_matches_the_twin_per_pixel(tmp_path, inputs, dome):
    stage = sphere_stage(tmp_path / "ball.usda", dome=dome, **inputs)
    px, names = render(tmp_path, stage, "forward", aovs=["normals"])
    rgb = px[..., :3]
    normals = px[..., [names.index(f"normals.{c}") for c in "RGB"]]
    on = np.linalg.norm(normals, axis=-1) > 0.5
    on &= normals[..., 2] > 0.2  # away from the silhouette, where the normals AOV blends
    assert on.sum() > 1500
    want = twin_image(stage, normals, dome)
    err = np.abs(rgb - want)[on]
    assert np.quantile(err / np.maximum(want[on], 0.02), 0.99) < 0.02, (err.max(), want[on].max())
    assert want[on].max() > 0.1  # lit: not an agreement of two black pictures
    # Storm's 1 / pi: the brightest diffuse stays below the light's intensity times the albedo over pi (+ specular)


@pytest.mark.gl
def test_lpp_matches_forward_under_a_light_at_the_eye(tmp_path):
    """The light pre-pass's fresnel is that of a light at the eye (F = F0): exact for a camera light."""
    stage = Usd.Stage.Open(sphere_stage(tmp_path / "ball.usda", diffuseColor=(0.7, 0.4, 0.2), roughness=0.35, metallic=0.2))
    stage.GetPrimAtPath("/Sun").GetAttribute("xformOp:transform").Set(Gf.Matrix4d(1.0))  # shining along -Z: from the eye
    stage.GetRootLayer().Save()
    path = stage.GetRootLayer().realPath
    fwd, _ = render(tmp_path, path, "forward")
    lpp, _ = render(tmp_path, path, "lpp")
    lit = fwd[..., :3].max(-1) > 0.02
    assert lit.sum() > 1500
    rel = np.abs(lpp[..., :3] - fwd[..., :3])[lit] / np.maximum(fwd[..., :3][lit], 0.02)
    assert np.quantile(rel, 0.99) < 0.01, rel.max()
