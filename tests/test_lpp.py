"""The light pre-pass: numpy twins vs hand-derived values and GPU read-backs, lpp vs forward, modes agree."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, UsdLux
from scenes import make_orthographic, plane_points, sphere_light, tiny_profile, y_up_stage

import passkit
from passkit import depth as depth_twin
from passkit import lighting
from passkit.core.output.image import read_image
from passkit.core.renderer import Session
from passkit.errors import CapabilityError
from passkit_lpp import encoding
from passkit_lpp.volume import light_volume

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "stages"))
import make_stages  # noqa: E402


# -- numpy twins against hand-derived values ----------------------------------------------------


def test_normal_encoding_hand_cases():
    # facing the camera (+Z in GL view space): direction undefined, stored as (1, 0) * 1
    np.testing.assert_allclose(encoding.encode_normal([0, 0, 1]), [1.0, 0.5])
    # perpendicular to the view: |enc| = sqrt(1/2)
    np.testing.assert_allclose(encoding.encode_normal([1, 0, 0]), [0.5 + 0.5 * math.sqrt(0.5), 0.5])
    np.testing.assert_allclose(encoding.encode_normal([0, -1, 0]), [0.5, 0.5 - 0.5 * math.sqrt(0.5)])
    np.testing.assert_allclose(encoding.decode_normal([1.0, 0.5]), [0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(encoding.decode_normal([0.5, 0.5 - 0.5 * math.sqrt(0.5)]), [0, -1, 0], atol=1e-12)


def test_normal_encoding_round_trips():
    rng = np.random.default_rng(1)
    n = rng.normal(size=(10000, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    n = n[n[:, 2] > -0.99]  # the encoding's one singularity is facing straight away
    np.testing.assert_allclose(encoding.decode_normal(encoding.encode_normal(n)), n, atol=1e-9)


def test_gloss_and_falloff_hand_cases():
    assert encoding.encode_gloss(1.0) == 0.0 and encoding.encode_gloss(2048.0) == 1.0
    np.testing.assert_allclose(encoding.decode_gloss(encoding.encode_gloss([3.0, 30.0, 700.0])), [3.0, 30.0, 700.0])
    assert lighting.falloff_linear(1.0, 4.0) == 0.75 and lighting.falloff_linear(5.0, 4.0) == 0.0
    assert lighting.falloff_linear(2.0, 4.0, 2.0) == 0.25
    assert lighting.falloff_inverse_quadratic(1.0, 1.0) == pytest.approx(1 / 3)
    # 1 / (1 + d + d^2) = 1/256  <=>  d^2 + d - 255 = 0
    assert lighting.inverse_quadratic_radius(1.0, 1 / 256) == pytest.approx((-1 + math.sqrt(1021)) / 2)


def test_accumulate_and_resolve_hand_cases():
    # one light of colour (2, 1, 0.5) at N.L = 0.5, spec 0.25, att 0.8
    c = np.array([2.0, 1.0, 0.5])
    lb = encoding.accumulate(0.5, 0.25, 0.8, c)
    np.testing.assert_allclose(lb, [0.8, 0.4, 0.2, 0.2 * float(c @ encoding.LUMINANCE)])
    # resolve of one light is exact: albedo * N.L att c + specular * spec att c
    out = encoding.resolve(lb, albedo=[0.5, 0.5, 0.5], specular=[1.0, 1.0, 1.0])
    np.testing.assert_allclose(out, 0.5 * np.array([0.8, 0.4, 0.2]) + 0.2 * c)


def test_light_volume_encloses_the_unit_sphere():
    pos, tri = light_volume()
    assert tri.shape == (80, 3)
    normals = np.cross(pos[tri[:, 1]] - pos[tri[:, 0]], pos[tri[:, 2]] - pos[tri[:, 0]])
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    plane_distance = np.sum(normals * pos[tri[:, 0]], axis=1)
    assert plane_distance.min() == pytest.approx(1.0)  # every face outside the unit sphere, outward winding


@pytest.mark.parametrize("kind", ["perspective", "orthographic"])
def test_position_from_depth_twin(kind):
    from passkit.model import frustum_matrix, ortho_matrix

    make = frustum_matrix if kind == "perspective" else ortho_matrix
    proj = make(-0.12, 0.1, -0.07, 0.08, 0.1, 50.0)  # off-centre on purpose
    p = np.array([[0.3, -0.2, -2.0], [-1.0, 0.5, -7.5]])
    clip = np.c_[p, np.ones(2)] @ proj.T
    ndc = clip[:, :3] / clip[:, 3:]
    d = ndc[:, 2] * 0.5 + 0.5
    np.testing.assert_allclose(depth_twin.linear_depth(d, proj), [2.0, 7.5])
    np.testing.assert_allclose(depth_twin.view_position(ndc[:, :2], [2.0, 7.5], proj), p)
    eye = depth_twin.view_eye(proj)
    toward = lighting.toward_eye(eye, p)
    if kind == "perspective":  # toward the origin
        np.testing.assert_allclose(eye, [0, 0, 0, 1])
        np.testing.assert_allclose(toward, -p / np.linalg.norm(p, axis=1, keepdims=True))
    else:  # parallel rays: +Z everywhere
        np.testing.assert_allclose(eye, [0, 0, 1, 0])
        np.testing.assert_allclose(toward, [[0, 0, 1], [0, 0, 1]])


def test_orthographic_position_hand_case():
    """glOrtho over x in [-1, 3], y in [-1, 1], depth [1, 5]: a point at ndc (0.5, -0.5), d = 0.75."""
    from passkit.model import ortho_matrix

    proj = ortho_matrix(-1.0, 3.0, -1.0, 1.0, 1.0, 5.0)
    # z_ndc = 0.5 -> depth 1 + (0.5 + 1) / 2 * 4 = 4; x = 1 + 0.5 * 2 = 2; y = -0.5
    assert depth_twin.linear_depth(0.75, proj) == pytest.approx(4.0)
    np.testing.assert_allclose(depth_twin.view_position([0.5, -0.5], 4.0, proj), [2.0, -0.5, -4.0])
    depth_u, ray_u = depth_twin.projection_uniforms(proj)
    np.testing.assert_allclose(depth_u, [-0.5, -1.5, 0.0, 1.0])
    np.testing.assert_allclose(ray_u, [2.0, 1.0, 0.5, 0.0])  # x = (x_ndc + 0.5) * 2


def test_projection_uniforms_refuse_other_matrices():
    from passkit.model import frustum_matrix

    skewed = frustum_matrix(-1.0, 1.0, -1.0, 1.0, 0.1, 10.0)
    skewed[0, 3] = 0.2  # a perspective matrix with a translation: neither kind
    with pytest.raises(ValueError, match="not a glFrustum or glOrtho"):
        depth_twin.projection_uniforms(skewed)


# -- GPU read-backs against the twins ---------------------------------------------------------------


def plane_session(tmp_path, layout: str, falloff: str = "linear", specular=(0.0, 0.0, 0.0), orthographic: bool = False, exponent: float = 1.5, model: str = "blinn-phong"):
    light = sphere_light("L", (0.4, 1.0, -0.3), intensity=2.0, rng=3.0, exponent=exponent)
    stage = y_up_stage(tmp_path, light, specular)
    if orthographic:  # a 3.6 x 2.4 m window (apertures 36 x 24 tenths of a metre)
        make_orthographic(stage)
    profile = tiny_profile(tmp_path)
    overrides = {"lpp.gbuffer.layout": layout, "lpp.falloff": falloff, "surface.model": model}
    session = Session(str(stage), str(profile), "lpp", "/Cam", overrides)
    graph = session.compile(["gbuffer", "depth", "light_buffer"] + (["depth_copy"] if layout == "depth" else []))
    session.prepare(graph)
    scene = session.scene_at(session.default_time())
    session.draw(graph, scene)
    return session, scene


def plane_geometry(scene, size):
    """Per-pixel world position on the plane, mask, and the camera matrices."""
    p, mask = plane_points(scene, size)
    return p, mask, scene.camera.view, scene.camera.projection(size[0] / size[1])


@pytest.mark.gl
@pytest.mark.parametrize("model", ["preview", "blinn-phong"])
@pytest.mark.parametrize("orthographic", [False, True], ids=["perspective", "orthographic"])
@pytest.mark.parametrize("layout", ["depth", "packed"])
def test_gbuffer_read_back_matches_twins(tmp_path, layout, orthographic, model):
    session, scene = plane_session(tmp_path, layout, orthographic=orthographic, model=model)
    assert scene.camera.orthographic == orthographic
    g = session.read("gbuffer")
    p, mask, view, proj = plane_geometry(scene, (96, 64))
    n_view = view[:3, :3] @ [0.0, 1.0, 0.0]
    depth = -(np.c_[p.reshape(-1, 3), np.ones(p.size // 3)] @ view.T)[:, 2].reshape(p.shape[:2])
    if layout == "packed":
        n = encoding.decode_normal(g[..., 1:3])
        np.testing.assert_allclose(g[..., 0][mask], depth[mask], rtol=2e-3)
    else:
        n = g[..., :3]
        d = session.read("depth")[..., 0]
        np.testing.assert_allclose(depth_twin.linear_depth(d, proj)[mask], depth[mask], rtol=1e-4)
    np.testing.assert_allclose(n[mask], np.broadcast_to(n_view, n[mask].shape), atol=2e-3)
    material = scene.meshes[0].parts[0].material
    lobe = material.roughness if model == "preview" else material.glossiness
    np.testing.assert_allclose(encoding.decode_gloss(g[..., 3][mask], model), lobe, rtol=2e-3)


@pytest.mark.gl
def test_depth_copy_matches_its_twin_and_round_trips(tmp_path):
    """lpp.depth_copy holds the depth buffer to 24 bits (the lights read it instead of the attached depth)."""
    from passkit.packing import unpack_unit3

    session, _ = plane_session(tmp_path, "depth")
    d = session.read("depth")[..., 0]
    copy = session.read("depth_copy")
    covered = d < 1.0
    assert 0 < covered.sum() < covered.size  # plane and background
    twin = encoding.copy_depth(d)
    # bytes may differ where float32's fract(d * 255^k) rounds across a carry; the values they encode agree
    np.testing.assert_array_equal(copy[..., 3], twin[..., 3])
    np.testing.assert_allclose(unpack_unit3(copy[..., :3]), unpack_unit3(twin[..., :3]), atol=4.0 / 255**3)
    np.testing.assert_allclose(unpack_unit3(copy[..., :3])[covered], d[covered], atol=4.0 / 255**3)  # 22 bits
    assert (copy[..., 3][~covered] == 0).all() and (copy[..., 3][covered] == 1).all()


def test_sampling_an_attached_resource_is_refused(tmp_path):
    """A pass that samples what its own framebuffer has attached (a feedback loop) fails to compile, naming both."""
    from passkit.core.registry import build_registry

    class Loop(passkit.Pass):
        name = "test.loop"

        def setup(self, builder, settings, profile):
            builder.create("target", "rgba8", passkit.Size.internal())
            builder.read("target")
            builder.framebuffer("fb", color=["target"])
            builder.side_effect()

    reg = build_registry()
    reg.passes[Loop.name] = Loop
    reg.pipelines["loop"] = passkit.Pipeline("loop", ("test.loop",))
    stage = y_up_stage(tmp_path, "")
    with pytest.raises(passkit.PasskitError, match=r"pass 'test.loop' samples 'target' while it is attached to its framebuffer 'fb'"):
        Session(str(stage), "desktop", "loop", registry=reg).compile()


@pytest.mark.gl
@pytest.mark.parametrize(
    "falloff, orthographic, exponent",
    [("linear", False, 1.5), ("inverse-quadratic", False, 1.5), ("linear", True, 1.5), ("linear", False, 0.0), ("linear", False, 1e-4)],
    ids=["linear", "inverse-quadratic", "linear-orthographic", "linear-exponent-0", "linear-exponent-1e-4"],
)
@pytest.mark.parametrize("model", ["preview", "blinn-phong"])
def test_light_buffer_read_back_matches_twins(tmp_path, falloff, orthographic, exponent, model):
    session, scene = plane_session(tmp_path, "depth", falloff, specular=(0.5, 0.5, 0.5), orthographic=orthographic, exponent=exponent, model=model)
    lb = session.read("light_buffer")
    p, mask, view, proj = plane_geometry(scene, (96, 64))
    light = next(li for li in scene.lights if li.kind == "point")
    to_light = light.position - p
    d = np.linalg.norm(to_light, axis=-1)
    v = lighting.toward_eye(scene.camera.eye, p)
    material = scene.meshes[0].parts[0].material
    n = np.broadcast_to([0.0, 1.0, 0.0], p.shape)
    if model == "preview":
        ndl, spec = encoding.preview_lobe(n, to_light / d[..., None], v, material.roughness)
    else:
        ndl, spec = lighting.blinn_phong(n, to_light / d[..., None], v, material.glossiness)
    if falloff == "linear":
        att = lighting.falloff_linear(d, light.range, light.falloff_exponent)
    else:
        att = np.where(d < lighting.inverse_quadratic_radius(1.0, 1 / 256), lighting.falloff_inverse_quadratic(d, 1.0), 0.0)
    want = encoding.accumulate(ndl, spec, att, light.color)
    lit = mask & (want[..., :3].max(-1) > 0.02)
    assert lit.sum() > 500
    rel = np.abs(lb - want)[lit] / np.maximum(want[lit], 0.02)
    assert np.percentile(rel, 99) < 1e-2
    if falloff == "linear":  # beyond the range (inside the volume's corners too) the light adds exactly nothing
        dark = mask & (d > light.range * 1.001)
        assert dark.sum() >= 10 and np.abs(lb[dark]).max() == 0.0


# -- lpp against the forward reference ---------------------------------------------------------------


def shaped_lights(stage) -> None:
    """A rect, a disk (normalised), a cylinder and a soft ShapingAPI spot, each with a 3 m range."""
    rect = UsdLux.RectLight.Define(stage, "/Lights/Rect")
    rect.CreateWidthAttr(0.6)
    rect.CreateHeightAttr(0.3)
    rect.CreateIntensityAttr(8.0)
    rect.CreateColorAttr(Gf.Vec3f(1.0, 0.6, 0.3))
    disk = UsdLux.DiskLight.Define(stage, "/Lights/Disk")
    disk.CreateRadiusAttr(0.2)
    disk.CreateIntensityAttr(1.5)
    disk.CreateNormalizeAttr(True)
    disk.CreateColorAttr(Gf.Vec3f(0.3, 0.6, 1.0))
    tube = UsdLux.CylinderLight.Define(stage, "/Lights/Tube")
    tube.CreateLengthAttr(1.0)
    tube.CreateRadiusAttr(0.1)
    tube.CreateIntensityAttr(6.0)
    tube.CreateColorAttr(Gf.Vec3f(0.5, 1.0, 0.5))
    spot = UsdLux.SphereLight.Define(stage, "/Lights/Spot")
    spot.CreateTreatAsPointAttr(True)
    spot.CreateIntensityAttr(3.0)
    shaping = UsdLux.ShapingAPI.Apply(spot.GetPrim())
    shaping.CreateShapingConeAngleAttr(25.0)
    shaping.CreateShapingConeSoftnessAttr(0.3)
    shaping.CreateShapingFocusAttr(1.0)
    placed = [(rect, (1.6, 1.2, 1.2), (-70, 30, 0)), (disk, (-1.8, 1.0, 1.3), (-90, 0, 0)), (tube, (0.0, 1.2, -1.8), (0, 30, 0)), (spot, (0.2, 1.6, 0.9), (-75, 0, 0))]
    for light, pos, rot in placed:
        light.GetPrim().CreateAttribute("passkit:range", Sdf.ValueTypeNames.Float).Set(3.0)
        light.GetPrim().CreateAttribute("passkit:falloffExponent", Sdf.ValueTypeNames.Float).Set(1.3)
        light.AddTranslateOp().Set(Gf.Vec3d(*pos))
        light.AddRotateXYZOp().Set(Gf.Vec3f(*rot))


def boxes_stage(tmp_path: Path, *, specular: bool, white_light_only: bool, camera_inside: bool = False, shadows: bool = False, shaped: bool = False, orthographic: bool = False, light_range: float = 3.0) -> Path:
    path = tmp_path / "boxes.usda"
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    spec = (0.6, 0.6, 0.6) if specular else (0.0, 0.0, 0.0)
    ground = make_stages.material(stage, "/Looks/Ground", (0.5, 0.5, 0.45), 0.6, specular=spec)
    red = make_stages.material(stage, "/Looks/Red", (0.7, 0.15, 0.1), 0.3, specular=spec)
    blue = make_stages.material(stage, "/Looks/Blue", (0.1, 0.3, 0.7), 0.45, specular=spec)
    make_stages.plane(stage, "/Ground", 6.0, ground)
    make_stages.box(stage, "/BoxA", (-1.2, 0.5, 0.0), (1, 1, 1), red)
    make_stages.box(stage, "/BoxB", (1.0, 0.75, -0.6), (0.8, 1.5, 0.8), blue)
    lights = [((1.6, 0.7, 1.2), (1, 1, 1))] if white_light_only else [
        ((1.6, 0.7, 1.2), (1.0, 0.5, 0.2)), ((-1.8, 0.9, 1.3), (0.2, 0.6, 1.0)), ((0.0, 1.2, -1.8), (0.4, 1.0, 0.4)), ((0.2, 0.4, 0.9), (1.0, 1.0, 0.6))
    ]
    for i, (pos, color) in enumerate(lights):
        light = UsdLux.SphereLight.Define(stage, f"/Lights/P{i}")
        light.CreateTreatAsPointAttr(True)
        light.CreateColorAttr(Gf.Vec3f(*color))
        light.CreateIntensityAttr(1.5)
        light.GetPrim().CreateAttribute("passkit:range", Sdf.ValueTypeNames.Float).Set(light_range)
        light.GetPrim().CreateAttribute("passkit:falloffExponent", Sdf.ValueTypeNames.Float).Set(1.3)
        light.AddTranslateOp().Set(Gf.Vec3d(*pos))
    if shaped:
        shaped_lights(stage)
    if not white_light_only:
        sun = UsdLux.DistantLight.Define(stage, "/Lights/Sun")
        sun.CreateNormalizeAttr(True)  # colour = intensity (no solid-angle factor)
        if shadows:
            UsdLux.ShadowAPI.Apply(sun.GetPrim()).CreateShadowEnableAttr(True)
        sun.CreateIntensityAttr(0.6)
        sun.CreateColorAttr(Gf.Vec3f(1.0, 0.9, 0.8))
        sun.AddRotateXYZOp().Set(Gf.Vec3f(-55, 25, 0))
        dome = UsdLux.DomeLight.Define(stage, "/Lights/Sky")
        dome.CreateIntensityAttr(0.1)
    eye = (1.4, 0.9, 1.5) if camera_inside else (4.0, 3.2, 5.0)  # inside: within 3 m of /Lights/P0
    make_stages.camera(stage, "/Camera", eye, (0, 0.4, 0))
    stage.GetRootLayer().Save()
    if orthographic:  # a 6 x 4.5 m window
        make_orthographic(path, "/Camera", 60.0, 45.0)
    return path


def render_exr(tmp_path, stage, pipeline, name, aovs=(), **overrides):
    out = tmp_path / f"{name}.exr"
    profile = tiny_profile(tmp_path, 160, 120)
    passkit.render(str(stage), str(out), profile=str(profile), pipeline=pipeline, camera="/Camera", aovs=list(aovs), overrides=overrides)
    px, spec = read_image(str(out))
    return px, spec


def interior(depth: np.ndarray) -> np.ndarray:
    """Pixels away from silhouette edges and creases: the depth is planar over their 3x3 neighbourhood.

    A plane's depth-buffer value is affine in screen position under both projections
    (``1 / z`` is, for perspective), so the second differences through the centre vanish
    there, up to a few half-float steps of the EXR depth.
    """
    d = np.pad(depth, 1, mode="edge")
    at = lambda i, j: d[1 + i : 1 + i + depth.shape[0], 1 + j : 1 + j + depth.shape[1]]  # noqa: E731
    second = [np.abs(at(-i, -j) + at(i, j) - 2.0 * at(0, 0)) for i, j in ((0, 1), (1, 0), (1, 1), (1, -1))]
    return np.max(second, axis=0) < 1.5e-3


@pytest.mark.gl
@pytest.mark.parametrize(
    "specular, white_light_only, camera_inside, shadows, orthographic, shaped, light_range",
    [
        (False, False, False, False, False, False, 3.0), (True, True, False, False, False, False, 3.0), (False, False, True, False, False, False, 3.0),
        (False, False, False, True, False, False, 3.0), (True, True, False, False, True, False, 3.0), (False, False, False, True, True, False, 3.0),
        (False, False, True, False, True, False, 3.0), (False, False, False, False, False, True, 3.0), (False, False, True, False, False, True, 3.0),
        (False, False, False, False, False, False, 150.0), (False, False, True, False, False, False, 150.0),
    ],
    ids=["diffuse-many-lights", "specular-one-white-light", "camera-inside-a-volume", "shadowed-sun",
         "orthographic-specular-one-white-light", "orthographic-shadowed-sun", "orthographic-near-plane-in-volumes",
         "shaped-lights", "shaped-camera-inside", "volumes-past-the-far-plane", "camera-inside-volumes-past-the-far-plane"],
)
def test_lpp_matches_forward(tmp_path, specular, white_light_only, camera_inside, shadows, orthographic, shaped, light_range):
    """``light_range`` 150 m: every volume crosses the camera's far plane (100 m), which would clip its back faces."""
    stage = boxes_stage(tmp_path, specular=specular, white_light_only=white_light_only, camera_inside=camera_inside, shadows=shadows,
                        orthographic=orthographic, shaped=shaped, light_range=light_range)
    assert_lpp_matches_forward(tmp_path, stage)


