"""Polygon triangulation (passkit.triangulate): concave faces, winding, degenerate faces, holes.

Independent numpy twins here: the shoelace / Newell area of a polygon, a pixel-centre
rasteriser for coverage, and the plain fan from the first corner (the rule convex faces
keep, and the one that fails on concave faces).
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import pytest

import passkit
from passkit.core.output.image import read_image
from passkit.core.renderer import Session
from passkit.core.scene.extract import extract_scene
from passkit.meshes import build_geometry
from passkit.triangulate import triangulate
from passkit.core.scene.stage_file import open_stage
from scenes import tiny_profile

# An L whose first corner is on the long arm: its fan (0, k, k + 1) covers the notch.
L_SHAPE = np.array([(2, 0), (2, 1), (1, 1), (1, 2), (0, 2), (0, 0)], np.float64)


def star(n=5, r_out=1.0, r_in=0.4):
    """A star, counter-clockwise from a tip (which does not see the far side: its fan folds over)."""
    a = np.pi / 2 + np.arange(2 * n) * np.pi / n
    r = np.where(np.arange(2 * n) % 2 == 0, r_out, r_in)
    return np.stack([r * np.cos(a), r * np.sin(a)], 1)


def comb(teeth=6, depth=2.0):
    """A comb, counter-clockwise from (0, 0): a spine 0.3 high and ``teeth`` teeth 0.1 wide reaching up to ``depth``."""
    width = 0.2 * teeth - 0.1
    outline = [(0.0, 0.0), (width, 0.0)]
    for i in range(teeth - 1, -1, -1):
        x = 0.2 * i
        outline += [(x + 0.1, depth), (x, depth)]
        if i:
            outline += [(x, 0.3), (x - 0.1, 0.3)]
    return np.array(outline, np.float64)


def inside(poly, pts):
    """Even-odd test of points (N, 2) against a polygon (M, 2)."""
    a, b = poly[:, None], np.roll(poly, -1, axis=0)[:, None]
    x, y = pts[None, :, 0], pts[None, :, 1]
    straddles = (a[..., 1] > y) != (b[..., 1] > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        x_cross = a[..., 0] + (y - a[..., 1]) * (b[..., 0] - a[..., 0]) / (b[..., 1] - a[..., 1])
    return (straddles & (x < x_cross)).sum(0) % 2 == 1


def shoelace(xy):
    x, y = xy[:, 0], xy[:, 1]
    return 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)


def newell(p):
    return np.cross(p, np.roll(p, -1, axis=0)).sum(0)


def tri_vector_areas(points, tris):
    a, b, c = points[tris[:, 0]], points[tris[:, 1]], points[tris[:, 2]]
    return 0.5 * np.cross(b - a, c - a)


def embed(xy, rotation=None, offset=(0.0, 0.0, 0.0)):
    """2D polygon -> 3D points on z = 0, then rotated and moved."""
    p = np.c_[xy, np.zeros(len(xy))]
    if rotation is not None:
        p = p @ rotation.T
    return p + offset


def random_rotation(seed):
    q, r = np.linalg.qr(np.random.default_rng(seed).normal(size=(3, 3)))
    q *= np.sign(np.diag(r))
    return q if np.linalg.det(q) > 0 else -q


def one_face(points, left_handed=False):
    n = len(points)
    return triangulate(points, np.array([n]), np.arange(n), left_handed=left_handed)


def plain_fan(counts):
    """The fan from every face's first corner, in corner space (the rule before earcut)."""
    starts = np.cumsum(counts) - counts
    return np.array([(s, s + k, s + k + 1) for s, c in zip(starts, counts) for k in range(1, c - 1)]).reshape(-1, 3)


def coverage(tris_xy, size, box):
    """Pixel centres (``size`` = (w, h), image rows top first) of ``box`` = (x0, y0, x1, y1) covered by any triangle."""
    w, h = size
    x0, y0, x1, y1 = box
    gx, gy = np.meshgrid(x0 + (np.arange(w) + 0.5) / w * (x1 - x0), y1 - (np.arange(h) + 0.5) / h * (y1 - y0))
    hit = np.zeros((h, w), bool)
    for a, b, c in tris_xy:
        def edge(p, q):
            return (q[0] - p[0]) * (gy - p[1]) - (q[1] - p[1]) * (gx - p[0])

        e = np.stack([edge(a, b), edge(b, c), edge(c, a)])
        hit |= (e >= 0).all(0) | (e <= 0).all(0)
    return hit


