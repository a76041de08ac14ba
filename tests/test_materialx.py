"""MaterialX on usd-core: ``.mtlx`` arcs compose through converted layers, and ND_* surfaces render with their look.

Stages look straight down -Z at a quad through ``test_surface_inputs``'s orthographic camera,
lit head-on by one distant light of intensity 1. A MaterialX surface's inputs read as its
UsdPreviewSurface counterpart's (``PI`` below: the divisor ``passkit.core.scene.mtlx.surface.STORM_DIFFUSE``
applies to the base colour, 1 since the surface model divides by pi as Storm does), and renders
are held against UsdPreviewSurface's twin at normal incidence (:func:`head_on`).
"""

from __future__ import annotations

import logging
import shutil
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from pxr import Sdf, Usd, UsdLux, UsdShade
from scenes import tiny_profile
from test_surface_inputs import ortho_stage, pixel_xy, quad, render, write_png

from passkit import preview
from passkit.core.scene.material import MaterialReader
from passkit.core.shader.variants import surface
from passkit.core.scene.mtlx.surface import STORM_DIFFUSE
from passkit.core.scene.stage_file import open_stage

PI = 1.0 / STORM_DIFFUSE  # what the reader divides the base colour by


def head_on(material) -> np.ndarray:
    """UsdPreviewSurface's radiance (passkit.preview) for a unit light along the view at normal incidence."""
    s = surface(material)
    n = np.array([0.0, 0.0, 1.0])
    d, sp = preview.light(s["diffuse"][0], s["specular"][0], s["f90"][0], float(s["roughness"][0]), n, n, n, coat=s["coat"], occlusion=float(s["occlusion"][0]))
    return d + sp + s["emissive"][0]

DATA = Path(__file__).parent / "data" / "materialx"
PIPELINES = ["lpp", "forward"]


def mtlx_stage(tmp_path: Path, mtlx: str, material: str, name: str = "stage") -> Path:
    """A quad bound to ``/Looks/<material>``, where ``/Looks`` references the copied ``mtlx``'s materials (a relative arc)."""
    shutil.copy(DATA / mtlx, tmp_path / mtlx)
    path = tmp_path / f"{name}.usda"
    stage = ortho_stage(path)
    stage.DefinePrim("/Looks", "Scope")
    mesh = quad(stage, "/Quad", 1.0, 0.0)
    UsdShade.MaterialBindingAPI.Apply(mesh.GetPrim()).GetDirectBindingRel().SetTargets([f"/Looks/{material}"])
    key = UsdLux.DistantLight.Define(stage, "/Key")  # straight down -Z, like the camera
    key.CreateIntensityAttr(1.0)
    key.CreateNormalizeAttr(True)  # a unit light (an unnormalized sun is weighed by its disc, as Storm weighs it)
    stage.GetRootLayer().Save()
    del stage  # the arc is authored on the layer alone: a plain Usd stage would try (and fail) to compose it
    layer = Sdf.Layer.FindOrOpen(str(path))
    layer.GetPrimAtPath(Sdf.Path("/Looks")).referenceList.Prepend(Sdf.Reference(f"./{mtlx}", "/MaterialX/Materials"))
    layer.Save()
    return path


def material_of(path: Path, prim: str = "/Quad"):
    stage = open_stage(path)
    return MaterialReader().for_prim(stage.GetPrimAtPath(prim))


def inside(px: np.ndarray) -> np.ndarray:
    x, y = pixel_xy()
    return px[(np.abs(x) < 0.8) & (np.abs(y) < 0.8)]


# --------------------------------------------------------------------------- composition


def test_the_mtlx_reference_composes_without_errors_and_binds_its_shader(tmp_path):
    path = mtlx_stage(tmp_path, "surfaces.mtlx", "M_standard")
    stage = open_stage(path)
    assert stage.GetCompositionErrors() == []
    material = UsdShade.MaterialBindingAPI(stage.GetPrimAtPath("/Quad")).ComputeBoundMaterial()[0]
    shader = material.ComputeSurfaceSource("mtlx")[0]
    assert shader.GetShaderId() == "ND_standard_surface_surfaceshader"
    assert shader.GetPath() == Sdf.Path("/Looks/M_standard/ND_standard_surface_surfaceshader")
    # the file on disk is untouched: still the .mtlx arc
    assert "surfaces.mtlx" in path.read_text()


def test_a_stage_without_mtlx_never_imports_materialx(tmp_path):
    path = tmp_path / "plain.usda"
    plain = ortho_stage(path)
    plain.GetRootLayer().Save()
    code = f"import sys; from passkit.core.scene.stage_file import open_stage; open_stage({str(path)!r}); print('MaterialX' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip()
    assert out == "False"
    mpath = mtlx_stage(tmp_path, "surfaces.mtlx", "M_standard")
    code = f"import sys; from passkit.core.scene.stage_file import open_stage; open_stage({str(mpath)!r}); print('MaterialX' in sys.modules)"
    assert subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip() == "True"


