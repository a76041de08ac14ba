"""Mesh extraction: triangulation, winding, normals, uvs, subsets, traversal rules (inline stages)."""

from __future__ import annotations

import logging
import sys
from pathlib import Path

import numpy as np
import pytest
from pxr import Usd, UsdGeom, Vt

from passkit.core.scene.extract import extract_scene
from passkit.meshes import area_weighted_normals, build_geometry
from passkit.core.scene.stage_file import open_stage

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import conformance  # noqa: E402  the thumbnail generator's camera rule, one implementation for the harness and the tests

HEADER = '#usda 1.0\n(\n    upAxis = "Y"\n    metersPerUnit = 1\n)\n'


def scene_of(tmp_path, body: str, name="s.usda", **kw):
    path = tmp_path / name
    path.write_text(HEADER + body)
    return extract_scene(open_stage(path), **kw)


def tri_normal(mesh, tri):
    p = mesh.positions[tri]
    n = np.cross(p[1] - p[0], p[2] - p[0])
    return n / np.linalg.norm(n)


QUAD_AND_PENTAGON = """
def Mesh "M"
{
    int[] faceVertexCounts = [4, 5]
    int[] faceVertexIndices = [0, 1, 2, 3, 1, 4, 5, 6, 2]
    point3f[] points = [(0,0,0), (1,0,0), (1,1,0), (0,1,0), (2,0,0), (2.5,0.5,0), (2,1,0)]
    uniform token subdivisionScheme = "none"
    %s
}
"""


def test_fan_triangulation_and_winding(tmp_path):
    scene = scene_of(tmp_path, QUAD_AND_PENTAGON % "")
    (mesh,) = scene.meshes
    assert mesh.triangle_count == 2 + 3
    assert len(mesh.positions) == 7  # nothing face-varying: one vertex per point
    assert np.array_equal(mesh.point_indices, np.arange(7))
    tris = mesh.parts[0].indices
    assert tris.dtype == np.uint32 and tris.shape == (5, 3)
    assert np.array_equal(tris[0], [0, 1, 2]) and np.array_equal(tris[1], [0, 2, 3])
    for t in tris:  # counter-clockwise seen from +Z
        assert tri_normal(mesh, t)[2] > 0.99
    assert np.allclose(mesh.normals, [0, 0, 1], atol=1e-6)  # computed, area weighted


def test_left_handed_flips_winding(tmp_path):
    scene = scene_of(tmp_path, QUAD_AND_PENTAGON % 'uniform token orientation = "leftHanded"')
    mesh = scene.meshes[0]
    for t in mesh.parts[0].indices:
        assert tri_normal(mesh, t)[2] < -0.99
    assert np.allclose(mesh.normals, [0, 0, -1], atol=1e-6)


def test_holes_and_degenerate_faces_dropped(tmp_path):
    body = """
def Mesh "M"
{
    int[] faceVertexCounts = [3, 2, 3]
    int[] faceVertexIndices = [0, 1, 2, 0, 1, 0, 2, 3]
    int[] holeIndices = [2]
    point3f[] points = [(0,0,0), (1,0,0), (1,1,0), (0,1,0)]
    uniform token subdivisionScheme = "none"
}
"""
    assert scene_of(tmp_path, body).triangle_count == 1


CUBE_CORNERS = "[(-1,-1,1), (1,-1,1), (1,1,1), (-1,1,1), (-1,-1,-1), (1,-1,-1), (1,1,-1), (-1,1,-1)]"
CUBE_FACES = "[0,1,2,3, 5,4,7,6, 1,5,6,2, 4,0,3,7, 3,2,6,7, 4,5,1,0]"


def cube_mesh(extra=""):
    return f"""
def Mesh "Cube"
{{
    int[] faceVertexCounts = [4, 4, 4, 4, 4, 4]
    int[] faceVertexIndices = {CUBE_FACES}
    point3f[] points = {CUBE_CORNERS}
    uniform token subdivisionScheme = "none"
    {extra}
}}
"""


