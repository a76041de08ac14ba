"""Lights: colours, directions, positions, ranges, dome ambient, shadows, unsupported types."""

from __future__ import annotations

import logging
import math

import numpy as np
import pytest
from pxr import UsdLux

from passkit.core.scene.extract import extract_scene
from passkit.core.scene.stage_file import open_stage


def lights_of(tmp_path, body, up="Y", mpu=1.0):
    path = tmp_path / "l.usda"
    path.write_text(f'#usda 1.0\n(\n    upAxis = "{up}"\n    metersPerUnit = {mpu}\n)\n' + body)
    return extract_scene(open_stage(path))


def by_name(scene):
    return {l.path.rsplit("/", 1)[-1]: l for l in scene.lights}


def test_distant_light_colour_and_direction(tmp_path):
    body = """
def DistantLight "Sun" (prepend apiSchemas = ["ShadowAPI"])
{
    color3f inputs:color = (1, 0.5, 0.25)
    float inputs:intensity = 2
    float inputs:exposure = 1
    float3 xformOp:rotateXYZ = (-90, 0, 0)
    uniform token[] xformOpOrder = ["xformOp:rotateXYZ"]
}
def DistantLight "Default" {}
def DistantLight "Normalized"
{
    float inputs:intensity = 2
    bool inputs:normalize = 1
    float inputs:angle = 10
}
def DistantLight "Wide"
{
    float inputs:intensity = 2
    float inputs:angle = 180
}
"""
    lights = by_name(lights_of(tmp_path, body))
    sun = lights["Sun"]
    assert sun.kind == "distant"
    solid = 2 * math.pi * (1 - math.cos(math.radians(0.53) / 2))  # Storm: the solid angle of the fallback 0.53 degrees
    assert solid == pytest.approx(6.7204e-5, rel=1e-4)
    np.testing.assert_allclose(sun.color, np.array([4, 2, 1]) * solid, rtol=1e-5)
    np.testing.assert_allclose(lights["Normalized"].color, 2.0)  # normalize: L as it is, the angle unused
    np.testing.assert_allclose(lights["Wide"].color, 2 * 2 * math.pi, rtol=1e-6)  # a hemisphere: 2 pi sr
    assert np.allclose(sun.direction, [0, 1, 0], atol=1e-6)  # light +Z rotated to +Y: shines down
    assert sun.casts_shadow  # ShadowAPI applied, shadow:enable falls back to true
    d = lights["Default"]
    assert np.allclose(d.direction, [0, 0, 1]) and not d.casts_shadow
    np.testing.assert_allclose(d.color, 50000 * solid, rtol=1e-5)  # UsdLux's fallback intensity 50000: 3.36
    assert d.falloff_exponent == 1.0


def test_z_up_light_direction(tmp_path):
    body = """
def DistantLight "Sun"
{
    float3 xformOp:rotateXYZ = (0, 0, 0)
    uniform token[] xformOpOrder = ["xformOp:rotateXYZ"]
}
"""
    sun = lights_of(tmp_path, body, up="Z").lights[0]
    # in a Z-up stage an unrotated distant light points along stage +Z = world +Y
    assert np.allclose(sun.direction, [0, 1, 0], atol=1e-6)


def test_sphere_light_position_and_ranges(tmp_path):
    body = """
def SphereLight "Authored" (prepend apiSchemas = ["ShadowAPI"])
{
    float inputs:intensity = 10
    float passkit:range = 250
    float passkit:falloffExponent = 2
    bool inputs:shadow:enable = false
    double3 xformOp:translate = (100, 200, 300)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}
def SphereLight "Derived"
{
    bool treatAsPoint = 1
    color3f inputs:color = (0.5, 1, 0.25)
    float inputs:intensity = 4
}
def SphereLight "Dim"
{
    float inputs:intensity = 0
}
"""
    lights = by_name(lights_of(tmp_path, body, up="Z", mpu=0.01))
    a = lights["Authored"]
    assert a.kind == "point" and not a.shaped
    assert np.allclose(a.position, [1, 3, -2])  # Z-up centimetres -> Y-up metres
    assert a.range == pytest.approx(2.5)  # scene units -> metres
    assert a.falloff_exponent == 2.0 and not a.casts_shadow and a.falloff == "linear"  # a passkit light
    d = lights["Derived"]
    # Storm: L * pi r^2 (the fallback radius 0.5; treatAsPoint does not change it) / d_cm^2 -> times 0.01^2 per m^2
    want = np.array([2, 4, 1]) * math.pi * 0.25 * 1e-4
    np.testing.assert_allclose(d.color, want, rtol=1e-5)
    assert d.falloff == "inverse-square"
    assert d.range == pytest.approx(math.sqrt(want.max() * 256))  # where colour / d^2 falls to 1/256
    assert lights["Dim"].range == pytest.approx(1e-3)


