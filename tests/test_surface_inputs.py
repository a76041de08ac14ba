"""The full UsdPreviewSurface on the GPU: opacity and cut-outs, primvar colours, normal maps,
texture transforms and wrap modes, texture units, sizes and reads, against closed forms and numpy twins.

Every stage looks straight down -Z at the z = 0 plane through an orthographic camera 4 units
wide (``ortho_stage``), so a pixel's world position is an affine function of its centre.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import OpenImageIO as oiio
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, UsdLux, UsdShade
from scenes import tiny_profile

import passkit
from passkit import lighting
from passkit.core.output.image import read_image
from passkit.core.renderer import Session
from passkit.meshes import vertex_tangents
from passkit.core.shader.variants import perturb_normal
from passkit.textures import sample

W, H = 96, 64
WIDTH = 4.0  # the orthographic window, scene units (and metres: metersPerUnit = 1)
PIPELINES = ["lpp", "forward"]


# --------------------------------------------------------------------------- stages


def ortho_stage(path: Path) -> Usd.Stage:
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    cam = UsdGeom.Camera.Define(stage, "/Cam")
    cam.CreateProjectionAttr(UsdGeom.Tokens.orthographic)
    cam.CreateHorizontalApertureAttr(WIDTH * 10)
    cam.CreateVerticalApertureAttr(WIDTH * 10 * H / W)
    cam.CreateClippingRangeAttr(Gf.Vec2f(0.1, 20.0))
    cam.AddTranslateOp().Set(Gf.Vec3d(0, 0, 5))
    return stage


def quad(stage, path: str, half: float, z: float, material=None, *, uv_scale: float = 1.0, faces: int = 1):
    """A quad in the plane z facing +Z, ``faces`` strips along x; st 0..uv_scale over it."""
    xs = np.linspace(-half, half, faces + 1)
    points = [(x, y, z) for x in xs for y in (-half, half)]
    st = [((x + half) / (2 * half) * uv_scale, (y + half) / (2 * half) * uv_scale) for x in xs for y in (-half, half)]
    indices = [i for f in range(faces) for i in (2 * f, 2 * f + 2, 2 * f + 3, 2 * f + 1)]
    mesh = UsdGeom.Mesh.Define(stage, path)
    mesh.CreatePointsAttr([Gf.Vec3f(*p) for p in points])
    mesh.CreateFaceVertexCountsAttr([4] * faces)
    mesh.CreateFaceVertexIndicesAttr(indices)
    mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    UsdGeom.PrimvarsAPI(mesh).CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.vertex).Set([Gf.Vec2f(*s) for s in st])
    if material is not None:
        UsdShade.MaterialBindingAPI.Apply(mesh.GetPrim()).Bind(material)
    return mesh


def preview(stage, path: str, **inputs) -> tuple[UsdShade.Material, UsdShade.Shader]:
    material = UsdShade.Material.Define(stage, path)
    shader = UsdShade.Shader.Define(stage, path + "/S")
    shader.CreateIdAttr("UsdPreviewSurface")
    types = {"diffuseColor": Sdf.ValueTypeNames.Color3f, "emissiveColor": Sdf.ValueTypeNames.Color3f, "specularColor": Sdf.ValueTypeNames.Color3f}
    for name, value in inputs.items():
        shader.CreateInput(name, types.get(name, Sdf.ValueTypeNames.Float)).Set(Gf.Vec3f(*value) if name in types else value)
    material.CreateSurfaceOutput().ConnectToSource(shader.ConnectableAPI(), "surface")
    return material, shader


def texture(stage, shader: UsdShade.Shader, input_name: str, file: Path, output: str = "rgb", **params) -> UsdShade.Shader:
    """Connect ``input_name`` of ``shader`` to a UsdUVTexture reading ``file`` (``params``: wrapS, scale, st2d=(rot, scale, trans), ...)."""
    base = str(shader.GetPath().GetParentPath())
    tex = UsdShade.Shader.Define(stage, f"{base}/Tex_{input_name}")
    tex.CreateIdAttr("UsdUVTexture")
    tex.CreateInput("file", Sdf.ValueTypeNames.Asset).Set(str(file))
    for key in ("wrapS", "wrapT", "sourceColorSpace"):
        if key in params:
            tex.CreateInput(key, Sdf.ValueTypeNames.Token).Set(params[key])
    for key in ("scale", "bias"):
        if key in params:
            tex.CreateInput(key, Sdf.ValueTypeNames.Float4).Set(Gf.Vec4f(*params[key]))
    reader = UsdShade.Shader.Define(stage, f"{base}/St_{input_name}")
    reader.CreateIdAttr("UsdPrimvarReader_float2")
    reader.CreateInput("varname", Sdf.ValueTypeNames.String).Set("st")
    st_source = reader.ConnectableAPI()
    if "st2d" in params:
        rotation, scale, translation = params["st2d"]
        xf = UsdShade.Shader.Define(stage, f"{base}/Xf_{input_name}")
        xf.CreateIdAttr("UsdTransform2d")
        xf.CreateInput("rotation", Sdf.ValueTypeNames.Float).Set(rotation)
        xf.CreateInput("scale", Sdf.ValueTypeNames.Float2).Set(Gf.Vec2f(*scale))
        xf.CreateInput("translation", Sdf.ValueTypeNames.Float2).Set(Gf.Vec2f(*translation))
        xf.CreateInput("in", Sdf.ValueTypeNames.Float2).ConnectToSource(st_source, "result")
        st_source = xf.ConnectableAPI()
    tex.CreateInput("st", Sdf.ValueTypeNames.Float2).ConnectToSource(st_source, "result")
    kind = Sdf.ValueTypeNames.Float if input_name not in ("diffuseColor", "emissiveColor", "specularColor", "normal") else Sdf.ValueTypeNames.Color3f
    shader.CreateInput(input_name, kind).ConnectToSource(tex.ConnectableAPI(), output)
    return tex


def write_png(path: Path, pixels: np.ndarray) -> Path:
    """An 8-bit image (rows top first), values in [0, 1]."""
    data = np.round(np.clip(pixels, 0, 1) * 255).astype(np.uint8)
    h, w, c = data.shape
    out = oiio.ImageOutput.create(str(path))
    out.open(str(path), oiio.ImageSpec(w, h, c, oiio.UINT8))
    out.write_image(data)
    out.close()
    return path


def render(tmp_path: Path, stage_path: Path, pipeline: str, name: str = "out", inherits: str = "desktop", **overrides) -> np.ndarray:
    """The stage through ``/Cam`` as a linear EXR's RGB. Tests of the inputs' plumbing against Blinn-Phong closed forms
    pass ``surface.model = blinn-phong``; UsdPreviewSurface's own lobes are held in tests/test_preview_surface.py."""
    profile = tiny_profile(tmp_path, W, H, inherits=inherits)
    out = tmp_path / f"{name}_{pipeline}.exr"
    passkit.render(str(stage_path), str(out), profile=str(profile), pipeline=pipeline, camera="/Cam", overrides=overrides)
    return read_image(str(out))[0][..., :3]