def test_computed_normals_are_area_weighted_and_outward(tmp_path):
    mesh = scene_of(tmp_path, cube_mesh()).meshes[0]
    assert len(mesh.positions) == 8
    assert np.allclose(np.linalg.norm(mesh.normals, axis=1), 1, atol=1e-6)
    # corners of a cube: normal along the corner diagonal
    expected = mesh.positions / np.linalg.norm(mesh.positions, axis=1, keepdims=True)
    assert np.allclose(mesh.normals, expected, atol=1e-5)


def test_area_weighting():
    # Two triangles sharing point 0: a big one facing +Z, a small one facing +X.
    pts = np.array([[0, 0, 0], [10, 0, 0], [0, 10, 0], [0, 0, 1], [0, 1, 0]], np.float32)
    tris = np.array([[0, 1, 2], [0, 4, 3]])
    n = area_weighted_normals(pts, tris)
    assert n[0, 2] > 0.99 * np.hypot(n[0, 0], n[0, 2])  # 100x the area: almost +Z
    assert n[0, 0] > 0  # but the small triangle still pulls


def test_uniform_normals_split_vertices(tmp_path):
    normals = "[(0,0,1), (0,0,-1), (1,0,0), (-1,0,0), (0,1,0), (0,-1,0)]"
    mesh = scene_of(tmp_path, cube_mesh(f'normal3f[] normals = {normals} (interpolation = "uniform")')).meshes[0]
    assert len(mesh.positions) == 24
    assert sorted(np.bincount(mesh.point_indices).tolist()) == [3] * 8
    corners = np.array([[-1, -1, 1], [1, -1, 1], [1, 1, 1], [-1, 1, 1], [-1, -1, -1], [1, -1, -1], [1, 1, -1], [-1, 1, -1]])
    assert np.allclose(mesh.positions, corners[mesh.point_indices])
    # every triangle's vertices carry its face normal, which matches its winding
    for t in mesh.parts[0].indices:
        assert np.allclose(mesh.normals[t], tri_normal(mesh, t), atol=1e-6)


def test_primvar_normals_take_precedence(tmp_path):
    extra = """normal3f[] normals = [(0,1,0)] (interpolation = "constant")
    normal3f[] primvars:normals = [(0,0,2)] (interpolation = "constant")"""
    mesh = scene_of(tmp_path, QUAD_AND_PENTAGON % extra).meshes[0]
    assert np.allclose(mesh.normals, [0, 0, 1])  # primvar, normalised


def test_face_varying_indexed_st_splits_and_dedupes(tmp_path):
    # faceVarying st that agrees on the shared edge for face 0/1 except at point 2
    extra = """texCoord2f[] primvars:st = [(0,0), (1,0), (1,1), (0,1), (5,5)] (interpolation = "faceVarying")
    int[] primvars:st:indices = [0, 1, 2, 3, 1, 0, 0, 0, 4]"""
    mesh = scene_of(tmp_path, QUAD_AND_PENTAGON % extra).meshes[0]
    assert mesh.uvs is not None and mesh.uvs.shape == (len(mesh.positions), 2)
    # point 1 is shared with the same uv -> one vertex; point 2 has two uvs -> two vertices
    counts = np.bincount(mesh.point_indices, minlength=7)
    assert counts[1] == 1 and counts[2] == 2
    assert len(mesh.positions) == 8
    assert np.allclose(mesh.positions, np.array([(0,0,0), (1,0,0), (1,1,0), (0,1,0), (2,0,0), (2.5,0.5,0), (2,1,0)])[mesh.point_indices])
    # the uv of each corner of face 1's last corner (point 2) is (5, 5)
    v2 = np.where(mesh.point_indices == 2)[0]
    assert sorted(map(tuple, mesh.uvs[v2].tolist())) == [(1.0, 1.0), (5.0, 5.0)]