def test_dome_light_ambient_and_colour_temperature(tmp_path, caplog):
    body = """
def DomeLight "Sky"
{
    color3f inputs:color = (0.2, 0.4, 0.8)
    float inputs:intensity = 0.5
    float inputs:exposure = -1
}
def DomeLight "Warm"
{
    bool inputs:enableColorTemperature = true
    float inputs:colorTemperature = 3000
    asset inputs:texture:file = @sky.hdr@
}
def DomeLight "Hidden"
{
    token visibility = "invisible"
}
"""
    with caplog.at_level(logging.WARNING, logger="passkit"):
        scene = lights_of(tmp_path, body)
    lights = by_name(scene)
    assert set(lights) == {"Sky", "Warm"}  # invisible lights are skipped
    assert np.allclose(lights["Sky"].color, [0.05, 0.1, 0.2])
    warm = np.asarray(UsdLux.BlackbodyTemperatureAsRgb(3000))
    assert np.allclose(lights["Warm"].color, warm, atol=1e-6) and warm[0] > warm[2]
    assert np.allclose(scene.ambient, [0.05, 0.1, 0.2] + warm, atol=1e-6)
    assert len([r for r in caplog.records if "sky.hdr" in r.getMessage()]) == 1


def test_passkit_lights_colour_is_radiance_times_projected_area(tmp_path):
    """A passkit light (a falloff exponent authored): colour = L * A_proj / A_default (scene units, world scale
    included); normalize divides by the surface area."""
    body = """
def RectLight "Rect"
{
    float passkit:falloffExponent = 1
    float inputs:width = 2
    float inputs:height = 0.5
    float inputs:intensity = 3
    float3 xformOp:scale = (1.5, 2, 7)
    uniform token[] xformOpOrder = ["xformOp:scale"]
}
def RectLight "RectNormalized"
{
    float passkit:falloffExponent = 1
    float inputs:width = 2
    float inputs:height = 0.5
    float inputs:intensity = 3
    bool inputs:normalize = 1
    float3 xformOp:scale = (1.5, 2, 7)
    uniform token[] xformOpOrder = ["xformOp:scale"]
}
def DiskLight "Disk"
{
    float passkit:falloffExponent = 1
    float inputs:intensity = 2
    float3 xformOp:scale = (2, 3, 1)
    uniform token[] xformOpOrder = ["xformOp:scale"]
}
def CylinderLight "Cylinder"
{
    float passkit:falloffExponent = 1
    float inputs:length = 2
    float inputs:radius = 0.25
    float inputs:intensity = 5
}
def CylinderLight "CylinderNormalized"
{
    float passkit:falloffExponent = 1
    float inputs:length = 2
    float inputs:radius = 0.25
    float inputs:intensity = 5
    bool inputs:normalize = 1
}
def SphereLight "Sphere"
{
    float passkit:falloffExponent = 1
    float inputs:intensity = 4
    float3 xformOp:scale = (2, 2, 2)
    uniform token[] xformOpOrder = ["xformOp:scale"]
}
def SphereLight "SphereNormalized"
{
    float passkit:falloffExponent = 1
    float inputs:intensity = 4
    bool inputs:normalize = 1
}
def SphereLight "Point"
{
    float passkit:falloffExponent = 1
    float inputs:intensity = 4
    bool treatAsPoint = 1
}
def SphereLight "ZeroRadius"
{
    float passkit:falloffExponent = 1
    float inputs:intensity = 4
    float inputs:radius = 0
}
"""
    lights = by_name(lights_of(tmp_path, body))
    quarter = math.pi / 4  # the default disk's and sphere's projected area (radius 0.5)
    expect = {
        "Rect": 3 * (2 * 1.5) * (0.5 * 2) / 1.0,  # w h, scaled by X and Y, over the default 1 x 1
        "RectNormalized": 3.0,
        "Disk": 2 * math.pi * 0.25 * 2 * 3 / quarter,  # pi r^2 (fallback radius 0.5), an ellipse under (2, 3) scale
        "Cylinder": 5 * 2 * 0.25 * 2 / 1.0,  # 2 r length, over the default 2 * 0.5 * 1
        "CylinderNormalized": 5 / math.pi,  # (2 r length) / (2 pi r length), over 1
        "Sphere": 4 * math.pi * 1.0**2 / quarter,  # pi r^2 of the scaled radius 0.5 * 2
        "SphereNormalized": 4 / 4 / quarter,  # (pi r^2) / (4 pi r^2), over pi / 4
        "Point": 4.0,
        "ZeroRadius": 4.0,
    }
    for name, value in expect.items():
        light = lights[name]
        assert light.kind == "point"
        assert np.allclose(light.color, value, rtol=1e-6), (name, light.color, value)
        assert light.range == pytest.approx(math.sqrt(256 * value))  # the derived range follows the colour
    assert [lights[n].lobe for n in ("Rect", "Disk", "Cylinder", "Sphere", "Point")] == ["cosine", "cosine", "sine", "none", "none"]
    assert lights["Rect"].shaped and lights["Cylinder"].shaped and not lights["Sphere"].shaped