def pixel_xy() -> tuple[np.ndarray, np.ndarray]:
    """World x, y of every pixel centre (rows top first) under ``ortho_stage``'s camera."""
    hw, hh = WIDTH / 2, WIDTH / 2 * H / W
    x = ((np.arange(W) + 0.5) / W * 2 - 1) * hw
    y = (1 - (np.arange(H) + 0.5) / H * 2) * hh
    return np.meshgrid(x, y)


# --------------------------------------------------------------------------- transparency


@pytest.mark.gl
@pytest.mark.parametrize("pipeline", PIPELINES)
@pytest.mark.parametrize("model, seen_blue", [("preview", 1.0), ("blinn-phong", 0.5)])
def test_half_opaque_emissive_quad_over_an_emissive_background(tmp_path, pipeline, model, seen_blue):
    """Premultiplied over, opacity 0.5 blue over red: UsdPreviewSurface premultiplies only its diffuse, as Storm
    (its emission adds whole: (0.5, 0, 1)); the Blinn-Phong model premultiplies everything ((0.5, 0, 0.5))."""
    path = tmp_path / "over.usda"
    stage = ortho_stage(path)
    red, _ = preview(stage, "/Looks/Red", diffuseColor=(0, 0, 0), emissiveColor=(1, 0, 0))
    blue, _ = preview(stage, "/Looks/Blue", diffuseColor=(0, 0, 0), emissiveColor=(0, 0, 1), opacity=0.5)
    quad(stage, "/Back", 3.0, 0.0, red)
    quad(stage, "/Glass", 0.6, 1.0, blue)
    stage.GetRootLayer().Save()
    px = render(tmp_path, path, pipeline, **{"scene.default_light": "off", "surface.model": model})
    x, y = pixel_xy()
    inside = (np.abs(x) < 0.5) & (np.abs(y) < 0.5)
    outside = (np.abs(x) > 0.7) | (np.abs(y) > 0.7)
    np.testing.assert_allclose(px[inside], np.broadcast_to([0.5, 0.0, seen_blue], px[inside].shape), atol=0.03)
    np.testing.assert_allclose(px[outside], np.broadcast_to([1.0, 0.0, 0.0], px[outside].shape), atol=0.03)