def assert_lpp_matches_forward(tmp_path, stage, **overrides) -> tuple[np.ndarray, np.ndarray]:
    """lpp's radiance within 1% of forward's on interior lit pixels; returns (forward, lpp) images.

    Under the Blinn-Phong model (``surface.model = blinn-phong``, the model of "Light Pre Pass Renderer on
    iPhone") the light buffer holds everything the material pass needs, so the pipelines agree to storage
    precision; UsdPreviewSurface's per-light fresnel does not fit it (test_lpp_approximates_forward_preview).
    """
    overrides.setdefault("surface.model", "blinn-phong")
    fwd, fspec = render_exr(tmp_path, stage, "forward", "fwd", aovs=["depth"], **overrides)
    lpp, _ = render_exr(tmp_path, stage, "lpp", "lpp", **overrides)
    assert fspec.channelnames[3] == "depth.Z"
    keep = interior(fwd[..., 3]) & (fwd[..., 3] < 1.0) & (fwd[..., :3].max(-1) > 0.02)
    assert keep.sum() > 3000  # of 160 x 120
    rel = np.abs(lpp[..., :3] - fwd[..., :3])[keep] / np.maximum(fwd[..., :3][keep], 0.02)
    assert rel.max() < 1e-2, f"max relative error {rel.max():.4f}"
    return fwd, lpp