@pytest.mark.parametrize("interp,values,expect", [
    ("constant", "[(0.25, 0.75)]", lambda pi: np.tile([0.25, 0.75], (len(pi), 1))),
    ("vertex", "[(0,0), (1,0), (1,1), (0,1), (2,0), (2.5,0.5), (2,1)]",
     lambda pi: np.array([(0,0), (1,0), (1,1), (0,1), (2,0), (2.5,0.5), (2,1)])[pi]),
    ("uniform", "[(0,0), (9,9)]", None),
])
def test_st_interpolations(tmp_path, interp, values, expect):
    extra = f'texCoord2f[] primvars:st = {values} (interpolation = "{interp}")'
    mesh = scene_of(tmp_path, QUAD_AND_PENTAGON % extra).meshes[0]
    if expect is not None:
        assert np.allclose(mesh.uvs, expect(mesh.point_indices))
    else:
        assert len(mesh.positions) == 4 + 5  # per-face values split the 2 shared points
        tris = mesh.parts[0].indices
        assert np.allclose(mesh.uvs[tris[:2]], 0) and np.allclose(mesh.uvs[tris[2:]], 9)


def test_subsets_become_parts_and_rest_keeps_mesh_binding(tmp_path):
    body = """
def Material "Red" { token outputs:surface.connect = </Red/S.outputs:surface>
    def Shader "S" { uniform token info:id = "UsdPreviewSurface"
        color3f inputs:diffuseColor = (1, 0, 0)
        token outputs:surface
    }
}
def Material "Blue" { token outputs:surface.connect = </Blue/S.outputs:surface>
    def Shader "S" { uniform token info:id = "UsdPreviewSurface"
        color3f inputs:diffuseColor = (0, 0, 1)
        token outputs:surface
    }
}
def Mesh "Cube" (prepend apiSchemas = ["MaterialBindingAPI"])
{
    int[] faceVertexCounts = [4, 4, 4, 4, 4, 4]
    int[] faceVertexIndices = %s
    point3f[] points = %s
    uniform token subdivisionScheme = "none"
    rel material:binding = </Blue>
    def GeomSubset "top" (prepend apiSchemas = ["MaterialBindingAPI"])
    {
        uniform token elementType = "face"
        uniform token familyName = "materialBind"
        int[] indices = [4, 5]
        rel material:binding = </Red>
    }
    def GeomSubset "unbound"
    {
        uniform token elementType = "face"
        uniform token familyName = "materialBind"
        int[] indices = [0]
    }
}
""" % (CUBE_FACES, CUBE_CORNERS)
    mesh = scene_of(tmp_path, body).meshes[0]
    assert mesh.triangle_count == 12
    by_subset = {p.subset: p for p in mesh.parts}
    assert set(by_subset) == {None, "/Cube/top"}
    assert len(by_subset["/Cube/top"].indices) == 4
    assert np.allclose(by_subset["/Cube/top"].material.diffuse_color, [1, 0, 0])
    assert len(by_subset[None].indices) == 8
    assert by_subset[None].material.path == "/Blue"


def test_traversal_rules(tmp_path, caplog):
    tri = """int[] faceVertexCounts = [3]
        int[] faceVertexIndices = [0, 1, 2]
        point3f[] points = [(0,0,0), (1,0,0), (0,1,0)]"""
    body = f"""
def Xform "Root"
{{
    def Mesh "Default" {{ {tri}
    }}
    def Mesh "Render" {{ {tri}
        uniform token purpose = "render"
    }}
    def Mesh "Proxy" {{ {tri}
        uniform token purpose = "proxy"
    }}
    def Xform "Guides" {{
        uniform token purpose = "guide"
        def Mesh "Inherited" {{ {tri}
    }}
    }}
    def Mesh "Hidden" {{ {tri}
        token visibility = "invisible"
    }}
    def Xform "HiddenGroup" {{
        token visibility.timeSamples = {{ 1: "inherited", 2: "invisible" }}
        def Mesh "Child" {{ {tri}
    }}
    }}
    def Mesh "Inactive" (active = false) {{ {tri}
    }}
    def NurbsPatch "N1" {{
    }}
    def NurbsPatch "N2" {{
    }}
    def NurbsCurves "NC" {{
    }}
    def Cube "Box" {{
        double size = 2
    }}
}}
"""
    path = tmp_path / "t.usda"
    path.write_text(HEADER + body)
    stage = open_stage(path)
    with caplog.at_level(logging.WARNING, logger="passkit"):
        s1 = extract_scene(stage, Usd.TimeCode(1))
    warnings = [r.getMessage() for r in caplog.records if r.name == "passkit"]
    s2 = extract_scene(stage, 2.0)
    names = {m.path for m in s1.meshes}
    assert names == {"/Root/Default", "/Root/Render", "/Root/HiddenGroup/Child", "/Root/Box"}
    assert "/Root/HiddenGroup/Child" not in {m.path for m in s2.meshes}
    assert s1.time == 1.0 and s2.time == 2.0
    assert sum("NurbsPatch" in w for w in warnings) == 1  # once per type
    assert sum("NurbsCurves" in w for w in warnings) == 1
    box = next(m for m in s1.meshes if m.path == "/Root/Box")
    assert box.triangle_count == 12 and len(box.positions) == 24
    assert np.allclose(np.abs(box.positions), 1)


