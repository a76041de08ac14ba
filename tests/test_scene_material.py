"""Materials: UsdPreviewSurface reading, textures, workflows, fallbacks."""

from __future__ import annotations

import logging
import shutil
from pathlib import Path

import numpy as np
import pytest

from passkit.core.scene.extract import extract_scene
from passkit.core.scene.material import srgb_to_linear
from passkit.surface_model import glossiness_from_roughness
from passkit.core.scene.stage_file import open_stage

PS = Path(__file__).parent / "data" / "openusd_previewsurface"


def test_glossiness_from_roughness():
    assert glossiness_from_roughness(1.0) == 1.0  # 2/1 - 2 = 0, clamped to 1
    assert glossiness_from_roughness(0.5) == pytest.approx(30.0)  # 2/0.0625 - 2
    assert glossiness_from_roughness(0.0) == 2048.0
    assert glossiness_from_roughness(0.2) == pytest.approx(1248.0)  # 2 / 0.0016 - 2
    assert glossiness_from_roughness(0.1) == 2048.0  # 19998, clamped
    assert glossiness_from_roughness(0.3) == pytest.approx(2 / 0.3**4 - 2)
    r = np.linspace(0.2, 1, 9)
    g = [glossiness_from_roughness(x) for x in r]
    assert all(a >= b for a, b in zip(g, g[1:]))


def test_srgb_decode():
    assert srgb_to_linear(np.array([0.0, 1.0]))[1] == pytest.approx(1.0)
    assert srgb_to_linear(np.array([0.5]))[0] == pytest.approx(0.2140, abs=1e-4)


def test_texture_through_material_interface():
    scene = extract_scene(open_stage(PS / "testPreviewSurfaceTexture.usda"))
    mat = scene.meshes[0].parts[0].material
    tex = mat.textures["diffuseColor"].texture
    assert tex.path.endswith("grid.png")  # the interface input, not grid_1.png
    assert tex.pixels.shape == (512, 512, 4) and tex.pixels.dtype == np.float32
    assert mat.roughness == pytest.approx(0.8)  # connected to the material's inputs:roughness
    assert mat.glossiness == pytest.approx(glossiness_from_roughness(0.8))
    mean = tex.pixels[..., :3].reshape(-1, 3).astype(np.float64).mean(axis=0)
    assert np.allclose(mat.base_color, mean, atol=1e-6)  # the constant of a textured input: its mean
    assert np.allclose(mat.diffuse_color, mean, atol=1e-6)  # metallic 0
    assert np.allclose(mat.specular_color, 0.04)
    assert scene.meshes[0].uvs is not None


def test_texture_rows_bottom_first_and_srgb(tmp_path):
    import OpenImageIO as oiio

    raw = oiio.ImageBuf(str(PS / "texSRGB.png")).get_pixels(oiio.FLOAT)
    scene = extract_scene(open_stage(PS / "testPreviewSurfaceSourceColorSpace.usda"))
    mats = {m.path.rsplit("/", 1)[-1]: m for mesh in scene.meshes for m in (p.material for p in mesh.parts)}
    srgb = mats["Material2"].textures["diffuseColor"].texture.pixels
    assert np.allclose(srgb[0], srgb_to_linear(raw[-1]), atol=1e-6)  # row 0 = bottom row, decoded
    raw_lin = oiio.ImageBuf(str(PS / "texLinear.png")).get_pixels(oiio.FLOAT)
    lin = mats["Material1"].textures["diffuseColor"].texture.pixels
    assert np.allclose(lin[::-1], raw_lin)  # sourceColorSpace = raw: not decoded


def test_auto_color_space_decodes_8bit(tmp_path):
    text = (PS / "testPreviewSurfaceSourceColorSpace.usda").read_text().replace('"raw"', '"auto"')
    shutil.copy(PS / "texLinear.png", tmp_path)
    shutil.copy(PS / "texSRGB.png", tmp_path)
    (tmp_path / "s.usda").write_text(text)
    import OpenImageIO as oiio

    raw_lin = oiio.ImageBuf(str(PS / "texLinear.png")).get_pixels(oiio.FLOAT)
    scene = extract_scene(open_stage(tmp_path / "s.usda"))
    mat = next(p.material for m in scene.meshes for p in m.parts if p.material.path.endswith("Material1"))
    assert np.allclose(mat.textures["diffuseColor"].texture.pixels[::-1], srgb_to_linear(raw_lin), atol=1e-6)


def test_specular_workflow_scene():
    scene = extract_scene(open_stage(PS / "testPreviewSurfaceSpecular.usda"))
    mats = [p.material for m in scene.meshes for p in m.parts]
    assert len(mats) == 10
    for i, mat in enumerate(sorted(mats, key=lambda m: m.path)):
        assert np.allclose(mat.diffuse_color, [1, 0, 0])  # inherited from the class shader
        assert np.allclose(mat.specular_color, [1, 0, 0])  # useSpecularWorkflow = 1
        assert mat.roughness == pytest.approx(i / 10, abs=1e-6)