@pytest.mark.gl
@pytest.mark.parametrize("pipeline", PIPELINES)
def test_blended_surfaces_sort_back_to_front(tmp_path, pipeline):
    """Two half-opaque quads in front of black: the nearer one dominates, whichever was authored first."""
    path = tmp_path / "sort.usda"
    stage = ortho_stage(path)
    for name, colour, z in (("Near", (0, 1, 0), 2.0), ("Far", (1, 0, 0), 1.0)):  # near authored first
        mat, _ = preview(stage, f"/Looks/{name}", diffuseColor=(0, 0, 0), emissiveColor=colour, opacity=0.5)
        quad(stage, f"/{name}", 0.8, z, mat)
    stage.GetRootLayer().Save()
    px = render(tmp_path, path, pipeline, **{"surface.model": "blinn-phong", "scene.default_light": "off"})
    x, y = pixel_xy()
    centre = px[(np.abs(x) < 0.5) & (np.abs(y) < 0.5)]
    # far first: red * 0.5, then green 0.5 over it: (0.25, 0.5, 0)
    np.testing.assert_allclose(centre, np.broadcast_to([0.25, 0.5, 0.0], centre.shape), atol=0.02)


@pytest.mark.gl
@pytest.mark.parametrize("pipeline", PIPELINES)
@pytest.mark.parametrize("opacity, visible", [(0.3, False), (0.7, True)])
def test_cut_out_below_its_threshold_shows_the_background(tmp_path, pipeline, opacity, visible):
    path = tmp_path / "cut.usda"
    stage = ortho_stage(path)
    red, _ = preview(stage, "/Looks/Red", diffuseColor=(0, 0, 0), emissiveColor=(1, 0, 0))
    green, _ = preview(stage, "/Looks/Green", diffuseColor=(0, 0, 0), emissiveColor=(0, 1, 0), opacity=opacity, opacityThreshold=0.5)
    quad(stage, "/Back", 3.0, 0.0, red)
    quad(stage, "/Cut", 0.6, 1.0, green)
    stage.GetRootLayer().Save()
    px = render(tmp_path, path, pipeline, **{"surface.model": "blinn-phong", "scene.default_light": "off"})
    x, y = pixel_xy()
    inside = px[(np.abs(x) < 0.5) & (np.abs(y) < 0.5)]
    want = [0.0, 1.0, 0.0] if visible else [1.0, 0.0, 0.0]  # above the threshold: fully opaque, no blend
    np.testing.assert_allclose(inside, np.broadcast_to(want, inside.shape), atol=0.01)


