"""Extraction of real assets (tests/data, see each folder's LICENSE.txt)."""

from __future__ import annotations

import logging
import shutil
from pathlib import Path

import numpy as np
import pytest

from passkit.textures import load_texture
from passkit.core.scene.extract import extract_scene
from passkit.core.scene.stage_file import open_stage

DATA = Path(__file__).parent / "data"


def world_points(mesh):
    return mesh.positions.astype(np.float64) @ mesh.world[:3, :3].T + mesh.world[:3, 3]


def test_cesium_man_static_mesh():
    scene = extract_scene(open_stage(DATA / "cesium_man" / "CesiumMan.usdz"))
    (mesh,) = scene.meshes
    assert mesh.path.endswith("/Cesium_Man_2")
    assert len(mesh.positions) == 3273 and mesh.point_indices.max() == 3272
    assert scene.triangle_count == 4672
    assert mesh.uvs is not None and mesh.uvs.shape == (3273, 2)
    # Y-up, metres: a 1.5 m figure standing on the ground
    assert scene.bounds[0][1] == pytest.approx(0.0, abs=0.02)
    assert scene.bounds[1][1] == pytest.approx(1.51, abs=0.02)
    tex = mesh.parts[0].material.textures["diffuseColor"].texture
    assert tex.pixels.dtype == np.float32 and tex.pixels.shape == (1024, 1024, 3)
    assert 0.0 <= tex.pixels.min() and tex.pixels.max() <= 1.0
    # the camera frames the figure
    c = scene.camera
    centre = scene.bounds.mean(axis=0)
    p = c.view @ np.r_[centre, 1]
    assert p[2] < 0 and abs(p[0]) < 1e-6 and abs(p[1]) < 1e-6
    assert c.path is None and c.near < -p[2] < c.far


def test_pixar_lbs_meshes():
    scene = extract_scene(open_stage(DATA / "openusd_skel_bake" / "lbs.usda"))
    paths = [m.path for m in scene.meshes]
    # 3 meshes, the BasisCurves (as tubes) and the Sphere, Cube and Cylinder gprims
    assert sorted(paths) == sorted(f"/Root/{n}" for n in ("Mesh", "MeshWithFaceVaryingNormals", "MeshWithNormals", "Curves", "Sphere", "Cube", "Cylinder"))
    for m in scene.meshes:
        assert m.triangle_count > 0
        assert np.allclose(np.linalg.norm(m.normals, axis=1), 1, atol=1e-5)
        assert m.positions.shape == m.normals.shape
    fv = next(m for m in scene.meshes if m.path == "/Root/MeshWithFaceVaryingNormals")
    assert len(fv.positions) > fv.point_indices.max() + 1  # split for face-varying normals
    # no metersPerUnit authored: USD's fallback (centimetres) applies
    assert np.allclose(scene.meshes[0].world[:3, :3], np.eye(3) * 0.01)


def test_subdiv_pyramids_instance_proxies(caplog):
    with caplog.at_level(logging.WARNING, logger="passkit"):
        stage = open_stage(DATA / "subdiv_pyramids" / "Creases_SpinningPyramids.usda")
        scene = extract_scene(stage)
    assert sorted(m.path for m in scene.meshes) == [
        "/World/Pyramid_CornerCreases/geo/shape",
        "/World/Pyramid_EdgeCreases/geo/shape",
        "/World/Pyramid_NoCreases/geo/shape",
    ]
    a, b, c = scene.meshes
    assert a.triangle_count == b.triangle_count == c.triangle_count > 0
    assert not np.allclose(a.world, b.world)  # three instances, three places
    subdiv = [r for r in caplog.records if "control cage" in r.getMessage()]
    assert len(subdiv) == 1
    # diffuse from a UsdPrimvarReader_float3 reading displayColor, uniform (one colour per face): drawn per
    # vertex, each triangle's three vertices holding its face's colour
    assert a.parts[0].material.primvars == {"diffuseColor": "displayColor"}
    from pxr import UsdGeom

    authored = np.asarray(UsdGeom.PrimvarsAPI(stage.GetPrimAtPath(a.path)).GetPrimvar("displayColor").ComputeFlattened())
    tris = np.concatenate([p.indices for p in a.parts])
    corner = a.colors[tris][..., :3]  # (T, 3 corners, rgb)
    assert np.allclose(corner, corner[:, :1])  # flat per triangle
    assert {tuple(np.round(c, 5)) for c in corner[:, 0]} <= {tuple(np.round(c, 5)) for c in authored}