def in_l(x, y):
    return (x >= 0) & (y >= 0) & (((x <= 2) & (y <= 1)) | ((x <= 1) & (y <= 2)))


def iou(a, b):
    return (a & b).sum() / (a | b).sum()


# ---------------------------------------------------------------------------
# Concave faces
# ---------------------------------------------------------------------------


def test_l_shape_covers_the_l_and_not_its_notch():
    tris, tri_face = one_face(embed(L_SHAPE))
    assert len(tris) == 4 and np.array_equal(tri_face, [0] * 4)
    areas = tri_vector_areas(embed(L_SHAPE), tris)
    assert np.all(areas[:, 2] > 0)
    assert abs(areas[:, 2].sum() - 3.0) < 1e-9

    size, box = (480, 320), (-0.5, -0.25, 2.5, 2.25)  # 160 px per unit both ways
    x0, y0, x1, y1 = box
    gx, gy = np.meshgrid(x0 + (np.arange(480) + 0.5) / 480 * (x1 - x0), y1 - (np.arange(320) + 0.5) / 320 * (y1 - y0))
    analytic = in_l(gx, gy)
    assert iou(coverage(L_SHAPE[tris], size, box), analytic) >= 0.98
    # the fan from corner 0 (what every face got before) is visibly wrong: it covers part of the notch
    assert iou(coverage(L_SHAPE[plain_fan([6])], size, box), analytic) < 0.95


def l_stage(tmp_path: Path, left_handed=False, nan_face=False) -> Path:
    """The L on the ground (y = 0), counter-clockwise seen from +Y; a camera 4 m above looks straight down.

    ``nan_face``: a second face, a triangle with a NaN point.
    """
    pts = ", ".join(f"({x - 1}, 0, {1 - y})" for x, y in L_SHAPE) + (", (nan, 0, 0)" if nan_face else "")
    counts, indices = ([6, 3], [0, 1, 2, 3, 4, 5, 0, 1, 6]) if nan_face else ([6], [0, 1, 2, 3, 4, 5])
    orient = 'uniform token orientation = "leftHanded"' if left_handed else ""
    tmp_path.mkdir(exist_ok=True)
    path = tmp_path / "l.usda"
    path.write_text(f"""#usda 1.0
(
    upAxis = "Y"
    metersPerUnit = 1
)
def Mesh "L"
{{
    uniform token subdivisionScheme = "none"
    int[] faceVertexCounts = {counts}
    int[] faceVertexIndices = {indices}
    point3f[] points = [{pts}]
    {orient}
}}
def Camera "Cam"
{{
    float focalLength = 30
    float horizontalAperture = 36
    float verticalAperture = 24
    float2 clippingRange = (0.1, 100)
    double3 xformOp:translate = (0.013, 4, -0.021)
    float3 xformOp:rotateXYZ = (-90, 0, 0)
    uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateXYZ"]
}}
""")
    return path


def ground_points(cam, size):
    """World point on y = 0 under each pixel centre (image rows top first)."""
    w, h = size
    inv = np.linalg.inv(cam.projection(w / h) @ cam.view)
    gx, gy = np.meshgrid((np.arange(w) + 0.5) / w * 2 - 1, 1 - (np.arange(h) + 0.5) / h * 2)
    ends = [np.stack([gx, gy, np.full_like(gx, z), np.ones_like(gx)], -1) @ inv.T for z in (-1.0, 1.0)]
    near, far = (e[..., :3] / e[..., 3:] for e in ends)
    t = -near[..., 1] / (far[..., 1] - near[..., 1])
    return near + t[..., None] * (far - near)


@pytest.mark.gl
def test_l_shape_render_matches_the_analytic_l(tmp_path):
    stage = l_stage(tmp_path)
    profile = tiny_profile(tmp_path, 480, 320)
    out = tmp_path / "l.exr"
    passkit.render(str(stage), str(out), pipeline="forward", profile=str(profile), camera="/Cam", aovs=["normals"])
    px, spec = read_image(str(out))
    assert spec.channelnames[-1] == "normals.A"
    drawn = px[..., -1] > 0.5
    session = Session(str(stage), str(profile), "forward", camera="/Cam")
    ground = ground_points(session.scene_at(session.default_time()).camera, (480, 320))
    analytic = in_l(ground[..., 0] + 1, 1 - ground[..., 2])
    assert analytic.sum() > 20000
    assert iou(drawn, analytic) >= 0.98, iou(drawn, analytic)
    assert np.allclose(px[..., 3:6][drawn].mean(0), [0, 1, 0], atol=1e-3)  # front face up