@pytest.mark.gl
@pytest.mark.parametrize("pipeline", PIPELINES)
def test_cut_out_casters_let_the_light_through_their_holes(tmp_path, pipeline):
    """A cut-out card between the sun and the ground shadows it only where it is not cut (every depth pass clips)."""
    path = tmp_path / "holes.usda"
    stage = ortho_stage(path)
    grey, _ = preview(stage, "/Looks/Grey", diffuseColor=(0.5, 0.5, 0.5))
    card, shader = preview(stage, "/Looks/Card", diffuseColor=(0.5, 0.5, 0.5), opacityThreshold=0.5)
    half = np.zeros((8, 8, 1))
    half[:, :4] = 1.0  # left half opaque, right half cut
    texture(stage, shader, "opacity", write_png(tmp_path / "half.png", half), output="r", wrapS="clamp", wrapT="clamp")
    quad(stage, "/Ground", 3.0, 0.0, grey)
    quad(stage, "/Card", 0.8, 1.5, card)
    sun = UsdLux.DistantLight.Define(stage, "/Sun")  # straight down -Z, like the camera
    sun.CreateNormalizeAttr(True)  # colour = intensity (no solid-angle factor)
    UsdLux.ShadowAPI.Apply(sun.GetPrim()).CreateShadowEnableAttr(True)
    sun.CreateIntensityAttr(1.0)
    stage.GetRootLayer().Save()
    px = render(tmp_path, path, pipeline, **{"surface.model": "blinn-phong", "csm.blur": False})
    x, y = pixel_xy()
    ring = (np.abs(y) < 0.6) & (np.abs(x) > 0.9) & (np.abs(x) < 1.4)  # ground beside the card: lit
    lit = px[ring].mean()
    assert lit > 0.3
    # seen from the camera the card itself covers its shadow: the camera sees the opaque half of the card,
    # and through the cut half the ground, which the card does not shadow
    through = px[(np.abs(y) < 0.6) & (x > 0.15) & (x < 0.65)]
    np.testing.assert_allclose(through.mean(), lit, rtol=0.05)


# --------------------------------------------------------------------------- primvar colours


@pytest.mark.gl
@pytest.mark.parametrize("pipeline", PIPELINES)
def test_vertex_colours_interpolate_barycentrically(tmp_path, pipeline):
    path = tmp_path / "rgb.usda"
    stage = ortho_stage(path)
    corners = np.array([(-1.5, -1.0, 0.0), (1.5, -1.0, 0.0), (0.0, 1.2, 0.0)])
    mesh = UsdGeom.Mesh.Define(stage, "/Tri")
    mesh.CreatePointsAttr([Gf.Vec3f(*p) for p in corners])
    mesh.CreateFaceVertexCountsAttr([3])
    mesh.CreateFaceVertexIndicesAttr([0, 1, 2])
    mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    UsdGeom.Gprim(mesh).CreateDisplayColorPrimvar(UsdGeom.Tokens.vertex).Set([(1, 0, 0), (0, 1, 0), (0, 0, 1)])
    light = UsdLux.DistantLight.Define(stage, "/Key")  # along -Z onto the +Z-facing triangle: N.L = 1
    light.CreateNormalizeAttr(True)  # colour = intensity (no solid-angle factor)
    light.CreateIntensityAttr(1.0)
    stage.GetRootLayer().Save()
    px = render(tmp_path, path, pipeline, **{"surface.model": "blinn-phong"})
    x, y = pixel_xy()
    a, b, c = corners[:, :2]
    m = np.array([b - a, c - a]).T
    l1, l2 = np.linalg.solve(m, np.stack([x - a[0], y - a[1]]).reshape(2, -1)).reshape(2, H, W)
    bary = np.stack([1 - l1 - l2, l1, l2], axis=-1)
    inside = (bary > 0.03).all(axis=-1)
    assert inside.sum() > 800
    # lit by 1 along the view (N.L = N.H = 1): the interpolated albedo plus the fallback material's dielectric 0.04
    want = bary[inside] + 0.04
    err = np.abs(px[inside] - want).max(axis=-1) / np.maximum(want.max(axis=-1), 1e-3)
    assert np.percentile(err, 95) < 0.05