def test_a_variant_switch_changes_the_material(tmp_path):
    shutil.copy(DATA / "surfaces.mtlx", tmp_path / "surfaces.mtlx")
    path = tmp_path / "variants.usda"
    stage = ortho_stage(path)
    quad(stage, "/Quad", 1.0, 0.0)
    prim = stage.GetPrimAtPath("/Quad")
    vset = prim.GetVariantSets().AddVariantSet("look")
    for name, material in (("standard", "M_standard"), ("gltf", "M_gltf")):
        vset.AddVariant(name)
        vset.SetVariantSelection(name)
        with vset.GetVariantEditContext():
            looks = stage.DefinePrim("/Quad/Looks", "Scope")
            looks.GetReferences().AddReference("./surfaces.mtlx", "/MaterialX/Materials")
            UsdShade.MaterialBindingAPI.Apply(prim).GetDirectBindingRel().SetTargets([f"/Quad/Looks/{material}"])
    vset.SetVariantSelection("standard")
    stage.GetRootLayer().Save()

    stage = open_stage(path)
    first = MaterialReader().for_prim(stage.GetPrimAtPath("/Quad"))
    np.testing.assert_allclose(first.diffuse_color, np.array([0.4, 0.2, 0.1]) / PI, atol=1e-6)
    stage.GetPrimAtPath("/Quad").GetVariantSet("look").SetVariantSelection("gltf")
    assert stage.GetCompositionErrors() == []
    second = MaterialReader().for_prim(stage.GetPrimAtPath("/Quad"))
    assert second.path == "/Quad/Looks/M_gltf"
    np.testing.assert_allclose(second.diffuse_color, np.array([0.1, 0.3, 0.7]) / PI, atol=1e-6)