@pytest.mark.parametrize("shape", ["star", "comb", "L"])
@pytest.mark.parametrize("seed", [None, 3])
def test_concave_area_equals_shoelace(shape, seed):
    xy = {"star": star(), "comb": comb(), "L": L_SHAPE}[shape]
    assert shoelace(xy) > 0
    rot = None if seed is None else random_rotation(seed)
    p = embed(xy, rot, offset=(10.0, -3.0, 7.0) if seed is not None else (0.0, 0.0, 0.0))
    tris, _ = one_face(p)
    assert len(xy) - 4 <= len(tris) <= len(xy) - 2  # zero-area slivers along collinear corners are left out
    n = newell(p) / np.linalg.norm(newell(p))
    signed = tri_vector_areas(p, tris) @ n
    assert np.all(signed > 0)  # every triangle faces the polygon's way ...
    assert abs(signed.sum() - shoelace(xy)) < 1e-9  # ... so equal area means no overlap and no gap
    assert inside(xy, xy[tris].mean(1)).all()  # and every triangle lies inside
    assert (tri_vector_areas(p, plain_fan([len(xy)])) @ n).min() < 0  # where the fan from corner 0 folds over


def test_non_planar_hexagon():
    # a concave hexagon (an arrow) bent out of its plane
    xy = np.array([(0, 0), (2, 0), (2, 2), (1, 0.8), (0, 2), (0.5, 1.0)], np.float64)
    z = np.array([0.0, 0.15, -0.1, 0.2, 0.05, -0.15])
    p = np.c_[xy, z] @ random_rotation(7).T
    tris, _ = one_face(p)
    assert len(tris) == 4 and set(tris.ravel()) == set(range(6))
    n = newell(p) / np.linalg.norm(newell(p))
    signed = tri_vector_areas(p, tris) @ n
    assert np.all(signed > 0)
    assert abs(signed.sum() - np.linalg.norm(newell(p)) / 2) < 1e-9  # area of the projection on the Newell plane
    fan_signed = tri_vector_areas(p, plain_fan([6])) @ n
    assert fan_signed.min() < 0  # the fan folds over here: this face needed earcut


def test_non_convex_quad():
    dart = np.array([(0, 0), (1, 0.4), (2, 0), (1, 2)], np.float64)  # reflex at corner 1: fan (0, 2) leaves the quad
    p = embed(dart)
    tris, _ = one_face(p)
    assert set(map(frozenset, tris.tolist())) == {frozenset({0, 1, 3}), frozenset({1, 2, 3})}
    assert np.all(tri_vector_areas(p, tris)[:, 2] > 0)
    # reflex at corner 0: the fan's diagonal (0, 2) is the right one, so the fan is kept as is
    p = embed(np.roll(dart, -1, axis=0))
    assert np.array_equal(one_face(p)[0], plain_fan([4]))


# ---------------------------------------------------------------------------
# Winding
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("seed", range(4))
def test_winding_follows_the_newell_normal_and_left_handed_flips_it(seed):
    rng = np.random.default_rng(seed)
    polys = [L_SHAPE, star(7), comb(4), np.c_[np.cos(np.linspace(0, 2 * np.pi, 9)[:-1]), np.sin(np.linspace(0, 2 * np.pi, 9)[:-1])]]
    rot = random_rotation(seed)
    for xy in polys:
        for direction in (1, -1):  # authored counter-clockwise or clockwise in the plane
            p = embed(xy[::direction], rot, rng.normal(size=3))
            n = newell(p)
            right, _ = one_face(p)
            left, _ = one_face(p, left_handed=True)
            assert np.all(tri_vector_areas(p, right) @ n > 0)
            assert np.all(tri_vector_areas(p, left) @ n < 0)
            assert np.array_equal(left, right[:, [0, 2, 1]])


HEADER = '#usda 1.0\n(\n    upAxis = "Y"\n    metersPerUnit = 1\n)\n'


def scene_of(tmp_path, body: str):
    path = tmp_path / "s.usda"
    path.write_text(HEADER + body)
    return extract_scene(open_stage(path))