@pytest.mark.gl
@pytest.mark.parametrize("pipeline", PIPELINES)
def test_uniform_colours_stay_per_face(tmp_path, pipeline):
    path = tmp_path / "faces.usda"
    stage = ortho_stage(path)
    mesh = quad(stage, "/Strip", 1.5, 0.0, faces=2)
    UsdGeom.Gprim(mesh).CreateDisplayColorPrimvar(UsdGeom.Tokens.uniform).Set([(1, 0, 0), (0, 1, 0)])
    key = UsdLux.DistantLight.Define(stage, "/Key")
    key.CreateIntensityAttr(1.0)
    key.CreateNormalizeAttr(True)  # colour = intensity (no solid-angle factor)
    stage.GetRootLayer().Save()
    px = render(tmp_path, path, pipeline, **{"surface.model": "blinn-phong"})
    x, y = pixel_xy()
    rows = np.abs(y) < 1.0
    left, right = px[rows & (x < -0.1) & (x > -1.4)], px[rows & (x > 0.1) & (x < 1.4)]
    # albedo plus the dielectric 0.04 specular (light along the view: N.L = N.H = 1)
    np.testing.assert_allclose(left, np.broadcast_to([1.04, 0.04, 0.04], left.shape), atol=0.01)
    np.testing.assert_allclose(right, np.broadcast_to([0.04, 1.04, 0.04], right.shape), atol=0.01)


# --------------------------------------------------------------------------- normal maps


@pytest.mark.gl
@pytest.mark.parametrize("pipeline", PIPELINES)
def test_normal_mapped_plane_under_a_grazing_light_matches_its_twin(tmp_path, pipeline):
    path = tmp_path / "bumps.usda"
    stage = ortho_stage(path)
    mat, shader = preview(stage, "/Looks/Bumpy", diffuseColor=(0.8, 0.8, 0.8))
    # 4 columns of tangent-space normals tilted about the v axis, stored n * 0.5 + 0.5 (scale 2, bias -1)
    tilts = np.radians([-40.0, -15.0, 15.0, 40.0])
    normals = np.stack([np.sin(tilts), np.zeros(4), np.cos(tilts)], axis=-1)
    image = np.repeat((normals * 0.5 + 0.5)[None], 4, axis=0)
    texture(stage, shader, "normal", write_png(tmp_path / "n.png", image), sourceColorSpace="raw", wrapS="clamp", wrapT="clamp",
            scale=(2, 2, 2, 1), bias=(-1, -1, -1, 0))
    quad(stage, "/Plane", 1.8, 0.0, mat)
    light = UsdLux.DistantLight.Define(stage, "/Grazing")
    light.CreateNormalizeAttr(True)  # colour = intensity (no solid-angle factor)
    light.CreateIntensityAttr(1.0)
    light.AddRotateYOp().Set(60.0)  # toward (sin 60, 0, cos 60): a grazing 60 degrees off the normal
    stage.GetRootLayer().Save()
    px = render(tmp_path, path, pipeline, **{"surface.model": "blinn-phong"})
    session = Session(str(path), str(tiny_profile(tmp_path, W, H)), pipeline, camera="/Cam")
    mesh = session.scene_at(session.default_time()).meshes[0]
    material = mesh.parts[0].material
    tangents = vertex_tangents(mesh.positions, mesh.normals, mesh.uvs, mesh.parts[0].indices)
    np.testing.assert_allclose(mesh.tangents, tangents)
    x, y = pixel_xy()
    keep = (np.abs(x) < 1.75) & (np.abs(y) < 1.2)
    st = np.stack([(x + 1.8) / 3.6, (y + 1.8) / 3.6], axis=-1)[keep]
    texel = sample(material.textures["normal"], st)  # scale 2 and bias -1 already baked in: [-1, 1]
    n = perturb_normal(np.tile([0.0, 0.0, 1.0], (len(st), 1)), np.tile(tangents[0], (len(st), 1)), texel)
    to_light = np.array([np.sin(np.radians(60)), 0.0, np.cos(np.radians(60))])
    ndl, spec = lighting.blinn_phong(n, to_light, np.array([0.0, 0.0, 1.0]), material.glossiness)
    want = material.diffuse_color[0] * ndl + material.specular_color[0] * spec
    np.testing.assert_allclose(px[keep][:, 0], want, atol=0.01)
    assert np.ptp(want) > 0.3  # the map matters: without it every column would read 0.8 cos 60