def test_mesh_flags_and_display_color(tmp_path):
    body = """
def Mesh "M"
{
    int[] faceVertexCounts = [3]
    int[] faceVertexIndices = [0, 1, 2]
    point3f[] points = [(0,0,0), (1,0,0), (0,1,0)]
    uniform bool doubleSided = true
    bool passkit:castsShadow = false
    bool passkit:terrain = true
    color3f[] primvars:displayColor = [(1, 0, 0), (0, 1, 0), (0, 0, 1)] (interpolation = "vertex")
}
def Mesh "Plain"
{
    int[] faceVertexCounts = [3]
    int[] faceVertexIndices = [0, 1, 2]
    point3f[] points = [(0,0,0), (1,0,0), (0,1,0)]
}
"""
    m, plain = scene_of(tmp_path, body).meshes
    assert m.double_sided and not m.casts_shadow and m.terrain
    assert not plain.double_sided and plain.casts_shadow and not plain.terrain
    assert np.allclose(m.parts[0].material.diffuse_color, 1 / 3)  # the constant: the primvar's mean
    assert m.parts[0].material.primvars == {"diffuseColor": "displayColor"}  # drawn per vertex
    assert np.allclose(m.colors[:, :3][np.argsort(m.point_indices)], np.eye(3)) and np.allclose(m.colors[:, 3], 1)
    assert np.allclose(plain.parts[0].material.diffuse_color, 0.5)  # Storm's fallback grey


def test_world_matrix_and_bounds(tmp_path):
    body = """
def Xform "X"
{
    double3 xformOp:translate = (10, 0, 0)
    float3 xformOp:scale = (2, 2, 2)
    uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:scale"]
    def Mesh "M"
    {
        int[] faceVertexCounts = [3]
        int[] faceVertexIndices = [0, 1, 2]
        point3f[] points = [(0,0,0), (1,0,0), (0,1,0)]
    }
}
"""
    scene = scene_of(tmp_path, body)
    m = scene.meshes[0]
    assert m.world.shape == (4, 4) and m.world.dtype == np.float64
    assert np.allclose(m.world @ [1, 0, 0, 1], [12, 0, 0, 1])  # column-vector convention
    assert np.allclose(scene.bounds, [[10, 0, 0], [12, 2, 0]])