@pytest.mark.gl
def test_a_malformed_mtlx_warns_once_naming_file_and_line_and_still_renders(tmp_path):
    path = mtlx_stage(tmp_path, "malformed.mtlx", "M_broken")
    out = tmp_path / "out.png"
    proc = subprocess.run([sys.executable, "-m", "passkit", "render", str(path), "-o", str(out), "--camera", "/Cam"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    warnings = [ln for ln in lines if "malformed.mtlx" in ln]
    assert len(warnings) == 1, lines
    assert warnings[0].startswith("passkit: warning:") and f"{tmp_path / 'malformed.mtlx'}:5" in warnings[0]
    assert not any("Cannot determine file format" in ln for ln in lines), lines
    assert out.exists()


# --------------------------------------------------------------------------- surfaces against closed forms


@pytest.mark.gl
@pytest.mark.parametrize("pipeline", PIPELINES)
@pytest.mark.parametrize(
    "material, base",
    [
        ("M_standard", (0.4, 0.2, 0.1)),  # base 0.5 * base_color (0.8, 0.4, 0.2)
        ("M_openpbr", (0.2, 0.5, 0.3)),
        ("M_gltf", (0.1, 0.3, 0.7)),
    ],
)
def test_a_constant_surface_under_one_light_is_its_base_colour_over_pi(tmp_path, pipeline, material, base):
    path = mtlx_stage(tmp_path, "surfaces.mtlx", material)
    px = inside(render(tmp_path, path, pipeline))
    assert len(px) > 500
    m = material_of(path)
    np.testing.assert_allclose(m.base_color, np.asarray(base) / PI, atol=1e-6)
    want = head_on(m)
    assert want[0] < np.asarray(base)[0]  # Storm's albedo / pi: darker than the base colour
    np.testing.assert_allclose(px, np.broadcast_to(want, px.shape), rtol=0.01, atol=0.002)


def test_inline_nd_networks_read_as_the_converted_mtlx(tmp_path):
    """The same shader authored in the stage (info:id = ND_*) gives the same surface as the .mtlx."""
    from_mtlx = material_of(mtlx_stage(tmp_path, "surfaces.mtlx", "M_standard"))
    path = tmp_path / "inline.usda"
    stage = ortho_stage(path)
    material = UsdShade.Material.Define(stage, "/Looks/M")
    shader = UsdShade.Shader.Define(stage, "/Looks/M/S")
    shader.CreateIdAttr("ND_standard_surface_surfaceshader")
    shader.CreateInput("base", Sdf.ValueTypeNames.Float).Set(0.5)
    shader.CreateInput("base_color", Sdf.ValueTypeNames.Color3f).Set((0.8, 0.4, 0.2))
    shader.CreateInput("specular", Sdf.ValueTypeNames.Float).Set(0.0)
    material.CreateSurfaceOutput("mtlx").ConnectToSource(shader.CreateOutput("surface", Sdf.ValueTypeNames.Token))
    quad(stage, "/Quad", 1.0, 0.0, material)
    stage.GetRootLayer().Save()
    inline = material_of(path)
    for field in ("diffuse_color", "specular_color", "emissive_color"):
        np.testing.assert_allclose(getattr(inline, field), getattr(from_mtlx, field))
    assert (inline.roughness, inline.metallic, inline.opacity, inline.use_specular_workflow) == (
        from_mtlx.roughness, from_mtlx.metallic, from_mtlx.opacity, from_mtlx.use_specular_workflow)



@pytest.mark.gl
@pytest.mark.parametrize("shader_id, weight, rough", [
    ("ND_standard_surface_surfaceshader", "coat", "coat_roughness"),
    ("ND_open_pbr_surface_surfaceshader", "coat_weight", "coat_roughness"),
    ("ND_gltf_pbr_surfaceshader", "clearcoat", "clearcoat_roughness"),
])
def test_the_coat_is_the_preview_surfaces_clearcoat_lobe(tmp_path, shader_id, weight, rough):
    """A coat weight and roughness become UsdPreviewSurface's clearcoat and clearcoatRoughness (white, as Storm's):
    drawn as the preview surface's second lobe, so the head-on pixel gains the coat's reflectance."""
    path = tmp_path / "coat.usda"
    stage = ortho_stage(path)
    material = UsdShade.Material.Define(stage, "/Looks/M")
    shader = UsdShade.Shader.Define(stage, "/Looks/M/S")
    shader.CreateIdAttr(shader_id)
    shader.CreateInput("base_color", Sdf.ValueTypeNames.Color3f).Set((0.2, 0.3, 0.4))
    shader.CreateInput(weight, Sdf.ValueTypeNames.Float).Set(1.0)
    shader.CreateInput(rough, Sdf.ValueTypeNames.Float).Set(0.25)
    material.CreateSurfaceOutput("mtlx").ConnectToSource(shader.CreateOutput("surface", Sdf.ValueTypeNames.Token))
    quad(stage, "/Quad", 1.0, 0.0, material)
    key = UsdLux.DistantLight.Define(stage, "/Key")
    key.CreateIntensityAttr(1.0)
    key.CreateNormalizeAttr(True)
    stage.GetRootLayer().Save()
    m = material_of(path)
    assert (m.clearcoat, m.clearcoat_roughness) == pytest.approx((1.0, 0.25))
    px = inside(render(tmp_path, path, "forward"))
    want = head_on(m)
    np.testing.assert_allclose(px, np.broadcast_to(want, px.shape), rtol=0.01, atol=0.002)
    uncoated = head_on(replace(m, clearcoat=0.0))
    assert float(np.mean(want - uncoated)) > 0.01  # the coat's lobe shows head-on

def test_standard_surface_mapping_of_emission_transmission_and_specular(tmp_path):
    path = tmp_path / "inline.usda"
    stage = ortho_stage(path)
    material = UsdShade.Material.Define(stage, "/Looks/M")
    shader = UsdShade.Shader.Define(stage, "/Looks/M/S")
    shader.CreateIdAttr("ND_standard_surface_surfaceshader")
    values = {"base_color": (1.0, 1.0, 1.0), "emission": 2.0, "emission_color": (0.1, 0.2, 0.3), "transmission": 0.5,
              "transmission_color": (0.2, 0.4, 0.6), "specular_IOR": 2.0, "specular_roughness": 0.7}
    for name, value in values.items():
        shader.CreateInput(name, Sdf.ValueTypeNames.Color3f if isinstance(value, tuple) else Sdf.ValueTypeNames.Float).Set(value)
    material.CreateSurfaceOutput("mtlx").ConnectToSource(shader.CreateOutput("surface", Sdf.ValueTypeNames.Token))
    quad(stage, "/Quad", 1.0, 0.0, material)
    stage.GetRootLayer().Save()
    m = material_of(path)
    np.testing.assert_allclose(m.diffuse_color, [0.5 / PI] * 3, atol=1e-6)  # base 1 * base_color 1 * (1 - transmission) / pi
    np.testing.assert_allclose(m.emissive_color, [0.2, 0.4, 0.6], atol=1e-6)
    assert m.opacity == pytest.approx(1 - 0.5 * 0.4) and m.blended
    assert m.use_specular_workflow
    np.testing.assert_allclose(m.specular_color, [(1 / 3) ** 2] * 3, atol=1e-6)  # ((2 - 1) / (2 + 1))**2
    assert m.roughness == pytest.approx(0.7)


# --------------------------------------------------------------------------- nodes


def test_an_image_through_multiply_and_add_is_a_texture_with_scale_and_bias(tmp_path):
    ramp = np.zeros((4, 8, 3))
    ramp[..., 0] = np.linspace(0, 1, 8)[None, :]
    ramp[..., 1] = 0.5
    write_png(tmp_path / "ramp.png", ramp)
    m = material_of(mtlx_stage(tmp_path, "graph.mtlx", "M_graph"))
    tex = m.textures["diffuseColor"]
    assert tex.wrap == ("clamp", "mirror") and tex.channels == "rgb"
    from passkit.textures import read_image

    decoded = read_image(str(tmp_path / "ramp.png"), "sRGB").pixels
    np.testing.assert_allclose(tex.texture.pixels, (decoded * 0.5 + np.array([0.1, 0.2, 0.3], np.float32)) / PI, atol=1e-6)
    assert m.roughness == pytest.approx(0.8 * 0.25 + 0.2 * 0.75)  # mix(fg = constant 0.8, bg 0.2, 0.25)
    assert m.metallic == pytest.approx(1.0)  # clamp(1.7) to [0, 1]


@pytest.mark.gl
def test_an_unknown_node_and_a_missing_texture_each_warn_once_and_render(tmp_path, caplog):
    for material, want in (("M_noise", (0.8, 0.8, 0.8)), ("M_missing", (0.25, 0.5, 0.75))):
        path = mtlx_stage(tmp_path, "graph.mtlx", material, name=material)
        caplog.clear()
        with caplog.at_level(logging.WARNING, logger="passkit"):
            px = inside(render(tmp_path, path, "forward", name=material))
        ours = [r.getMessage() for r in caplog.records if r.name == "passkit"]
        assert len(ours) == 1, ours
        assert ("noise" in ours[0] and "nearest constant" in ours[0]) if material == "M_noise" else ("no_such_file.png" in ours[0])
        # the nearest constant: the input's default (0.8 base colour) / the image's default, lit as UsdPreviewSurface
        m = material_of(path)
        np.testing.assert_allclose(m.base_color, np.asarray(want) / PI, atol=1e-6)
        np.testing.assert_allclose(px.mean(axis=0), head_on(m), atol=0.01)


def test_normalmap_bakes_two_in_minus_one_with_its_scale(tmp_path):
    flat = np.full((2, 2, 3), [0.75, 0.5, 1.0])
    file = write_png(tmp_path / "n.png", flat)
    path = tmp_path / "inline.usda"
    stage = ortho_stage(path)
    material = UsdShade.Material.Define(stage, "/Looks/M")
    graph = UsdShade.NodeGraph.Define(stage, "/Looks/M/NG")
    img = UsdShade.Shader.Define(stage, "/Looks/M/NG/img")
    img.CreateIdAttr("ND_image_vector3")
    img.CreateInput("file", Sdf.ValueTypeNames.Asset).Set(str(file))
    nm = UsdShade.Shader.Define(stage, "/Looks/M/NG/nm")
    nm.CreateIdAttr("ND_normalmap_float")
    nm.CreateInput("in", Sdf.ValueTypeNames.Float3).ConnectToSource(img.CreateOutput("out", Sdf.ValueTypeNames.Float3))
    nm.CreateInput("scale", Sdf.ValueTypeNames.Float).Set(0.5)
    out = graph.CreateOutput("n", Sdf.ValueTypeNames.Float3)
    out.ConnectToSource(nm.CreateOutput("out", Sdf.ValueTypeNames.Float3))
    shader = UsdShade.Shader.Define(stage, "/Looks/M/S")
    shader.CreateIdAttr("ND_standard_surface_surfaceshader")
    shader.CreateInput("normal", Sdf.ValueTypeNames.Float3).ConnectToSource(out)
    material.CreateSurfaceOutput("mtlx").ConnectToSource(shader.CreateOutput("surface", Sdf.ValueTypeNames.Token))
    quad(stage, "/Quad", 1.0, 0.0, material)
    stage.GetRootLayer().Save()
    m = material_of(path)
    texel = m.textures["normal"].texture.pixels[0, 0]
    raw = np.round(np.array([0.75, 0.5, 1.0]) * 255) / 255
    np.testing.assert_allclose(texel, [(2 * raw[0] - 1) * 0.5, (2 * raw[1] - 1) * 0.5, 2 * raw[2] - 1], atol=1e-6)


# --------------------------------------------------------------------------- profiles


def _textured_pair(tmp_path: Path) -> tuple[Path, Path]:
    """The same six textures on a UsdPreviewSurface and on a standard_surface (inline ND_image networks)."""
    files = {name: write_png(tmp_path / f"{name}.png", np.full((4, 1100, 3), 0.1 * (i + 1))) for i, name in enumerate(["base", "metal", "rough", "emit", "opacity", "normal"])}
    preview_path, mtlx_path = tmp_path / "preview.usda", tmp_path / "mtlx.usda"
    for path, kind in ((preview_path, "preview"), (mtlx_path, "mtlx")):
        stage = ortho_stage(path)
        material = UsdShade.Material.Define(stage, "/Looks/Heavy")
        shader = UsdShade.Shader.Define(stage, "/Looks/Heavy/S")
        if kind == "preview":
            shader.CreateIdAttr("UsdPreviewSurface")
            names = {"base": "diffuseColor", "metal": "metallic", "rough": "roughness", "emit": "emissiveColor", "opacity": "opacity", "normal": "normal"}
            for key, name in names.items():
                tex = UsdShade.Shader.Define(stage, f"/Looks/Heavy/T_{key}")
                tex.CreateIdAttr("UsdUVTexture")
                tex.CreateInput("file", Sdf.ValueTypeNames.Asset).Set(str(files[key]))
                if key == "normal":
                    tex.CreateInput("scale", Sdf.ValueTypeNames.Float4).Set((2, 2, 2, 1))
                    tex.CreateInput("bias", Sdf.ValueTypeNames.Float4).Set((-1, -1, -1, 0))
                colour = name in ("diffuseColor", "emissiveColor", "normal")
                out = tex.CreateOutput("rgb" if colour else "r", Sdf.ValueTypeNames.Float3 if colour else Sdf.ValueTypeNames.Float)
                shader.CreateInput(name, Sdf.ValueTypeNames.Color3f if colour else Sdf.ValueTypeNames.Float).ConnectToSource(out)
            material.CreateSurfaceOutput().ConnectToSource(shader.CreateOutput("surface", Sdf.ValueTypeNames.Token))
        else:
            shader.CreateIdAttr("ND_standard_surface_surfaceshader")
            names = {"base": "base_color", "metal": "metalness", "rough": "specular_roughness", "emit": "emission_color", "opacity": "opacity", "normal": "normal"}
            shader.CreateInput("emission", Sdf.ValueTypeNames.Float).Set(1.0)
            for key, name in names.items():
                node_type = {"metal": "float", "rough": "float", "normal": "vector3"}.get(key, "color3")
                img = UsdShade.Shader.Define(stage, f"/Looks/Heavy/I_{key}")
                img.CreateIdAttr(f"ND_image_{node_type}")
                img.CreateInput("file", Sdf.ValueTypeNames.Asset).Set(str(files[key]))
                sdf = {"float": Sdf.ValueTypeNames.Float, "vector3": Sdf.ValueTypeNames.Float3, "color3": Sdf.ValueTypeNames.Color3f}[node_type]
                out = img.CreateOutput("out", sdf)
                if key == "normal":
                    nm = UsdShade.Shader.Define(stage, "/Looks/Heavy/NM")
                    nm.CreateIdAttr("ND_normalmap_float")
                    nm.CreateInput("in", sdf).ConnectToSource(out)
                    out = nm.CreateOutput("out", sdf)
                shader.CreateInput(name, sdf).ConnectToSource(out)
            material.CreateSurfaceOutput("mtlx").ConnectToSource(shader.CreateOutput("surface", Sdf.ValueTypeNames.Token))
        quad(stage, "/Plane", 1.8, 0.0, material)
        stage.GetRootLayer().Save()
    return preview_path, mtlx_path


@pytest.mark.slow
def test_check_reports_a_materialx_material_over_the_profile_as_a_usdpreviewsurface(tmp_path):
    """Six textures of 1100 x 4 under 4 texture units and max_texture_size 1024: `passkit check` says the same for both
    (OpenUSD's own validators, which check also runs, differ: they are left out)."""
    preview_path, mtlx_path = _textured_pair(tmp_path)
    profile = tiny_profile(tmp_path, 16, 16, inherits="iphone4s", extra="[caps]\nmax_texture_units = 4\nmax_texture_size = 1024")
    outputs = []
    for path in (preview_path, mtlx_path):
        proc = subprocess.run([sys.executable, "-m", "passkit", "check", str(path), "--profile", str(profile), "--pipeline", "lpp"], capture_output=True, text=True)
        ours = [ln for ln in proc.stderr.replace(str(path), "STAGE").splitlines() if "usdShadeValidators" not in ln]
        outputs.append((proc.returncode, proc.stdout.replace(str(path), "STAGE"), sorted(ours)))
    assert outputs[0] == outputs[1]
    assert outputs[1][0] == 0 and "ok: pipeline 'lpp'" in outputs[1][1]
    assert sum("larger than the profile's max_texture_size 1024" in ln for ln in outputs[1][2]) == 6, outputs[1]


def test_an_internal_reference_beside_mtlx_arcs_does_not_stop_the_conversion(tmp_path, capfd):
    """A layer whose arcs include an internal reference (an empty asset path) has its .mtlx arcs repointed before
    the stage opens: OpenUSD never reports the .mtlx arc as failing."""
    path = mtlx_stage(tmp_path, "surfaces.mtlx", "M_openpbr")
    layer = Sdf.Layer.FindOrOpen(str(path))
    Sdf.CreatePrimInLayer(layer, "/Other").referenceList.Prepend(Sdf.Reference("", "/Looks"))
    layer.Save()
    del layer
    capfd.readouterr()
    stage = open_stage(path)
    assert "Cannot determine file format" not in capfd.readouterr().err
    assert stage.GetCompositionErrors() == []
    np.testing.assert_allclose(MaterialReader().for_prim(stage.GetPrimAtPath("/Quad")).diffuse_color, np.array([0.2, 0.5, 0.3]) / PI, atol=1e-6)


def test_a_geompropvalue_base_colour_is_drawn_per_vertex(tmp_path):
    """base_color from a primvar (base 1, the default): the display-colour path, per vertex, as authored (no 1/pi)."""
    path = tmp_path / "primvar.usda"
    stage = ortho_stage(path)
    material = UsdShade.Material.Define(stage, "/Looks/M")
    reader = UsdShade.Shader.Define(stage, "/Looks/M/pv")
    reader.CreateIdAttr("ND_geompropvalue_color3")
    reader.CreateInput("geomprop", Sdf.ValueTypeNames.String).Set("tint")
    shader = UsdShade.Shader.Define(stage, "/Looks/M/S")
    shader.CreateIdAttr("ND_standard_surface_surfaceshader")
    shader.CreateInput("base_color", Sdf.ValueTypeNames.Color3f).ConnectToSource(reader.CreateOutput("out", Sdf.ValueTypeNames.Color3f))
    material.CreateSurfaceOutput("mtlx").ConnectToSource(shader.CreateOutput("surface", Sdf.ValueTypeNames.Token))
    mesh = quad(stage, "/Quad", 1.0, 0.0, material)
    from pxr import UsdGeom

    UsdGeom.PrimvarsAPI(mesh).CreatePrimvar("tint", Sdf.ValueTypeNames.Color3fArray, UsdGeom.Tokens.vertex).Set([(1, 0, 0), (0, 1, 0), (0, 0, 1), (1, 1, 1)])
    stage.GetRootLayer().Save()
    m = material_of(path)
    assert m.primvars == {"diffuseColor": "tint"}
    np.testing.assert_allclose(m.base_color, [0.5, 0.5, 0.5], atol=1e-6)  # the constant is the mean


# --------------------------------------------------------------------------- a textured chess piece against Storm

KNIGHT = DATA / "knight"
THUMB = 128


def _render_knight(tmp_path: Path, variant: str | None = None, folder: Path = KNIGHT) -> tuple[np.ndarray, np.ndarray]:
    """(display RGB over black, coverage) of the Knight through the thumbnail camera, as the conformance harness renders it."""
    import OpenImageIO as oiio

    import passkit

    stage = folder / "thumbnail.usda"
    if variant is not None:
        stage = tmp_path / f"knight_{variant}.usda"
        stage.write_text(f'#usda 1.0\n(\n    subLayers = [@{KNIGHT / "thumbnail.usda"}@]\n)\nover "Knight" (\n    variants = {{ string shadingVariant = "{variant}" }}\n)\n{{\n}}\n')
    out = tmp_path / f"knight_{variant}.exr"
    profile = tiny_profile(tmp_path, THUMB, THUMB, inherits="desktop")
    passkit.render(str(stage), str(out), profile=str(profile), pipeline="forward", camera="/ThumbnailGenerator/MainCamera",
                   overrides={"scene.default_light": "on"}, aovs=["backbuffer", "depth"], times=[0.0])
    buf = oiio.ImageBuf(str(out))
    names = list(buf.spec().channelnames)
    px = buf.get_pixels(oiio.FLOAT).reshape(THUMB, THUMB, -1)
    rgb = np.clip(np.stack([px[..., names.index(f"backbuffer.{c}")] for c in "RGB"], -1), 0, 1)
    coverage = px[..., names.index("depth.Z")] < 1.0
    return rgb * coverage[..., None], coverage


@pytest.mark.gl
def test_the_textured_knight_is_within_a_flip_bound_of_storms_thumbnail_and_its_variants_differ(tmp_path):
    """The Knight's Black look (marble base colour, roughness and normal maps from its .mtlx) against Storm's
    thumbnail (FLIP 0.031 here when written, 0.353 without its .mtlx: the display-colour fallback), and its White
    variant: Storm's two looks differ by their base colour textures, whose means are 0.03 and 0.19."""
    import OpenImageIO as oiio

    from passkit.matrix import compare
    from passkit.matrix.spec import Tolerance

    black, coverage = _render_knight(tmp_path)
    thumb = oiio.ImageBuf(str(KNIGHT / "thumbnails" / "Knight.png")).get_pixels(oiio.FLOAT)
    storm = np.clip(thumb[..., :3], 0, 1)  # associated alpha: already over black
    alpha = thumb[..., 3]
    iou = np.logical_and(coverage, alpha >= 0.5).sum() / np.logical_or(coverage, alpha >= 0.5).sum()
    assert iou > 0.97
    flip = compare.compare(black.astype(np.float32), storm.astype(np.float32), Tolerance()).flip_mean
    assert flip < 0.06, flip
    bare = tmp_path / "bare"
    shutil.copytree(KNIGHT, bare)
    (bare / "Knight_mat.mtlx").unlink()  # the look as usd-core showed it without a .mtlx reader
    fallback, _ = _render_knight(tmp_path, folder=bare)
    assert compare.compare(fallback.astype(np.float32), storm.astype(np.float32), Tolerance()).flip_mean > 4 * flip
    white, _ = _render_knight(tmp_path, "White")
    lum = lambda im: float((im[coverage] @ [0.2126, 0.7152, 0.0722]).mean())  # noqa: E731
    assert lum(white) > 2 * lum(black)  # 0.227 and 0.086 when written


def test_tiledimage_is_a_repeating_linear_texture_with_its_tiling_as_the_st_affine(tmp_path):
    file = write_png(tmp_path / "lin.png", np.full((2, 2, 3), 0.5))
    path = tmp_path / "tiled.usda"
    stage = ortho_stage(path)
    material = UsdShade.Material.Define(stage, "/Looks/M")
    img = UsdShade.Shader.Define(stage, "/Looks/M/img")
    img.CreateIdAttr("ND_tiledimage_color3")
    file_input = img.CreateInput("file", Sdf.ValueTypeNames.Asset)
    file_input.Set(str(file))
    file_input.GetAttr().SetColorSpace("lin_rec709")
    img.CreateInput("uvtiling", Sdf.ValueTypeNames.Float2).Set((3.0, 2.0))
    img.CreateInput("uvoffset", Sdf.ValueTypeNames.Float2).Set((0.5, 0.25))
    shader = UsdShade.Shader.Define(stage, "/Looks/M/S")
    shader.CreateIdAttr("ND_open_pbr_surface_surfaceshader")
    shader.CreateInput("base_color", Sdf.ValueTypeNames.Color3f).ConnectToSource(img.CreateOutput("out", Sdf.ValueTypeNames.Color3f))
    material.CreateSurfaceOutput("mtlx").ConnectToSource(shader.CreateOutput("surface", Sdf.ValueTypeNames.Token))
    quad(stage, "/Quad", 1.0, 0.0, material)
    stage.GetRootLayer().Save()
    tex = material_of(path).textures["diffuseColor"]
    assert tex.wrap == ("repeat", "repeat")
    np.testing.assert_allclose(tex.st, [[3.0, 0.0, -0.5], [0.0, 2.0, -0.25]])  # st * uvtiling - uvoffset
    np.testing.assert_allclose(tex.texture.pixels, np.round(0.5 * 255) / 255 / PI, atol=1e-6)  # linear: not decoded from sRGB


@pytest.mark.gl
def test_save_modified_writes_the_converted_materials(tmp_path):
    import passkit
    from pxr import Usd

    path = mtlx_stage(tmp_path, "surfaces.mtlx", "M_gltf")
    saved = tmp_path / "saved.usda"
    passkit.render(str(path), str(tmp_path / "o.png"), profile=str(tiny_profile(tmp_path, 32, 32)), camera="/Cam", save_modified=str(saved))
    text = saved.read_text()
    assert ".mtlx" not in text and "ND_gltf_pbr_surfaceshader" in text
    stage = Usd.Stage.Open(str(saved))  # composes on its own, without passkit
    assert UsdShade.MaterialBindingAPI(stage.GetPrimAtPath("/Quad")).ComputeBoundMaterial()[0].GetPath() == Sdf.Path("/Looks/M_gltf")
    assert "surfaces.mtlx" in path.read_text()  # the input stays as it was


@pytest.mark.slow
def test_mtlx_bench_quick(tmp_path):
    import json

    root = Path(__file__).resolve().parents[1]
    subprocess.run([sys.executable, str(root / "benchmarks" / "mtlx_bench.py"), "--quick", "--out", str(tmp_path)], check=True, capture_output=True)
    cases = json.loads((tmp_path / "mtlx_bench.json").read_text())["cases"]
    assert cases["with conversion"]["materialx_imported"] and cases["with conversion"]["composition_errors"] == 0
    assert cases["no conversion"]["composition_errors"] > 0 and not cases["no conversion"]["materialx_imported"]
    assert not cases["plain stage, open_stage"]["materialx_imported"]
    assert all(c["median_ms"] > 0 for c in cases.values())


@pytest.mark.slow
def test_check_leaves_out_the_findings_that_only_usd_core_without_usdmtlx_makes(tmp_path):
    """No MissingReferenceValidator finding for the converted layer, no ShaderSdrCompliance one for ND_* ids;
    a finding of the same validators about anything else still comes through."""
    from passkit.core.scene.mtlx.compose import mtlx_artifact

    proc = subprocess.run([sys.executable, "-m", "passkit", "check", str(KNIGHT / "Knight.usd")], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert "anon:" not in proc.stderr and "shaderId 'ND_" not in proc.stderr
    assert not mtlx_artifact("usdShadeValidators:ShaderSdrCompliance", "shaderId 'MyShader' specified on shader prim </S> not found in sdrRegistry.")
    assert not mtlx_artifact("usdUtilsValidators:MissingReferenceValidator", "Found unresolvable external dependency '/tmp/missing.usda'.")


def test_odd_networks_warn_and_fall_back_never_crash(tmp_path, caplog):
    path = mtlx_stage(tmp_path, "odd.mtlx", "M")
    with caplog.at_level(logging.WARNING, logger="passkit"):
        m = material_of(path)
    np.testing.assert_allclose(m.emissive_color, [0.0, 0.0, 0.0])  # emission 0 (the default) times the combine
    np.testing.assert_allclose(m.base_color, np.array([0.8, 0.8, 0.8]) / PI, atol=1e-6)  # the custom node: the input's default
    ours = [r.getMessage() for r in caplog.records if r.name == "passkit"]
    assert any("/Looks/M/NG_a/t" in w and "ND_mything_color3" in w for w in ours), ours
    assert not any("Traceback" in w for w in ours)
    # the unknown shader's material has no surface: the display-colour fallback
    stage = open_stage(path)
    shader = UsdShade.Material(stage.GetPrimAtPath("/Looks/MU")).ComputeSurfaceSource("mtlx")[0]
    assert not shader


def test_separate_and_combine_of_constants_are_a_constant(tmp_path):
    from passkit.core.scene.mtlx.surface import Const, _Graph

    path = mtlx_stage(tmp_path, "odd.mtlx", "M")
    stage = open_stage(path)
    shader = UsdShade.Shader(stage.GetPrimAtPath("/Looks/M/ND_standard_surface_surfaceshader"))
    value = _Graph(MaterialReader(), shader, "/Looks/M").input(shader, "emission_color", (1.0, 1.0, 1.0))
    assert isinstance(value, Const)
    np.testing.assert_allclose(value.v, [0.7, 0.6, 0.5])


def test_subsurface_is_drawn_as_diffuse_of_its_colour(tmp_path):
    path = tmp_path / "sss.usda"
    stage = ortho_stage(path)
    material = UsdShade.Material.Define(stage, "/Looks/M")
    shader = UsdShade.Shader.Define(stage, "/Looks/M/S")
    shader.CreateIdAttr("ND_standard_surface_surfaceshader")
    shader.CreateInput("base_color", Sdf.ValueTypeNames.Color3f).Set((0.2, 0.2, 0.2))
    shader.CreateInput("subsurface", Sdf.ValueTypeNames.Float).Set(0.25)
    shader.CreateInput("subsurface_color", Sdf.ValueTypeNames.Color3f).Set((1.0, 0.6, 0.2))
    material.CreateSurfaceOutput("mtlx").ConnectToSource(shader.CreateOutput("surface", Sdf.ValueTypeNames.Token))
    quad(stage, "/Quad", 1.0, 0.0, material)
    stage.GetRootLayer().Save()
    np.testing.assert_allclose(material_of(path).base_color, np.array([0.2 * 0.75 + 0.25, 0.2 * 0.75 + 0.15, 0.2 * 0.75 + 0.05]) / PI, atol=1e-6)


def test_gltf_texture_nodes_feed_gltf_pbr(tmp_path):
    """gltf_colorimage's colour times its factor, gltf_image's factor, gltf_normalmap's 2 * in - 1."""
    colour = write_png(tmp_path / "c.png", np.full((2, 2, 3), [0.5, 0.5, 0.5]))
    normal = write_png(tmp_path / "n.png", np.full((2, 2, 3), [0.5, 0.5, 1.0]))
    path = tmp_path / "gltf.usda"
    stage = ortho_stage(path)
    material = UsdShade.Material.Define(stage, "/Looks/M")
    shader = UsdShade.Shader.Define(stage, "/Looks/M/S")
    shader.CreateIdAttr("ND_gltf_pbr_surfaceshader")
    ci = UsdShade.Shader.Define(stage, "/Looks/M/ci")
    ci.CreateIdAttr("ND_gltf_colorimage")
    ci.CreateInput("file", Sdf.ValueTypeNames.Asset).Set(str(colour))
    ci.CreateInput("color", Sdf.ValueTypeNames.Color4f).Set((0.5, 1.0, 1.0, 1.0))
    shader.CreateInput("base_color", Sdf.ValueTypeNames.Color3f).ConnectToSource(ci.CreateOutput("outcolor", Sdf.ValueTypeNames.Color3f))
    gi = UsdShade.Shader.Define(stage, "/Looks/M/gi")
    gi.CreateIdAttr("ND_gltf_image_float_float_1_0")
    gi.CreateInput("file", Sdf.ValueTypeNames.Asset).Set(str(colour))
    gi.CreateInput("factor", Sdf.ValueTypeNames.Float).Set(0.5)
    shader.CreateInput("roughness", Sdf.ValueTypeNames.Float).ConnectToSource(gi.CreateOutput("out", Sdf.ValueTypeNames.Float))
    nm = UsdShade.Shader.Define(stage, "/Looks/M/nm")
    nm.CreateIdAttr("ND_gltf_normalmap_vector3_1_0")
    nm.CreateInput("file", Sdf.ValueTypeNames.Asset).Set(str(normal))
    shader.CreateInput("normal", Sdf.ValueTypeNames.Float3).ConnectToSource(nm.CreateOutput("out", Sdf.ValueTypeNames.Float3))
    shader.CreateInput("metallic", Sdf.ValueTypeNames.Float).Set(0.0)
    material.CreateSurfaceOutput("mtlx").ConnectToSource(shader.CreateOutput("surface", Sdf.ValueTypeNames.Token))
    quad(stage, "/Quad", 1.0, 0.0, material)
    stage.GetRootLayer().Save()
    m = material_of(path)
    grey = np.round(0.5 * 255) / 255  # raw: no colour space authored
    np.testing.assert_allclose(m.textures["diffuseColor"].texture.pixels[0, 0], np.array([grey * 0.5, grey, grey]) / PI, atol=1e-6)
    assert m.roughness == pytest.approx(grey * 0.5, abs=1e-6)
    np.testing.assert_allclose(m.textures["normal"].texture.pixels[0, 0], [2 * grey - 1, 2 * grey - 1, 1.0], atol=1e-6)


def test_without_materialx_installed_the_mtlx_is_one_warning(tmp_path):
    path = mtlx_stage(tmp_path, "surfaces.mtlx", "M_standard")
    code = ("import sys, logging; sys.modules['MaterialX'] = None; logging.basicConfig(format='%(message)s')\n"
            f"from passkit.core.scene.stage_file import open_stage; s = open_stage({str(path)!r}); print(len(s.GetCompositionErrors()))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "0"
    lines = [ln for ln in proc.stderr.splitlines() if "surfaces.mtlx" in ln]
    assert len(lines) == 1 and "pip install 'materialx>=1.39'" in lines[0], proc.stderr