def test_area_light_size_in_scene_units_and_its_frame(tmp_path):
    """A 2 x 0.5 passkit rect light in a Z-up centimetre stage is its schema default's area (1 square unit,
    metersPerUnit aside): colour L; its scale along its own Z changes no area; its frame is orthonormal, -Z its axis."""
    body = """
def RectLight "Rect"
{
    float passkit:falloffExponent = 1
    float inputs:width = 2
    float inputs:height = 0.5
    float inputs:intensity = 2
    float3 xformOp:rotateXYZ = (30, 0, 0)
    float3 xformOp:scale = (1, 1, 3)
    uniform token[] xformOpOrder = ["xformOp:rotateXYZ", "xformOp:scale"]
}
"""
    rect = lights_of(tmp_path, body, up="Z", mpu=0.01).lights[0]
    assert np.allclose(rect.color, 2.0)
    frame = rect.frame
    assert np.allclose(frame.T @ frame, np.eye(3), atol=1e-9) and np.linalg.det(frame) == pytest.approx(1.0)
    # local -Z of an unrotated Z-up light is stage -Z = world -Y; rotated 30 degrees about X
    c, s = math.cos(math.radians(30)), math.sin(math.radians(30))
    stage_z = np.array([0.0, -s, c])  # the light's +Z in stage space
    assert np.allclose(frame[:, 2], [stage_z[0], stage_z[2], -stage_z[1]], atol=1e-6)


def test_shaping_api_reads_cone_softness_and_focus(tmp_path, caplog):
    body = """
def SphereLight "Spot" (prepend apiSchemas = ["ShapingAPI"])
{
    bool treatAsPoint = 1
    float inputs:shaping:cone:angle = 30
    float inputs:shaping:cone:softness = 0.5
    float inputs:shaping:focus = 2
    color3f inputs:shaping:focusTint = (0.5, 0, 0)
}
def SphereLight "Clamped" (prepend apiSchemas = ["ShapingAPI"])
{
    bool treatAsPoint = 1
    float inputs:shaping:cone:angle = 270
    float inputs:shaping:cone:softness = 3
    float inputs:shaping:focus = -1
}
def SphereLight "FocusOnly" (prepend apiSchemas = ["ShapingAPI"])
{
    bool treatAsPoint = 1
    float inputs:shaping:focus = 4
}
"""
    with caplog.at_level(logging.WARNING, logger="passkit"):
        lights = by_name(lights_of(tmp_path, body))
    spot = lights["Spot"]
    assert spot.cone_angle == pytest.approx(math.radians(30)) and spot.cone_softness == 0.5 and spot.focus == 2.0 and spot.shaped
    clamped = lights["Clamped"]
    assert clamped.cone_angle == pytest.approx(math.pi) and clamped.cone_softness == 1.0 and clamped.focus == 0.0
    focus = lights["FocusOnly"]
    assert focus.cone_angle is None and focus.focus == 4.0  # the unauthored fallback cone (90) is not applied
    msgs = [r.getMessage() for r in caplog.records if r.name == "passkit"]
    assert [m for m in msgs if "focusTint" in m] == ["/Spot: shaping:focusTint is not supported; the focus fades to black"]