# lpp's UsdPreviewSurface against forward's (surface.model = preview), measured on the boxes stages (the material
# is the specular workflow: specularColor 0 or 0.6, F90 = 1): (p99, mean) of the relative error on interior lit
# pixels, each bound just above what this machine measures (docs/lpp.md "UsdPreviewSurface"). The residue is the
# per-light fresnel lpp cannot hold: its diffuse takes 1 - F0 and its specular F0 (a light at the eye's), where
# forward weighs each light by Schlick's (1 - E.H)^5, and the specular's colour is the diffuse light's.
PREVIEW_BOUNDS = {
    "diffuse-many-lights": (dict(specular=False, white_light_only=False), 0.05, 0.005),  # measured 0.044, 0.0032
    "specular-one-white-light": (dict(specular=True, white_light_only=True), 0.007, 0.002),  # 0.0055, 0.0015
    "specular-many-lights": (dict(specular=True, white_light_only=False), 0.30, 0.03),  # 0.284, 0.026
    "camera-inside-a-volume": (dict(specular=False, white_light_only=False, camera_inside=True), 0.04, 0.005),  # 0.033, 0.0040
}


@pytest.mark.gl
@pytest.mark.parametrize("case", list(PREVIEW_BOUNDS))
def test_lpp_approximates_forward_preview(tmp_path, case):
    kwargs, p99, mean = PREVIEW_BOUNDS[case]
    stage = boxes_stage(tmp_path, **kwargs)
    fwd, _ = render_exr(tmp_path, stage, "forward", "fwd", aovs=["depth"])
    lpp, _ = render_exr(tmp_path, stage, "lpp", "lpp")
    keep = interior(fwd[..., 3]) & (fwd[..., 3] < 1.0) & (fwd[..., :3].max(-1) > 0.02)
    assert keep.sum() > 3000
    rel = np.abs(lpp[..., :3] - fwd[..., :3])[keep] / np.maximum(fwd[..., :3][keep], 0.02)
    assert np.quantile(rel, 0.99) < p99 and rel.mean() < mean, (np.quantile(rel, 0.99), rel.mean())
    if case == "specular-many-lights":  # the fresnel forward adds is there to miss: not two equal pictures
        assert np.quantile(rel, 0.99) > 0.05