METALLIC = """#usda 1.0
def Material "M"
{
    token outputs:surface.connect = </M/S.outputs:surface>
    def Shader "S"
    {
        uniform token info:id = "UsdPreviewSurface"
        color3f inputs:diffuseColor = (1, 0.5, 0)
        float inputs:metallic = %s
        color3f inputs:specularColor = (0, 0, 1)
        color3f inputs:emissiveColor = (0.1, 0.2, 0.3)
        float inputs:opacity = 0.5
        token outputs:surface
    }
}
def Mesh "Tri" (prepend apiSchemas = ["MaterialBindingAPI"])
{
    int[] faceVertexCounts = [3]
    int[] faceVertexIndices = [0, 1, 2]
    point3f[] points = [(0,0,0), (1,0,0), (0,1,0)]
    rel material:binding = </M>
}
"""


@pytest.mark.parametrize("metallic", [0.0, 0.25, 1.0])
def test_metallic_workflow(tmp_path, metallic):
    (tmp_path / "m.usda").write_text(METALLIC % metallic)
    mat = extract_scene(open_stage(tmp_path / "m.usda")).meshes[0].parts[0].material
    base = np.array([1, 0.5, 0])
    spec = 1 + (base - 1) * metallic  # Storm: F0 = mix(R^2 spec, spec, m), F90 = spec, R^2 = 0.04 at ior 1.5
    assert np.allclose(mat.specular_color, 0.04 * spec + (spec - 0.04 * spec) * metallic)  # specularColor ignored
    assert np.allclose(mat.f90, spec)
    assert np.allclose(mat.diffuse_color, base * (1 - metallic))
    assert np.allclose(mat.emissive_color, [0.1, 0.2, 0.3])
    assert mat.opacity == pytest.approx(0.5)
    assert mat.roughness == 0.5  # UsdPreviewSurface default


def test_missing_texture_warns_once_and_uses_fallback(caplog):
    with caplog.at_level(logging.WARNING, logger="passkit"):
        scene = extract_scene(open_stage(PS / "testPreviewSurfaceTextureFallback.usda"))
    mat = scene.meshes[0].parts[0].material
    assert "diffuseColor" not in mat.textures
    assert np.allclose(mat.diffuse_color, [0, 0, 1])  # the UsdUVTexture fallback
    msgs = [r.getMessage() for r in caplog.records if "somethingWrong.jpg" in r.getMessage()]
    assert len(msgs) == 1


def test_missing_texture_shared_by_many_meshes_warns_once(tmp_path, caplog):
    body = "".join(
        f'''def Mesh "T{i}" (prepend apiSchemas = ["MaterialBindingAPI"])
{{
    int[] faceVertexCounts = [3]
    int[] faceVertexIndices = [0, 1, 2]
    point3f[] points = [(0,0,0), (1,0,0), (0,1,0)]
    rel material:binding = </M{i % 2}>
}}
''' for i in range(4))
    mats = "".join(f'''def Material "M{k}"
{{
    token outputs:surface.connect = </M{k}/S.outputs:surface>
    def Shader "S"
    {{
        uniform token info:id = "UsdPreviewSurface"
        color3f inputs:diffuseColor = (0.5, 0.5, 0.5)
        color3f inputs:diffuseColor.connect = </M{k}/T.outputs:rgb>
        token outputs:surface
    }}
    def Shader "T"
    {{
        uniform token info:id = "UsdUVTexture"
        asset inputs:file = @gone.png@
        float3 outputs:rgb
    }}
}}
''' for k in range(2))
    (tmp_path / "s.usda").write_text("#usda 1.0\n" + mats + body)
    with caplog.at_level(logging.WARNING, logger="passkit"):
        scene = extract_scene(open_stage(tmp_path / "s.usda"))
    assert len([r for r in caplog.records if "gone.png" in r.getMessage()]) == 1
    # no UsdUVTexture fallback authored: the UsdPreviewSurface default
    assert np.allclose(scene.meshes[0].parts[0].material.diffuse_color, 0.18)


def test_unbound_mesh_display_color_fallback():
    """No material: Storm's fallback surface, usdrecord's default material (0.5 grey, specular 0.1 of exponent 32, ambient 0.004)."""
    scene = extract_scene(open_stage(Path(__file__).parent / "data" / "openusd_skel_bake" / "lbs.usda"))
    for m in scene.meshes:
        material = m.parts[0].material
        assert material.model == "simple" and np.allclose(material.diffuse_color, 0.5)
        assert np.allclose(material.specular_color, 0.1) and material.glossiness == 32.0
        assert np.allclose(material.emissive_color, (0.01 + 0.01) * 0.2)


def test_texture_outputs_map_to_stored_channels():
    from passkit.core.scene.material import _swizzle

    assert _swizzle("rgb", 3, scalar=False) == "rgb" and _swizzle("rgb", 4, scalar=False) == "rgb"
    assert _swizzle("rgb", 1, scalar=False) == "rrr"  # a grey image read as a colour
    assert _swizzle("g", 1, scalar=True) == "r"  # every colour channel of a grey image is its one channel
    assert _swizzle("a", 2, scalar=True) == "g"  # grey + alpha: alpha is stored second
    assert _swizzle("a", 3, scalar=True) is None  # no alpha: the input takes UsdUVTexture's 1
    assert _swizzle("b", 4, scalar=False) == "bbb"  # a float output driving a colour input
    assert _swizzle("rgba", 4, scalar=True) == "r"