# --------------------------------------------------------------------------- textures


@pytest.mark.gl
@pytest.mark.parametrize("pipeline", PIPELINES)
@pytest.mark.parametrize("wrap", ["repeat", "mirror", "clamp", "black"])
def test_texture_transform_and_wrap_match_their_twin(tmp_path, pipeline, wrap):
    """An emissive 4x4 texture under UsdTransform2d (rotate 90, scale (2, 1.5), translate) and each wrap mode."""
    path = tmp_path / "tex.usda"
    stage = ortho_stage(path)
    mat, shader = preview(stage, "/Looks/Tex", diffuseColor=(0, 0, 0))
    rng = np.random.default_rng(7)
    image = rng.uniform(0.1, 0.9, (4, 4, 3))
    tex = texture(stage, shader, "emissiveColor", write_png(tmp_path / "t.png", image), sourceColorSpace="raw", wrapS=wrap, wrapT=wrap,
                  st2d=(90.0, (2.0, 1.5), (0.25, -0.1)))
    quad(stage, "/Plane", 1.8, 0.0, mat)
    stage.GetRootLayer().Save()
    px = render(tmp_path, path, pipeline, **{"scene.default_light": "off"})
    session = Session(str(path), str(tiny_profile(tmp_path, W, H)), pipeline, camera="/Cam")
    tin = session.scene_at(session.default_time()).meshes[0].parts[0].material.textures["emissiveColor"]
    assert tin.wrap == (wrap, wrap) and tin.st is not None
    x, y = pixel_xy()
    st = np.stack([(x + 1.8) / 3.6, (y + 1.8) / 3.6], axis=-1).reshape(-1, 2)
    want = sample(tin, st).reshape(H, W, 3)
    # off the plane's border, and (black) off the [0, 1] edges, where the shader's cut falls between pixels
    uv = (st @ tin.st[:, :2].T + tin.st[:, 2]).reshape(H, W, 2)
    edge = (np.abs(uv) < 0.02).any(axis=-1) | (np.abs(uv - 1) < 0.02).any(axis=-1)
    keep = ~edge & (np.abs(x) < 1.7) & (np.abs(y) < 1.2)
    assert keep.sum() > 200
    np.testing.assert_allclose(px[keep], want[keep], atol=0.02)
    if wrap == "black":
        assert (want[keep].max(axis=-1) == 0).any()  # part of the plane reads outside [0, 1]