@pytest.mark.gl
@pytest.mark.parametrize(
    "k, threshold, camera_inside, shaped, specular",
    [(1.0, 1 / 256, False, False, False), (8.0, 1 / 64, False, False, False), (8.0, 1 / 64, True, False, False), (8.0, 1 / 64, False, True, False),
     (1.0, 1 / 16, False, False, True)],
    ids=["default-15.5m-volumes", "2.35m-volumes-stencil", "2.35m-volumes-camera-inside", "2.35m-volumes-shaped", "3.4m-volumes-specular-one-white-light"],
)
def test_lpp_matches_forward_inverse_quadratic(tmp_path, k, threshold, camera_inside, shaped, specular):
    """``lpp.falloff = inverse-quadratic`` is honoured by both pipelines alike (passkit.falloff).

    k = 1, threshold 1/256: 15.5 m volumes hold the camera (lpp's camera-inside path);
    k = 8, 1/64: 8 d^2 + 8 d = 63 at d = 2.35 m, volumes the stencil culls, and the cut-off
    (falloff 1/64 = 0.016 there) is inside the lit area, so both must cut it at the same place;
    k = 1, 1/16: d^2 + d = 15 at d = 3.4 m.
    Specular with one white light only, as for the linear falloff: the light buffer keeps the
    specular sum's luminance, not its colour.
    """
    stage = boxes_stage(tmp_path, specular=specular, white_light_only=specular, camera_inside=camera_inside, shaped=shaped)
    settings = {"lpp.falloff": "inverse-quadratic", "lpp.falloff.k": k, "lpp.falloff.threshold": threshold}
    fwd, _ = assert_lpp_matches_forward(tmp_path, stage, **settings)
    linear, _ = render_exr(tmp_path, stage, "forward", "fwd_linear")
    # the setting changed forward's picture: not the linear falloff under another name
    assert np.abs(fwd[..., :3] - linear[..., :3]).max() > 0.05