def test_subdiv_pyramids_authored_camera():
    stage = open_stage(DATA / "subdiv_pyramids" / "Creases_SpinningPyramids.usda")
    scene = extract_scene(stage, camera_path="/World/Camera")
    cam = scene.camera
    assert cam.path == "/World/Camera"
    from pxr import UsdGeom, Usd

    gf = UsdGeom.Camera(stage.GetPrimAtPath("/World/Camera")).GetCamera(Usd.TimeCode.Default())
    assert cam.focal_length == pytest.approx(gf.focalLength)
    assert cam.near == pytest.approx(gf.clippingRange.min)  # metersPerUnit 1
    eye = np.array(gf.transform.ExtractTranslation())
    assert np.allclose(cam.world_position, eye, atol=1e-6)
    # the pyramids are in front of the camera
    for m in scene.meshes:
        assert (cam.view @ np.r_[world_points(m).mean(0), 1])[2] < 0


def test_mini_car_subsets_materials():
    path = DATA / "mini_car_kit" / "assets" / "vehicles" / "formula" / "asset" / "formulaFullAsset.usda"
    scene = extract_scene(open_stage(path))
    assert len(scene.meshes) == 5  # body + 4 red wheels
    body = next(m for m in scene.meshes if m.path == "/formula/formula/geo")
    subsets = {p.subset.rsplit("/", 1)[-1]: p for p in body.parts}
    assert set(subsets) == {"_1_greyMediumMax", "_2_redMax", "_4_windowMax", "_5_greyLightMax"}
    assert sum(len(p.indices) for p in body.parts) == body.triangle_count
    red = subsets["_2_redMax"].material
    # the kit's UsdUVTextures connect no st: Storm samples them at st = (0, 0), the corner of the image, through
    # the black border of useMetadata without metadata: a quarter of the corner texel, a constant
    assert red.path.endswith("redMaterial") and "diffuseColor" not in red.textures
    texel = load_texture(str(DATA / "mini_car_kit" / "textures" / "global-colors" / "red.jpg")).pixels[0, 0, :3]
    np.testing.assert_allclose(red.base_color, 0.25 * texel, rtol=1e-5)
    assert texel[0] > 0.3 and texel[1] < 0.1 and texel[2] < 0.1
    # the kit is in centimetres but labelled metersPerUnit = 1: about 2.5 "metres" of wheel base
    assert scene.bounds[1][2] - scene.bounds[0][2] == pytest.approx(498.4, abs=1)


def test_mini_car_centimetres_scaled(tmp_path):
    car = DATA / "mini_car_kit" / "assets" / "vehicles" / "formula" / "asset" / "formulaFullAsset.usda"
    wrapper = tmp_path / "car_cm.usda"
    wrapper.write_text(
        f'#usda 1.0\n(\n    metersPerUnit = 0.01\n    upAxis = "Y"\n)\n'
        f'def Xform "Car" (prepend references = @{car.as_posix()}@</formula>)\n{{\n}}\n'
    )
    scene = extract_scene(open_stage(wrapper))
    assert len(scene.meshes) == 5
    assert scene.bounds[1][2] - scene.bounds[0][2] == pytest.approx(4.984, abs=0.01)


def _z_up_copy(tmp_path, name="upAxis_Z.usda"):
    """upAxis_*.usda with its sublayer ../../../_common/axis.usda resolvable."""
    deep = tmp_path / "a" / "b" / "c"
    deep.mkdir(parents=True)
    (tmp_path / "_common").mkdir()
    shutil.copy(DATA / "common" / "axis.usda", tmp_path / "_common" / "axis.usda")
    shutil.copy(DATA / "upaxis_tests" / name, deep / name)
    return deep / name


def test_up_axis_z_point_up_ends_up_plus_y(tmp_path):
    scene = extract_scene(open_stage(_z_up_copy(tmp_path)))
    by_name = {m.path.rsplit("/", 1)[-1]: m for m in scene.meshes}
    assert set(by_name) == {"X", "Y", "Z"}  # Cube gprims, tessellated
    z_centre = world_points(by_name["Z"]).mean(0)
    # stage (0, 0, 1.1) in centimetres -> world (0, 0.011, 0)
    assert np.allclose(z_centre, [0, 0.011, 0], atol=1e-6)
    y_centre = world_points(by_name["Y"]).mean(0)
    assert np.allclose(y_centre, [0, 0, -0.011], atol=1e-6)
    x = by_name["X"]
    assert np.allclose(x.parts[0].material.diffuse_color, [1, 0, 0])


def test_up_axis_y_and_x_invalid(tmp_path, caplog):
    scene = extract_scene(open_stage(_z_up_copy(tmp_path, "upAxis_Y.usda")))
    z = next(m for m in scene.meshes if m.path.endswith("/Z"))
    assert np.allclose(world_points(z).mean(0), [0, 0, 0.011], atol=1e-6)
    for name in ("upAxis_X.usda", "upAxis_invalid.usda"):
        caplog.clear()
        with caplog.at_level(logging.WARNING, logger="passkit"):
            stage = open_stage(DATA / "upaxis_tests" / name)
            scene = extract_scene(stage)
        msgs = [r.getMessage() for r in caplog.records if r.name == "passkit"]
        assert any("upAxis" in m and "treating it as Y" in m for m in msgs)
        assert any("sublayer" in m for m in msgs)
        assert scene.meshes == []