def test_non_emitting_and_unsupported_lights_warn_once_naming_the_prim(tmp_path, caplog):
    body = """
def PortalLight "Portal1" {}
def PortalLight "Portal2" {}
def GeometryLight "Geo" {}
def Mesh "Glow" (prepend apiSchemas = ["MeshLightAPI"])
{
    uniform token subdivisionScheme = "none"
    int[] faceVertexCounts = [3]
    int[] faceVertexIndices = [0, 1, 2]
    point3f[] points = [(0, 0, 0), (1, 0, 0), (0, 1, 0)]
}
def RectLight "R" {}
def DiskLight "D" {}
def CylinderLight "C" {}
def SphereLight "S" {}
"""
    with caplog.at_level(logging.WARNING, logger="passkit"):
        scene = lights_of(tmp_path, body)
    assert [l.path for l in scene.lights] == ["/R", "/D", "/C", "/S"]
    msgs = [r.getMessage() for r in caplog.records if r.name == "passkit"]
    for prim in ("/Portal1", "/Portal2", "/Geo", "/Glow"):
        assert sum(m.startswith(prim + ":") for m in msgs) == 1, (prim, msgs)
    assert any(m.startswith("/Portal1: PortalLight emits no light") for m in msgs)
    assert any(m.startswith("/Geo: light type GeometryLight is not supported") for m in msgs)
    assert len(scene.meshes) == 1  # the mesh light is still drawn as geometry


def test_the_worked_example_of_the_docs(tmp_path):
    """docs/attributes.md 2.5: a 50 x 40 RectLight (scaled (2, 1, 1), which Storm does not count) on a centimetre stage."""
    from passkit import lighting

    body = """
def RectLight "Rect"
{
    float inputs:width = 50
    float inputs:height = 40
    float inputs:intensity = 10
    color3f inputs:color = (1, 0.8, 0.6)
    float3 xformOp:rotateXYZ = (-90, 0, 0)
    float3 xformOp:scale = (2, 1, 1)
    uniform token[] xformOpOrder = ["xformOp:rotateXYZ", "xformOp:scale"]
}
def RectLight "Normalized"
{
    float inputs:width = 50
    float inputs:height = 40
    float inputs:intensity = 10
    color3f inputs:color = (1, 0.8, 0.6)
    bool inputs:normalize = 1
}
def SphereLight "Sphere"
{
    float inputs:radius = 10
    float inputs:intensity = 100
}
def SphereLight "SphereNormalized"
{
    float inputs:radius = 10
    float inputs:intensity = 100
    bool inputs:normalize = 1
}
def DistantLight "Sun"
{
    float inputs:angle = 1
}
def RectLight "Passkit"
{
    float inputs:width = 50
    float inputs:height = 40
    float inputs:intensity = 10
    color3f inputs:color = (1, 0.8, 0.6)
    float passkit:range = 300
    float3 xformOp:scale = (2, 1, 1)
    uniform token[] xformOpOrder = ["xformOp:scale"]
}
"""
    lights = by_name(lights_of(tmp_path, body, up="Y", mpu=0.01))
    rect = lights["Rect"]
    np.testing.assert_allclose(rect.color, [2, 1.6, 1.2], rtol=1e-5)  # 10 * 2000 cm^2 * 0.01^2
    assert rect.falloff == "inverse-square" and rect.range == pytest.approx(math.sqrt(256 * 2))
    exponent = lighting.FALLOFF_INVERSE_SQUARE
    shape = (rect.frame, lighting.shape_row(rect))
    below = lighting.shade_point([0, -0.5, 0], [0, 1, 0], [0, 5, 5, 1], 1.0, 0.0, 1.0, rect.position, rect.color, rect.range, exponent, shape)
    np.testing.assert_allclose(below, [8, 6.4, 4.8], rtol=1e-5)  # Storm: 20000 / 50^2 = 8
    beside = lighting.shade_point([0.5, 0.001, 0], [-1, 0, 0], [0, 5, 5, 1], 1.0, 0.0, 1.0, rect.position, rect.color, rect.range, exponent, shape)
    np.testing.assert_allclose(beside, 0.0)  # above the light's plane: outside its 90-degree cone
    np.testing.assert_allclose(lights["Normalized"].color, [1e-3, 8e-4, 6e-4], rtol=1e-5)
    assert lights["Sphere"].color[0] == pytest.approx(math.pi * 100 * 100 * 1e-4, rel=1e-5)
    assert lights["SphereNormalized"].color[0] == pytest.approx(0.01, rel=1e-5)
    assert lights["Sun"].color[0] == pytest.approx(11.96, abs=0.01)  # 50000 * 2 pi (1 - cos 0.5 deg)
    passkit = lights["Passkit"]  # 100 x 40 scaled units: 4000 default areas, the linear falloff over 3 m
    np.testing.assert_allclose(passkit.color, [40000, 32000, 24000], rtol=1e-5)
    assert passkit.falloff == "linear" and passkit.range == pytest.approx(3.0) and passkit.lobe == "cosine"