def test_volumes_at_the_near_plane():
    """Perspective: near the eye. Orthographic: reaching the near plane anywhere across the image."""
    from passkit.core.scene.camera import look_at
    from passkit.model import Camera
    from passkit_lpp import volumes_at_the_near_plane

    view = look_at(np.zeros(3), np.array([0.0, 0.0, -1.0]))
    centres = np.array([[0.0, 0.0, -1.0], [10.0, 0.0, -1.0], [10.0, 0.0, -5.0], [0.0, 0.0, 3.0]])
    radii = np.full(4, 1.5)
    persp = Camera(None, view, 50.0, 36.0, 24.0, 0.1, 100.0)
    ortho = Camera(None, view, 50.0, 36.0, 24.0, 0.1, 100.0, orthographic=True)
    # volume 1 crosses the near plane 10 m to the side: its front faces are clipped in ortho only
    assert volumes_at_the_near_plane(persp, centres, radii).tolist() == [True, False, False, False]
    assert volumes_at_the_near_plane(ortho, centres, radii).tolist() == [True, True, False, True]


@pytest.mark.gl
def test_layouts_and_stencil_modes_agree_on_the_back_buffer(tmp_path):
    stage = boxes_stage(tmp_path, specular=True, white_light_only=False)
    profile = tiny_profile(tmp_path, 160, 120)
    images = {}
    for layout in ("depth", "packed"):
        for mode in ("simple", "full", "off", "silhouette", "auto"):
            out = tmp_path / f"{layout}_{mode}.png"
            passkit.render(str(stage), str(out), profile=str(profile), pipeline="lpp", camera="/Camera",
                           overrides={"lpp.gbuffer.layout": layout, "lpp.stencil": mode})
            images[layout, mode] = read_image(str(out))[0]
    ref = images["depth", "simple"]
    assert ref.max() > 0.2
    for key, img in images.items():
        # one 8-bit step, two on a few highlight pixels: UsdPreviewSurface's GGX peak (roughness 0.3) turns the packed
        # layout's half-float spheremap normals into a step more there (measured: 6 of 19,200 at 2/255)
        diff = np.abs(img - ref)
        assert diff.max() <= 2.0 / 255 + 1e-6 and (diff > 1.5 / 255).sum() <= 20, (key, diff.max() * 255, (diff > 1.5 / 255).sum())