def test_left_handed_concave_mesh_faces_its_front(tmp_path):
    scene = extract_scene(open_stage(l_stage(tmp_path, left_handed=True)))
    mesh = scene.meshes[0]
    tris = mesh.parts[0].indices
    assert len(tris) == 4
    p = mesh.positions.astype(np.float64)
    # the corners run counter-clockwise seen from +Y, so a leftHanded mesh's front is -Y
    assert np.all(tri_vector_areas(p, tris)[:, 1] < 0)
    assert abs(tri_vector_areas(p, tris)[:, 1].sum() + 3.0) < 1e-6
    assert np.allclose(mesh.normals, [0, -1, 0], atol=1e-6)


# ---------------------------------------------------------------------------
# Degenerate faces, holes, face bookkeeping
# ---------------------------------------------------------------------------


def test_degenerate_faces_dropped_with_one_warning_per_mesh(tmp_path, caplog):
    body = """
def Mesh "A"
{
    uniform token subdivisionScheme = "none"
    int[] faceVertexCounts = [4, 2, 4, 3, 3, 3, 1]
    int[] faceVertexIndices = [0, 1, 2, 3,  0, 1,  0, 1, 1, 0,  0, 1, 4,  0, 1, 5,  0, 4, 4,  2]
    point3f[] points = [(0,0,0), (1,0,0), (1,1,0), (0,1,0), (nan,0,0), (2,0,0)]
}
def Mesh "B"
{
    uniform token subdivisionScheme = "none"
    int[] faceVertexCounts = [3, 3]
    int[] faceVertexIndices = [0, 1, 2, 2, 2, 2]
    point3f[] points = [(0,0,0), (1,0,0), (0,1,0)]
}
def Mesh "C"
{
    uniform token subdivisionScheme = "none"
    int[] faceVertexCounts = [3]
    int[] faceVertexIndices = [0, 1, 2]
    point3f[] points = [(0,0,0), (1,0,0), (0,1,0)]
}
"""
    with caplog.at_level(logging.WARNING, logger="passkit"):
        scene = scene_of(tmp_path, body)
    warnings = [r.getMessage() for r in caplog.records if r.name == "passkit"]
    assert len(warnings) == 2, warnings
    (a_msg,) = [w for w in warnings if w.startswith("/A:")]
    (b_msg,) = [w for w in warnings if w.startswith("/B:")]
    assert "dropped 6 degenerate face" in a_msg  # 2 corners, repeated points, NaN point, collinear, NaN again, 1 corner
    assert "dropped 1 degenerate face" in b_msg
    meshes = {m.path: m for m in scene.meshes}
    assert meshes["/A"].triangle_count == 2 and meshes["/B"].triangle_count == 1 and meshes["/C"].triangle_count == 1


@pytest.mark.gl
def test_nan_points_render_like_the_clean_mesh(tmp_path):
    # default pipeline (light pre-pass, cascaded shadows) and the default camera, which frames
    # the scene bounds: a NaN point must change nothing, bounds included
    sun = 'def DistantLight "Sun"\n{\n    bool inputs:normalize = 1\n    float inputs:intensity = 1\n    float3 xformOp:rotateXYZ = (-60, 20, 0)\n    uniform token[] xformOpOrder = ["xformOp:rotateXYZ"]\n}\n'
    profile = tiny_profile(tmp_path, inherits="iphone4s")
    images = []
    for nan_face in (False, True):
        stage = l_stage(tmp_path / str(nan_face), nan_face=nan_face)
        stage.write_text(stage.read_text() + sun)
        out = tmp_path / f"{nan_face}.png"
        passkit.render(str(stage), str(out), profile=str(profile))
        images.append(read_image(str(out))[0])
    lit = images[0].max(-1) > 0.05
    assert 500 < lit.sum() < 0.5 * lit.size  # the L is in view, and not all of it
    assert np.array_equal(images[0], images[1])


def test_hole_faces_are_not_drawn_and_faces_keep_their_index(tmp_path, caplog):
    # a row of faces: quad, L (concave), quad, quad
    pts = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)] + [(x / 2 + 1, y / 2, 0) for x, y in L_SHAPE]
    pts += [(2, 0, 0), (3, 0, 0), (3, 1, 0), (2, 1, 0), (3, 0, 0), (4, 0, 0), (4, 1, 0), (3, 1, 0)]
    counts = [4, 6, 4, 4]
    assert np.array_equal(build_geometry(np.array(pts), counts, np.arange(18)).tri_face, [0, 0, 1, 1, 1, 1, 2, 2, 3, 3])
    for holes, faces in (([1, 3], [0, 0, 2, 2]), ([0, 2, 7, -1], [1, 1, 1, 1, 3, 3])):  # out-of-range entries ignored
        geo = build_geometry(np.array(pts), counts, np.arange(18), holes=np.array(holes))
        assert np.array_equal(geo.tri_face, faces)
    points = ", ".join(f"({x}, {y}, {z})" for x, y, z in pts)
    body = f"""
def Mesh "M"
{{
    uniform token subdivisionScheme = "none"
    int[] faceVertexCounts = {counts}
    int[] faceVertexIndices = {list(range(18))}
    point3f[] points = [{points}]
    int[] holeIndices = [1, 3]
}}
"""
    with caplog.at_level(logging.WARNING, logger="passkit"):
        scene = scene_of(tmp_path, body)
    assert scene.meshes[0].triangle_count == 4
    assert not [r for r in caplog.records if r.name == "passkit"]  # holes are not degenerate faces