@pytest.mark.gl
def test_a_material_with_more_textures_than_units_drops_the_least_visible(tmp_path, caplog):
    """A profile of 4 texture units: lpp.material binds the light buffer, leaving 3 for the material's 7
    (metallic workflow: specularColor unused), so occlusion, metallic, roughness and emissiveColor go."""
    path = tmp_path / "many.usda"
    stage = ortho_stage(path)
    mat, shader = preview(stage, "/Looks/Heavy")
    for i, name in enumerate(["diffuseColor", "emissiveColor", "metallic", "roughness", "opacity", "occlusion", "normal", "specularColor"]):
        output = "rgb" if name in ("diffuseColor", "emissiveColor", "normal", "specularColor") else "r"
        texture(stage, shader, name, write_png(tmp_path / f"t{i}.png", np.full((2, 2, 3), 0.1 * (i + 1))), output=output)
    shader.CreateInput("useSpecularWorkflow", Sdf.ValueTypeNames.Int).Set(0)
    shader.CreateInput("opacityThreshold", Sdf.ValueTypeNames.Float).Set(0.01)
    quad(stage, "/Plane", 1.8, 0.0, mat)
    stage.GetRootLayer().Save()
    profile = tiny_profile(tmp_path, W, H, inherits="iphone4s", extra="[caps]\nmax_texture_units = 4")
    with caplog.at_level(logging.WARNING, logger="passkit"):
        passkit.render(str(path), str(tmp_path / "heavy.png"), profile=str(profile), pipeline="lpp", camera="/Cam")
    lines = [r.getMessage() for r in caplog.records if "texture units" in r.getMessage() and "lpp.material" in r.getMessage()]
    assert len(lines) == 1, lines
    dropped = lines[0].split("drawing ")[1]
    assert "/Looks/Heavy" in lines[0] and "tiny_iphone4s" in lines[0] and "max_texture_units 4" in lines[0]
    assert dropped.startswith("occlusion, metallic, roughness, emissiveColor as their mean values")


def test_textures_larger_than_the_profile_allows_are_downscaled(tmp_path, caplog):
    """A 32 x 64 texture under max_texture_size 16: 8 x 16 (the aspect kept), one warning naming the file."""
    path = tmp_path / "big.usda"
    stage = ortho_stage(path)
    mat, shader = preview(stage, "/Looks/Big")
    texture(stage, shader, "diffuseColor", write_png(tmp_path / "big.png", np.full((64, 32, 3), 0.5)))
    quad(stage, "/Plane", 1.8, 0.0, mat)
    stage.GetRootLayer().Save()
    small = tiny_profile(tmp_path, 16, 16, extra="[caps]\nmax_texture_size = 16")
    with caplog.at_level(logging.WARNING, logger="passkit"):
        session = Session(str(path), str(small), "lpp", camera="/Cam")
        tex = session.scene_at(session.default_time()).meshes[0].parts[0].material.textures["diffuseColor"].texture
    assert tex.pixels.shape[:2] == (16, 8)
    lines = [r.getMessage() for r in caplog.records if "big.png" in r.getMessage()]
    assert len(lines) == 1 and "32x64" in lines[0] and "max_texture_size 16" in lines[0] and "8x16" in lines[0]
    unlimited = Session(str(path), str(tiny_profile(tmp_path, W, H)), "lpp", camera="/Cam")
    assert unlimited.scene_at(unlimited.default_time()).meshes[0].parts[0].material.textures["diffuseColor"].texture.pixels.shape[:2] == (64, 32)


def test_each_texture_file_is_read_once_per_session(tmp_path):
    path = tmp_path / "anim.usda"
    stage = ortho_stage(path)
    stage.SetStartTimeCode(1)
    stage.SetEndTimeCode(4)
    mat, shader = preview(stage, "/Looks/M")
    png = write_png(tmp_path / "once.png", np.full((4, 4, 3), 0.5))
    texture(stage, shader, "diffuseColor", png)
    texture(stage, shader, "emissiveColor", png)  # the same file twice: still one read
    mesh = quad(stage, "/Plane", 1.8, 0.0, mat)
    mesh.AddTranslateOp().Set(Gf.Vec3d(0, 0, 0), 1)
    mesh.GetPrim().GetAttribute("xformOp:translate").Set(Gf.Vec3d(0.5, 0, 0), 4)
    stage.GetRootLayer().Save()
    session = Session(str(path), str(tiny_profile(tmp_path, W, H)), "lpp", camera="/Cam")
    scenes = [session.scene_at(Usd.TimeCode(t)) for t in (1, 2, 3, 4)]
    assert session.textures.reads == 1
    first = scenes[0].meshes[0].parts[0].material.textures["diffuseColor"].texture
    assert all(s.meshes[0].parts[0].material.textures["diffuseColor"].texture is first for s in scenes)