def test_iphone4s_graph_has_one_colour_attachment_per_framebuffer():
    session = Session(str(ROOT / "stages" / "basic.usda"))
    graph = session.compile()
    assert graph.pipeline.name == "lpp" and session.profile.name == "iphone4s"
    for node in graph.passes:
        for color, _ in node.framebuffers.values():
            assert len(color) <= 1  # the shadow atlas framebuffer is depth-only
    assert graph.resources["gbuffer"].decl.format == "rgba16f"
    assert graph.resources["depth"].decl.format == "depth24_stencil8" and graph.resources["depth"].sampled
    assert graph.resources["gbuffer"].size == (360, 300)


@pytest.mark.gl
def test_iphone4_takes_the_documented_fallback(tmp_path):
    session = Session(str(ROOT / "stages" / "basic.usda"), "iphone4")
    graph = session.compile()
    # no half-float targets: 8-bit normals in the depth layout, range-encoded rgba8 light buffer and scene target
    assert [graph.resources[n].decl.format for n in ("gbuffer", "light_buffer", "scene_hdr")] == ["rgba8"] * 3
    with pytest.raises(CapabilityError, match="lpp.gbuffer.*color_half_float.*iphone4"):
        Session(str(ROOT / "stages" / "basic.usda"), "iphone4", overrides={"lpp.gbuffer.layout": "packed"}).compile()
    a, b = tmp_path / "a.png", tmp_path / "b.png"
    passkit.render(str(ROOT / "stages" / "basic.usda"), str(a), profile="iphone4s")
    passkit.render(str(ROOT / "stages" / "basic.usda"), str(b), profile="iphone4")
    pa, pb = read_image(str(a))[0], read_image(str(b))[0]
    assert np.abs(pa - pb).mean() < 3.0 / 255