def test_50k_triangle_grid_dedupes_consistent_face_varying_st():
    """Speed is benchmarks/triangulate_bench.py's to measure; this holds what the fast path must still get right."""
    stage = Usd.Stage.CreateInMemory()
    n = 159  # 158 x 158 quads x 2 = 49,928 triangles
    g = np.stack(np.meshgrid(np.arange(n), np.arange(n), indexing="ij"), -1).reshape(-1, 2)
    pts = np.c_[g, np.zeros(len(g))].astype(np.float32)
    i = np.arange(n - 1)
    a = (i[:, None] * n + i[None, :]).reshape(-1)
    quads = np.stack([a, a + n, a + n + 1, a + 1], 1).reshape(-1)
    mesh = UsdGeom.Mesh.Define(stage, "/Grid")
    mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(pts))
    mesh.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.full(len(a), 4, np.int32)))
    mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(quads.astype(np.int32)))
    st = UsdGeom.PrimvarsAPI(mesh).CreatePrimvar("st", __import__("pxr").Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.faceVarying)
    st.Set(Vt.Vec2fArray.FromNumpy((pts[quads, :2] / n).astype(np.float32)))
    scene = extract_scene(stage)
    assert scene.triangle_count == 2 * (n - 1) ** 2
    assert len(scene.meshes[0].positions) == n * n  # face-varying but consistent st: deduped back
    np.testing.assert_allclose(scene.meshes[0].uvs * n, scene.meshes[0].positions[:, :2], atol=1e-3)


def test_build_geometry_rejects_bad_indices():
    from passkit.errors import PasskitError

    with pytest.raises(PasskitError, match="/Bad"):
        build_geometry(np.zeros((3, 3)), [3], [0, 1, 7], where="/Bad")


# --------------------------------------------------------------------------- points and normals as Storm reads them

SCHEMA_TESTS = Path(__file__).resolve().parent / "data" / "usdwg_schema_tests"


def _warnings(caplog) -> list[str]:
    return [r.getMessage() for r in caplog.records if r.name == "passkit" and r.levelno >= logging.WARNING]


def test_normals_of_every_type_in_normals_types_read_as_storm(caplog):
    """usd-wg's normalsTypes.usda: 17 catmullClark cubes whose ``normals`` are float3 / double3 / int / single
    values. Storm uses no authored normals on a subdivision mesh: every cube gets the computed ones (the cube
    without normals, "empty"), one warning for the subdivision meshes, and nothing crashes."""
    with caplog.at_level(logging.WARNING, logger="passkit"):
        scene = extract_scene(open_stage(SCHEMA_TESTS / "normalsTypes.usda"))
    assert len(scene.meshes) == 17
    empty = next(m for m in scene.meshes if m.path == "/World/empty")
    for mesh in scene.meshes:
        np.testing.assert_allclose(mesh.normals, empty.normals, atol=1e-6, err_msg=mesh.path)
    corner = np.abs(empty.normals)  # smooth: each cube corner's normal is its diagonal
    np.testing.assert_allclose(corner, 1 / np.sqrt(3), atol=1e-6)
    warnings = _warnings(caplog)
    assert len(warnings) == 1 and "control cage" in warnings[0], warnings


POLY_QUAD = """
def Mesh "Q"
{
    int[] faceVertexCounts = [4]
    int[] faceVertexIndices = [0, 1, 2, 3]
    point3f[] points = [(0,0,0), (1,0,0), (1,1,0), (0,1,0)]
    uniform token subdivisionScheme = "none"
    %s
}
"""


@pytest.mark.parametrize("decl, used", [
    ('normal3f[] normals = [(0,1,1), (0,1,1), (0,1,1), (0,1,1)]', True),
    ('color3f[] normals = [(0,1,1), (0,1,1), (0,1,1), (0,1,1)] (interpolation = "faceVarying")', True),
    ('point3f[] normals = [(0,1,1)] (interpolation = "uniform")', True),
    ('double3[] primvars:normals = [(0,1,1)] (interpolation = "constant")', True),  # a primvar: any float type
    ('double3[] normals = [(0,1,1), (0,1,1), (0,1,1), (0,1,1)]', False),
    ('normal3f normals = (0, 1, 1)', False),
    ('int normals = 7', False),
    ('double[] normals = [0.1, 1.1, 2.1, 3.1]', False),
    ('float2[] primvars:normals = [(0,1), (0,1), (0,1), (0,1)] (interpolation = "vertex")', False),
], ids=["normal3f[]", "color3f[]-faceVarying", "point3f[]-uniform", "primvar-double3[]", "double3[]", "normal3f", "int", "double[]", "primvar-float2[]"])
def test_polygonal_normals_are_read_when_storm_reads_them(tmp_path, caplog, decl, used):
    """A polygonal mesh's ``normals`` count only as a float3 array (``UsdImagingMeshAdapter`` reads a VtVec3fArray);
    anything else is computed instead (the face's +Z) with one warning naming the prim and what it holds."""
    with caplog.at_level(logging.WARNING, logger="passkit"):
        (mesh,) = scene_of(tmp_path, POLY_QUAD % decl).meshes
    expected = [0, 1 / np.sqrt(2), 1 / np.sqrt(2)] if used else [0, 0, 1]
    np.testing.assert_allclose(mesh.normals, np.broadcast_to(expected, mesh.normals.shape), atol=1e-6)
    warnings = _warnings(caplog)
    if used:
        assert warnings == []
    else:
        assert len(warnings) == 1 and warnings[0].startswith("/Q: ") and "normals" in warnings[0], warnings


