"""Texture reads as Storm resolves them: the black wrap as a transparent black border, sourceColorSpace auto,
and a UsdUVTexture whose st connects to nothing (read at st = (0, 0))."""

from __future__ import annotations

import numpy as np
import OpenImageIO as oiio
import pytest
from pxr import Sdf, Usd, UsdGeom, UsdShade

from passkit.core.scene.extract import extract_scene
from passkit.textures import sample
from passkit.model import Texture, TextureInput
from passkit.core.scene.stage_file import open_stage
from passkit.textures import auto_is_srgb, png_gamma, read_image


def tex(pixels, wrap=("black", "black")) -> TextureInput:
    return TextureInput(texture=Texture(path="t", pixels=np.asarray(pixels, np.float32)), channels="rgb", wrap=wrap)


def test_black_border_hand_cases():
    """A 2 x 2 image: at a corner the bilinear footprint holds one texel of four; a texel centre reads the texel;
    half a texel outside reads 0; the border fades linearly over the outer half texel."""
    px = np.zeros((2, 2, 3))
    px[0, 0] = (0.8, 0.4, 0.2)  # bottom-left (row 0 is the bottom)
    t = tex(px)
    np.testing.assert_allclose(sample(t, np.array([[0.0, 0.0]]))[0], 0.25 * px[0, 0])
    np.testing.assert_allclose(sample(t, np.array([[0.25, 0.25]]))[0], px[0, 0])  # the texel's centre
    np.testing.assert_allclose(sample(t, np.array([[-0.25, 0.25]]))[0], 0.0)  # half a texel outside
    np.testing.assert_allclose(sample(t, np.array([[-0.125, 0.25]]))[0], 0.25 * px[0, 0])  # a quarter texel outside: 1/4
    # clamp and repeat at the corner: the edge texel, the mean of the four corners
    np.testing.assert_allclose(sample(tex(px, ("clamp", "clamp")), np.array([[0.0, 0.0]]))[0], px[0, 0])
    np.testing.assert_allclose(sample(tex(px, ("repeat", "repeat")), np.array([[0.0, 0.0]]))[0], px.reshape(-1, 3).mean(0))
    # black on one axis only: the other clamps
    np.testing.assert_allclose(sample(tex(px, ("black", "clamp")), np.array([[0.0, 0.0]]))[0], 0.5 * px[0, 0])


@pytest.mark.parametrize(
    "channels, eight_bit, gamma, srgb",
    [(3, True, 0.0, True), (4, True, 0.0, True), (1, True, 0.0, False), (2, True, 0.0, False), (3, False, 0.0, False),
     (3, True, 1.0, False), (1, True, 2.2, True), (3, True, 1.8, True)],
    ids=["rgb8", "rgba8", "grey8", "grey-alpha8", "rgb16", "png-linear", "png-srgb-grey", "png-other-gamma"],
)
def test_auto_colour_space_as_hio(channels, eight_bit, gamma, srgb):
    assert auto_is_srgb(channels, eight_bit, gamma) is srgb


def write(path, pixels, fmt, **attributes):
    spec = oiio.ImageSpec(pixels.shape[1], pixels.shape[0], pixels.shape[2], fmt)
    for k, v in attributes.items():
        spec.attribute(k, v)
    out = oiio.ImageOutput.create(str(path))
    out.open(str(path), spec)
    out.write_image(pixels)
    out.close()
    return str(path)


def test_auto_reads_a_grey_8_bit_map_raw_and_a_colour_one_decoded(tmp_path):
    grey = read_image(write(tmp_path / "g.png", np.full((2, 2, 1), 128, np.uint8), oiio.UINT8))
    colour = read_image(write(tmp_path / "c.png", np.full((2, 2, 3), 128, np.uint8), oiio.UINT8))
    assert grey.pixels[0, 0, 0] == pytest.approx(128 / 255, abs=1e-6)  # raw
    assert colour.pixels[0, 0, 0] == pytest.approx(((128 / 255 + 0.055) / 1.055) ** 2.4, abs=1e-5)  # sRGB decoded
    linear = read_image(write(tmp_path / "l.png", np.full((2, 2, 3), 128, np.uint8), oiio.UINT8, **{"oiio:ColorSpace": "linear", "oiio:Gamma": 1.0}))
    spec = oiio.ImageBuf(str(tmp_path / "l.png")).spec()
    assert png_gamma(spec) == pytest.approx(1.0)
    assert linear.pixels[0, 0, 0] == pytest.approx(128 / 255, abs=1e-6)  # the gAMA chunk says linear


def test_an_st_less_texture_reads_its_corner_through_the_border(tmp_path):
    image = np.zeros((4, 4, 3), np.uint8)
    image[3, 0] = (200, 100, 50)  # top row in the file = the bottom row passkit (and GL) sample at v = 0
    png = write(tmp_path / "t.png", image, oiio.UINT8)
    path = tmp_path / "s.usda"
    stage = Usd.Stage.CreateNew(str(path))
    mesh = UsdGeom.Mesh.Define(stage, "/Quad")
    mesh.CreatePointsAttr([(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)])
    mesh.CreateFaceVertexCountsAttr([4])
    mesh.CreateFaceVertexIndicesAttr([0, 1, 2, 3])
    UsdGeom.PrimvarsAPI(mesh).CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.vertex).Set([(0, 0), (1, 0), (1, 1), (0, 1)])
    material = UsdShade.Material.Define(stage, "/M")
    shader = UsdShade.Shader.Define(stage, "/M/S")
    shader.CreateIdAttr("UsdPreviewSurface")
    texture = UsdShade.Shader.Define(stage, "/M/T")
    texture.CreateIdAttr("UsdUVTexture")
    texture.CreateInput("file", Sdf.ValueTypeNames.Asset).Set(png)
    texture.CreateInput("st", Sdf.ValueTypeNames.Float2).Set((0.5, 0.5))  # a value, no connection: Storm ignores it
    shader.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).ConnectToSource(texture.ConnectableAPI(), "rgb")
    material.CreateSurfaceOutput().ConnectToSource(shader.ConnectableAPI(), "surface")
    UsdShade.MaterialBindingAPI.Apply(mesh.GetPrim()).Bind(material)
    stage.GetRootLayer().Save()
    m = extract_scene(open_stage(path)).meshes[0].parts[0].material
    assert "diffuseColor" not in m.textures  # a constant
    corner = ((np.array([200, 100, 50]) / 255 + 0.055) / 1.055) ** 2.4
    np.testing.assert_allclose(m.base_color, 0.25 * corner, rtol=1e-4)