def test_packed_layout_without_depth_textures(tmp_path):
    no_depth_tex = tmp_path / "nodepth.toml"
    no_depth_tex.write_text('inherits = "iphone4s"\n[caps]\ndepth_texture = false\n')
    graph = Session(str(ROOT / "stages" / "basic.usda"), str(no_depth_tex)).compile()
    assert graph.resources["gbuffer"].decl.format == "rgba16f"
    assert not graph.resources["depth"].sampled  # a renderbuffer: nothing samples depth in the packed layout


def footprint_bounds(scene, centre, radius: float, size, eps: float = 0.01) -> tuple[int, int]:
    """(pixels surely inside, pixels possibly inside) the light volume of ``radius`` at ``centre``, on the plane.

    The volume is :func:`light_volume` scaled by ``radius`` (world-aligned, as the vertex shader
    places it); a plane point ``p`` under a pixel centre is inside when, for every face (unit
    outward normal ``n``, distance ``h`` of the unit-inradius volume), ``n . (p - c) <= radius h``.
    The stencil-culled light pass shades exactly those pixels: surface behind a front face and in
    front of a back face. Within ``eps`` metres of a face the depth comparisons may go either way.
    """
    pos, tri = light_volume()
    pos = pos.astype(np.float64)
    normals = np.cross(pos[tri[:, 1]] - pos[tri[:, 0]], pos[tri[:, 2]] - pos[tri[:, 0]])
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    heights = np.sum(normals * pos[tri[:, 0]], axis=1)
    p, on_plane = plane_points(scene, size)
    outside = np.max((p[on_plane] - np.asarray(centre)) @ normals.T - radius * heights, axis=1)
    return int(np.sum(outside < -eps)), int(np.sum(outside <= eps))