@pytest.mark.gl
@pytest.mark.parametrize("content", [None, b"not an image at all"], ids=["missing", "corrupt"])
def test_a_missing_or_corrupt_texture_is_one_warning_and_the_fallback(tmp_path, caplog, content):
    path = tmp_path / "bad.usda"
    stage = ortho_stage(path)
    mat, shader = preview(stage, "/Looks/Bad")
    bad = tmp_path / "bad.png"
    if content is not None:
        bad.write_bytes(content)
    tex = texture(stage, shader, "diffuseColor", bad)
    tex.CreateInput("fallback", Sdf.ValueTypeNames.Float4).Set(Gf.Vec4f(0.2, 0.4, 0.6, 1))
    quad(stage, "/Plane", 1.8, 0.0, mat)
    quad(stage, "/Again", 0.5, 0.5, mat)
    stage.GetRootLayer().Save()
    with caplog.at_level(logging.WARNING, logger="passkit"):
        px = render(tmp_path, path, "forward")
    lines = [r.getMessage() for r in caplog.records if "bad.png" in r.getMessage()]
    assert len(lines) == 1 and "/Looks/Bad" in lines[0]
    session = Session(str(path), str(tiny_profile(tmp_path, W, H)), "forward", camera="/Cam")
    material = session.scene_at(session.default_time()).meshes[0].parts[0].material
    assert "diffuseColor" not in material.textures and np.allclose(material.base_color, (0.2, 0.4, 0.6))
    assert np.isfinite(px).all() and px.max() > 0.05


@pytest.mark.slow
@pytest.mark.parametrize("pipeline", PIPELINES)
def test_the_heaviest_material_variant_validates_as_glsl_es(tmp_path, pipeline):
    """Every texture input through 3 UsdTransform2d sets, primvar colour and opacity, cut-out, skinned: each mesh
    program's variant compiles as GLSL ES 1.00 within iphone4s's uniform, varying and sampler limits."""
    from passkit.model import Material, Mesh, MeshPart, Skin, Texture, TextureInput
    from passkit.core.graph.validate import validate_programs

    tex = Texture("t.png", np.zeros((2, 2, 4), np.float32))
    sts = [None, np.array([[2, 0, 0], [0, 2, 0]], np.float32), np.array([[0, -1, 0.5], [1, 0, 0.5]], np.float32)]
    inputs = {name: TextureInput(tex, "rgb" if name in ("diffuseColor", "emissiveColor", "normal") else "r", ("repeat", "black"), sts[i % 3])
              for i, name in enumerate(["diffuseColor", "emissiveColor", "metallic", "roughness", "opacity", "normal", "occlusion"])}
    material = Material("/Heavy", np.ones(3), np.ones(3), np.zeros(3), 0.5, 30.0, opacity_threshold=0.5, textures=inputs,
                        primvars={"diffuseColor": "displayColor", "opacity": "displayOpacity"})
    n = 3
    skin = Skin("/Skel", np.zeros((n, 4), np.int32), np.tile([1.0, 0, 0, 0], (n, 1)).astype(np.float32), np.eye(4), np.tile(np.eye(4), (2, 1, 1)))
    mesh = Mesh("/M", np.zeros((n, 3), np.float32), np.tile([0, 0, 1.0], (n, 1)).astype(np.float32), np.arange(n, dtype=np.int32),
                [MeshPart(np.array([[0, 1, 2]], np.uint32), material)], np.eye(4), uvs=np.zeros((n, 2), np.float32), skin=skin,
                colors=np.ones((n, 4), np.float32), tangents=np.tile([1.0, 0, 0, 1], (n, 1)).astype(np.float32))
    scene = Session(str(Path(__file__).parents[1] / "stages" / "basic.usda"), "iphone4s", pipeline).scene_at(Usd.TimeCode.Default())
    scene.meshes = [mesh]
    session = Session(str(Path(__file__).parents[1] / "stages" / "basic.usda"), "iphone4s", pipeline)
    programs, variants = validate_programs(session.compile(), scene)
    assert variants > programs // 2  # the mesh programs each compiled the heavy variants