def test_concave_face_keeps_its_subset_and_uniform_primvar(tmp_path):
    body = """
def Material "Red" { token outputs:surface.connect = </Red/S.outputs:surface>
    def Shader "S" { uniform token info:id = "UsdPreviewSurface"
        color3f inputs:diffuseColor = (1, 0, 0)
        token outputs:surface
    }
}
def Mesh "M"
{
    uniform token subdivisionScheme = "none"
    int[] faceVertexCounts = [4, 6]
    int[] faceVertexIndices = [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
    point3f[] points = [(-2,0,0), (-1,0,0), (-1,1,0), (-2,1,0), (2,0,0), (2,1,0), (1,1,0), (1,2,0), (0,2,0), (0,0,0)]
    color3f[] primvars:displayColor = [(0, 1, 0), (0, 0, 1)] (interpolation = "uniform")
    normal3f[] normals = [(0, 0, 1), (0, 0, 1)] (interpolation = "uniform")
    def GeomSubset "l" (prepend apiSchemas = ["MaterialBindingAPI"])
    {
        uniform token elementType = "face"
        uniform token familyName = "materialBind"
        int[] indices = [1]
        rel material:binding = </Red>
    }
}
"""
    mesh = scene_of(tmp_path, body).meshes[0]
    by_subset = {p.subset: p for p in mesh.parts}
    assert len(by_subset[None].indices) == 2 and len(by_subset["/M/l"].indices) == 4
    l_tris = by_subset["/M/l"].indices
    p = mesh.positions.astype(np.float64)
    assert abs(tri_vector_areas(p, l_tris)[:, 2].sum() - 3.0) < 1e-6 and np.all(tri_vector_areas(p, l_tris)[:, 2] > 0)
    assert np.all(p[l_tris][..., 0] >= 0)  # the L's triangles use the L's points only


# ---------------------------------------------------------------------------
# Convex faces stay on the fan
# ---------------------------------------------------------------------------


def test_convex_meshes_keep_exactly_the_fan():
    rng = np.random.default_rng(5)
    n = 21
    g = np.stack(np.meshgrid(np.arange(n), np.arange(n), indexing="ij"), -1).reshape(-1, 2).astype(np.float64)
    pts = np.c_[g + rng.uniform(-0.2, 0.2, g.shape), rng.uniform(-0.3, 0.3, len(g))]  # non-planar, convex from above
    i = np.arange(n - 1)
    a = (i[:, None] * n + i[None, :]).reshape(-1)
    quads = np.stack([a, a + n, a + n + 1, a + 1], 1).reshape(-1)
    counts = np.full(len(a), 4)
    geo = build_geometry(pts, counts, quads)
    assert np.array_equal(geo.triangles, quads[plain_fan(counts)])
    assert np.array_equal(geo.tri_face, np.repeat(np.arange(len(a)), 2))
    # mixed convex faces: triangle, quad, pentagon, 24-gon
    ring = lambda k, r=1.0, c=0.0: [(c + r * np.cos(t), r * np.sin(t), 0.1 * np.sin(3 * t)) for t in np.linspace(0, 2 * np.pi, k + 1)[:-1]]
    mixed = ring(3) + ring(4, c=3) + ring(5, c=6) + ring(24, c=9)
    counts = np.array([3, 4, 5, 24])
    geo = build_geometry(np.array(mixed), counts, np.arange(36), left_handed=True)
    assert np.array_equal(geo.triangles, plain_fan(counts)[:, [0, 2, 1]])


def test_negative_counts_are_a_clear_error():
    from passkit.errors import PasskitError

    with pytest.raises(PasskitError, match="^/Bad: faceVertexCounts"):
        build_geometry(np.zeros((3, 3)), [-1, 4], [0, 1, 2], where="/Bad")