@pytest.mark.gl
def test_inverse_quadratic_volumes_touch_more_pixels(tmp_path):
    """The observation of "Light Pre Pass Renderer on iPhone", as counted samples: inverse-quadratic volumes are larger.

    One light 0.5 m over the plane, range 1.5 m (linear); inverse-quadratic with k = 4 and
    threshold 1/32: 4 d^2 + 4 d = 31 at d = 2.33 m. The light pass's sample counter
    (``ctx.count("shaded_pixels")``) must equal the plane pixels inside each volume, computed
    from the volume's faces, and so grow from linear to inverse-quadratic as the footprints do.
    With the defaults (k = 1, 1/256) the volume is 15.5 m: more than five of the test lights' 3 m.
    """
    assert lighting.inverse_quadratic_radius(1.0, 1 / 256) > 5 * 3.0
    centre = (0.0, 0.5, 0.0)
    stage = y_up_stage(tmp_path, sphere_light("L", centre, rng=1.5))
    profile = tiny_profile(tmp_path)
    iq = {"lpp.falloff": "inverse-quadratic", "lpp.falloff.k": 4.0, "lpp.falloff.threshold": 1 / 32}
    counted, bounds = {}, {}
    for name, overrides in (("linear", {"lpp.falloff": "linear"}), ("inverse-quadratic", iq)):
        overrides = {**overrides, "lpp.stencil": "simple"}  # the stencil-culled count: pixels inside the volume
        session = Session(str(stage), str(profile), "lpp", "/Cam", overrides)
        try:
            graph = session.compile(["light_buffer"])
            session.prepare(graph)
            scene = session.scene_at(session.default_time())
            counted[name] = session.draw(graph, scene, count=True).counters["lpp.lights"]["shaded_pixels"]
        finally:
            session.close()
        radius = scene.lights[0].range if name == "linear" else lighting.inverse_quadratic_radius(4.0, 1 / 32)
        bounds[name] = footprint_bounds(scene, centre, radius, (96, 64))
    assert bounds["inverse-quadratic"][0] > 2 * bounds["linear"][1]  # the footprints themselves: 2.33 m against 1.5 m
    for name, (surely, possibly) in bounds.items():
        assert possibly - surely < 0.05 * surely  # few pixels within eps of a face
        assert surely <= counted[name] <= possibly, (name, counted[name], surely, possibly)
    assert counted["inverse-quadratic"] > 2 * counted["linear"]