def test_storm_area_factor_per_light_type(tmp_path):
    """Storm's A (hdSt/light.cpp) per type, hand-derived: authored sizes only, normalize = 1, metre stage."""
    body = """
def RectLight "Rect"
{
    float inputs:width = 2
    float inputs:height = 0.5
    float inputs:intensity = 3
    float3 xformOp:scale = (1.5, 2, 7)
    uniform token[] xformOpOrder = ["xformOp:scale"]
}
def DiskLight "Disk"
{
    float inputs:intensity = 2
}
def CylinderLight "Cylinder"
{
    float inputs:length = 2
    float inputs:radius = 0.25
    float inputs:intensity = 5
}
def SphereLight "Sphere"
{
    float inputs:intensity = 4
    float inputs:radius = 2
}
def SphereLight "Point"
{
    float inputs:intensity = 4
    bool treatAsPoint = 1
}
def CylinderLight "CylinderNormalized"
{
    float inputs:length = 2
    float inputs:radius = 0.25
    float inputs:intensity = 5
    bool inputs:normalize = 1
}
def DomeLight "Dome"
{
    float inputs:intensity = 0.5
    float inputs:exposure = 1
}
def DiskLight "Exposed"
{
    float inputs:radius = 1
    float inputs:exposure = -2
    color3f inputs:color = (1, 0.5, 0)
}
"""
    lights = by_name(lights_of(tmp_path, body))
    expect = {
        "Rect": 3 * 2 * 0.5,  # w h, the prim's scale not counted
        "Disk": 2 * math.pi * 0.25,  # pi r^2, fallback radius 0.5
        "Cylinder": 5 * 2 * 0.25,  # length * radius
        "Sphere": 4 * math.pi * 4,
        "Point": 4 * math.pi * 0.25,  # treatAsPoint: the same pi r^2
        "CylinderNormalized": 5.0,
        "Dome": 1.0,  # 0.5 * 2^1, no area
    }
    for name, value in expect.items():
        np.testing.assert_allclose(lights[name].color, value, rtol=1e-6, err_msg=name)
    np.testing.assert_allclose(lights["Exposed"].color, np.array([1, 0.5, 0]) * 0.25 * math.pi, rtol=1e-6)
    assert all(lights[n].falloff == "inverse-square" for n in ("Rect", "Disk", "Cylinder", "Sphere", "Point"))
    # rect and disk: the half space below (Storm's 90-degree spot cutoff), no lobe; sphere and cylinder: every way
    assert [lights[n].lobe for n in ("Rect", "Disk", "Cylinder", "Sphere")] == ["none"] * 4
    assert lights["Rect"].cone_angle == pytest.approx(math.pi / 2) and lights["Disk"].cone_angle == pytest.approx(math.pi / 2)
    assert lights["Cylinder"].cone_angle is None and not lights["Sphere"].shaped and lights["Rect"].shaped


def test_storm_colour_temperature_is_its_blackbody_table():
    """UsdLux.BlackbodyTemperatureAsRgb is Storm's own curve (hdSt/light.cpp): luminance 1, 6500 K near white."""
    for kelvin in (1000, 2700, 6500, 10000):
        rgb = np.asarray(UsdLux.BlackbodyTemperatureAsRgb(kelvin))
        assert float(rgb @ [0.2126, 0.7152, 0.0722]) == pytest.approx(1.0, abs=1e-5)
    np.testing.assert_allclose(UsdLux.BlackbodyTemperatureAsRgb(6500), [1.0, 0.942771, 0.991642] / np.dot([1.0, 0.942771, 0.991642], [0.2126, 0.7152, 0.0722]), rtol=1e-4)