def test_subdivision_mesh_ignores_its_authored_normals(tmp_path):
    (mesh,) = scene_of(tmp_path, (POLY_QUAD % 'normal3f[] normals = [(0,1,0), (0,1,0), (0,1,0), (0,1,0)]').replace('"none"', '"catmullClark"')).meshes
    np.testing.assert_allclose(mesh.normals, np.broadcast_to([0, 0, 1], mesh.normals.shape), atol=1e-6)


def test_points_of_every_type_in_points_types_draw_what_storm_draws(caplog):
    """usd-wg's pointsTypes.usda: Storm reads ``points`` as a VtVec3fArray, so only the four float3-array cubes
    are drawn; every other mesh (double3[], int[], a single point3f, none) is left out, with one warning each
    naming the prim and the type it holds (none for the mesh without points)."""
    with caplog.at_level(logging.WARNING, logger="passkit"):
        scene = extract_scene(open_stage(SCHEMA_TESTS / "pointsTypes.usda"))
    assert sorted(m.path for m in scene.meshes) == sorted(f"/World/{n}" for n in ("point3fArray", "float3Array", "color3fArray", "normal3fArray"))
    for mesh in scene.meshes:
        assert mesh.triangle_count == 12
        np.testing.assert_allclose(mesh.local_bounds, [[-0.5, -0.5, -0.5], [0.5, 0.5, 0.5]])
    warnings = [w for w in _warnings(caplog) if "points hold" in w]
    skipped = {"intArray": "int[]", "point3f": "float3", "float3": "float3", "color3f": "float3", "normal3f": "float3", "int": "int",
               "point3dArray": "double3[]", "floatdArray": "double3[]", "color3dArray": "double3[]", "normal3dArray": "double3[]", "doubleArray": "double[]"}
    assert len(warnings) == len(skipped), warnings
    for name, held in skipped.items():
        assert sum(w.startswith(f"/World/{name}: points hold {held},") for w in warnings) == 1, (name, warnings)


@pytest.mark.parametrize("stem", ["normalsTypes", "pointsTypes", "weird_matrix_transform"])
@pytest.mark.parametrize("pipeline", ["forward", "lpp"])
def test_schema_test_files_cover_what_storm_covers(tmp_path, gl, stem, pipeline):
    """Through the corpus's thumbnail camera, the drawn pixels of each file against its Storm thumbnail's alpha:
    silhouette IoU >= 0.95 at 128x128 (measured 0.986, 0.973, 0.969; the weird matrix's sheared sliver included)."""
    from scenes import drawn_mask, tiny_profile

    wrapper, _ = conformance.write_wrapper(SCHEMA_TESTS / f"{stem}.usda", tmp_path)
    drawn = drawn_mask(wrapper, tiny_profile(tmp_path, 128, 128), conformance.CAMERA_PATH, pipeline)
    _, alpha = conformance.read_thumbnail(SCHEMA_TESTS / "thumbnails" / f"{stem}.png", 128)
    assert conformance.silhouette_iou(drawn, alpha) >= 0.95
