"""UsdGeom gprims: solids against 256-segment meshes in both pipelines, curves and points, bad input, doubleSided.

Reference meshes are built here with numpy (independently of
``passkit.core.scene.gprims``) and authored as ``UsdGeom.Mesh`` prims at the
same stage position as the gprim they check.
"""

from __future__ import annotations

import logging
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, UsdLux, UsdShade, Vt
from scenes import tiny_profile

import passkit
from passkit.core.output.image import read_image
from passkit.core.renderer import Session
from passkit.core.scene import gprims
from passkit.core.scene.camera import look_at
from passkit.core.scene.extract import extract_scene
from passkit.model import Camera

SIZE = (480, 320)

# name, schema, sizes, axis
SOLIDS = [
    ("sphere", "Sphere", {"radius": 1.0}, None),
    ("cylinder_x", "Cylinder", {"radius": 0.6, "height": 1.5}, "X"),
    ("cylinder_y", "Cylinder", {"radius": 0.6, "height": 1.5}, "Y"),
    ("cylinder_z", "Cylinder", {"radius": 0.6, "height": 1.5}, "Z"),
    ("cylinder_1", "Cylinder_1", {"radiusBottom": 0.8, "radiusTop": 0.3, "height": 1.6}, "Y"),
    ("cone", "Cone", {"radius": 0.7, "height": 1.8}, "Z"),
    ("capsule", "Capsule", {"radius": 0.4, "height": 1.2}, "X"),
    ("capsule_1", "Capsule_1", {"radiusBottom": 0.5, "radiusTop": 0.25, "height": 1.0}, "Y"),
    ("plane", "Plane", {"width": 2.0, "length": 1.2}, "X"),
]
AXIS_INDEX = {"X": 0, "Y": 1, "Z": 2, None: 2}


# --------------------------------------------------------------------------- numpy references


def arc(cz, r, lat0, lat1, steps=128):
    lat = np.linspace(lat0, lat1, steps + 1)
    return np.stack([r * np.cos(lat), cz + r * np.sin(lat)], 1)


def capsule1_latitude(rb, rt, h):
    """The tangent of two circles of radii rb, rt whose centres are h apart touches both at latitude asin((rb - rt) / h)."""
    return math.asin((rb - rt) / h)


def profile(schema, s):
    """(radius, height) rows from the bottom pole to the top pole of each solid of revolution (spine = +height)."""
    if schema == "Sphere":
        return arc(0, s["radius"], -np.pi / 2, np.pi / 2)
    if schema in ("Cylinder", "Cylinder_1", "Cone"):
        h = s["height"]
        rb = s.get("radiusBottom", s.get("radius"))
        rt = {"Cone": 0.0, "Cylinder": s.get("radius")}.get(schema, s.get("radiusTop"))
        return np.array([[0, -h / 2], [rb, -h / 2], [rt, h / 2], [0, h / 2]], float)
    h = s["height"]
    rb, rt = s.get("radiusBottom", s.get("radius")), s.get("radiusTop", s.get("radius"))
    lat = capsule1_latitude(rb, rt, h) if rb != rt else 0.0
    return np.concatenate([arc(-h / 2, rb, -np.pi / 2, lat), arc(h / 2, rt, lat, np.pi / 2)])


def revolve(rows: np.ndarray, axis: str | None, segments: int = 256):
    """A closed Mesh (points, counts, indices) revolving ``rows`` about the axis; rows at radius 0 make fans."""
    phi = 2 * np.pi * np.arange(segments) / segments
    r, z = rows[:, 0:1], rows[:, 1:2]
    local = np.stack([r * np.cos(phi), r * np.sin(phi), np.broadcast_to(z, (len(rows), segments))], -1).reshape(-1, 3)
    spine = AXIS_INDEX[axis]
    others = [i for i in range(3) if i != spine]
    points = np.zeros_like(local)
    points[:, others[0]], points[:, others[1]], points[:, spine] = local[:, 0], local[:, 1], local[:, 2]
    i, j = np.meshgrid(np.arange(len(rows) - 1), np.arange(segments), indexing="ij")
    a, b = i * segments + j, i * segments + (j + 1) % segments
    quads = np.stack([a, b, b + segments, a + segments], -1).reshape(-1)
    return points, np.full(len(quads) // 4, 4), quads


def plane_points(s, axis):
    w, l = s["width"] / 2, s["length"] / 2
    width_axis, length_axis = {"X": (2, 1), "Y": (0, 2), "Z": (0, 1)}[axis]  # from the Plane schema's documentation
    p = np.zeros((4, 3))
    p[:, width_axis] = [-w, w, w, -w]
    p[:, length_axis] = [-l, -l, l, l]
    return p


def reference_mesh(schema, s, axis):
    if schema == "Plane":
        return plane_points(s, axis), np.array([4]), np.arange(4)
    return revolve(profile(schema, s), axis)


def solids_stage(path: Path) -> Path:
    """Each solid at /<name> and its reference at /<name>_ref, both under the same translated, rotated Xform."""
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    for name, schema, sizes, axis in SOLIDS:
        parent = UsdGeom.Xform.Define(stage, f"/{name}")
        parent.AddTranslateOp().Set(Gf.Vec3d(0.3, -0.2, 0.5))
        parent.AddRotateXYZOp().Set(Gf.Vec3f(10, 20, 0))
        prim = getattr(UsdGeom, schema).Define(stage, f"/{name}/shape").GetPrim()
        for attr, v in sizes.items():
            prim.GetAttribute(attr).Set(v)
        if axis:
            prim.GetAttribute("axis").Set(axis)
        ref = UsdGeom.Mesh.Define(stage, f"/{name}/ref")
        points, counts, indices = reference_mesh(schema, sizes, axis)
        ref.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(points.astype(np.float32)))
        ref.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(counts.astype(np.int32)))
        ref.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(indices.astype(np.int32)))
        ref.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
        ref.CreateDoubleSidedAttr(True)  # the silhouette, whatever the reference's winding
    stage.GetRootLayer().Save()
    return path


def framing(mesh, direction) -> Camera:
    """A 50 mm camera looking at the mesh's centre from ``direction``, as near as keeps every vertex within 96% of the half height."""
    p = mesh.positions.astype(np.float64) @ mesh.world[:3, :3].T + mesh.world[:3, 3]
    centre = (p.min(0) + p.max(0)) / 2
    radius = float(np.linalg.norm(p - centre, axis=1).max())
    ahead = np.asarray(direction, float) / np.linalg.norm(direction)
    limit = 0.96 * math.atan(12 / 50)

    def widest(d):  # largest angle of a vertex off the view axis, seen from distance d
        rel = p - (centre + ahead * d)
        return np.arccos(np.clip(-(rel @ ahead) / np.linalg.norm(rel, axis=1), -1, 1)).max()

    lo, hi = radius * 1.01, radius * 100
    for _ in range(50):
        lo, hi = (lo, (lo + hi) / 2) if widest((lo + hi) / 2) < limit else ((lo + hi) / 2, hi)
    d = hi
    return Camera(None, look_at(centre + ahead * d, centre), 50.0, 36.0, 24.0, (d - radius) * 0.9, (d + radius) * 1.1)


def views(name, mesh) -> list[np.ndarray]:
    """An oblique view, and for round solids the view down the spine (a circle filling the frame height)."""
    oblique = np.array([0.9, 0.6, 1.0])
    if name == "plane":
        return [-oblique]  # from behind: a Plane is double-sided by its schema fallback
    spine = mesh.world[:3, :3] @ np.eye(3)[AXIS_INDEX[dict((n, a) for n, _, _, a in SOLIDS)[name]]]
    return [oblique, spine]


def dilate(m):
    """Pixels with a set pixel among their 8 neighbours or themselves."""
    h, w = m.shape
    padded = np.pad(m, 1)
    return np.any([padded[1 + dy : 1 + dy + h, 1 + dx : 1 + dx + w] for dy in (-1, 0, 1) for dx in (-1, 0, 1)], axis=0)


@pytest.fixture(scope="module")
def solids(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("solids")
    return solids_stage(tmp / "solids.usda"), tiny_profile(tmp, *SIZE)


@pytest.mark.gl
@pytest.mark.parametrize("pipeline", ["lpp", "forward"])
def test_solids_match_256_segment_meshes_within_one_pixel(solids, pipeline):
    """Silhouette IoU >= 0.97 at 480x320, and every differing pixel touches the reference's edge (<= 1 px off)."""
    stage, profile = solids
    session = Session(str(stage), str(profile), pipeline)
    graph = session.compile(["depth"])
    session.prepare(graph)
    scene = session.scene_at(session.default_time())
    by_path = {m.path: m for m in scene.meshes}
    report = []
    try:
        for name, *_ in SOLIDS:
            shape, ref = by_path[f"/{name}/shape"], by_path[f"/{name}/ref"]
            for direction in views(name, ref):
                cam = framing(ref, direction)
                masks = []
                for mesh in (shape, ref):
                    session.draw(graph, replace(scene, meshes=[mesh], camera=cam, bounds=mesh.world_bounds))
                    masks.append(session.read("depth")[..., 0] < 1.0)
                got, want = masks
                iou = (got & want).sum() / (got | want).sum()
                edge = dilate(want) & dilate(~want)  # pixels within one pixel of the reference silhouette's edge
                stray = int(((got ^ want) & ~edge).sum())
                report.append((name, tuple(np.round(direction, 2)), float(iou), stray, int(want.sum())))
    finally:
        session.close()
    bad = [r for r in report if r[2] < 0.97 or r[3] > 0 or r[4] < 2000]
    assert not bad, f"{pipeline}: (shape, view, IoU, pixels more than 1 px off, reference pixels): {bad}"


# --------------------------------------------------------------------------- tessellation, numpy only


def extract(tmp_path, build, name="s.usda"):
    path = tmp_path / name
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    build(stage)
    stage.GetRootLayer().Save()
    return {m.path: m for m in extract_scene(Usd.Stage.Open(str(path))).meshes}


def face_normals(mesh):
    tris = np.concatenate([p.indices for p in mesh.parts]).astype(np.int64)
    p = mesh.positions.astype(np.float64)
    n = np.cross(p[tris[:, 1]] - p[tris[:, 0]], p[tris[:, 2]] - p[tris[:, 0]])
    area = np.linalg.norm(n, axis=1)
    keep = area > 1e-12
    return tris[keep], n[keep] / area[keep, None]


def test_solids_are_closed_outward_and_bounded_as_the_schema_says(tmp_path):
    """Counter-clockwise outward triangles, unit normals agreeing with them, and analytic bounds along each axis."""

    def build(stage):
        for name, schema, sizes, axis in SOLIDS:
            prim = getattr(UsdGeom, schema).Define(stage, f"/{name}").GetPrim()
            for attr, v in sizes.items():
                prim.GetAttribute(attr).Set(v)
            if axis:
                prim.GetAttribute("axis").Set(axis)
        UsdGeom.Cube.Define(stage, "/cube").CreateSizeAttr(3.0)

    meshes = extract(tmp_path, build)
    for name, schema, s, axis in SOLIDS + [("cube", "Cube", {"size": 3.0}, None)]:
        m = meshes[f"/{name}"]
        tris, fn = face_normals(m)
        assert np.allclose(np.linalg.norm(m.normals, axis=1), 1, atol=1e-5), name
        vertex_n = m.normals[tris].mean(1)
        assert np.all(np.einsum("ij,ij->i", fn, vertex_n) > 0.9), name  # analytic normals agree with the winding
        if schema != "Plane":  # convex solids around the origin: every triangle faces away from it
            assert np.all(np.einsum("ij,ij->i", fn, m.positions[tris].mean(1)) > 0), name
        lo, hi = m.positions.min(0), m.positions.max(0)
        k = AXIS_INDEX[axis]
        across = [i for i in range(3) if i != k]
        if schema in ("Capsule", "Capsule_1"):
            rb, rt = s.get("radiusBottom", s.get("radius")), s.get("radiusTop", s.get("radius"))
            assert lo[k] == pytest.approx(-s["height"] / 2 - rb, abs=1e-6) and hi[k] == pytest.approx(s["height"] / 2 + rt, abs=1e-6), name
            assert np.allclose(hi[across], max(rb, rt), atol=1e-6) and np.allclose(lo[across], -max(rb, rt), atol=1e-6), name
        elif schema in ("Cylinder", "Cylinder_1", "Cone"):
            r = max(s.get("radius", 0), s.get("radiusBottom", 0), s.get("radiusTop", 0))
            assert np.allclose([lo[k], hi[k]], [-s["height"] / 2, s["height"] / 2], atol=1e-6), name
            assert np.allclose(hi[across], r, atol=1e-6), name
        elif schema == "Sphere":
            assert np.allclose(lo, -1, atol=1e-6) and np.allclose(hi, 1, atol=1e-6)
        elif schema == "Cube":
            assert np.allclose(lo, -1.5) and np.allclose(hi, 1.5) and m.uvs is not None
        elif schema == "Plane":
            assert np.allclose(np.sort(m.positions, 0), np.sort(plane_points(s, axis), 0), atol=1e-6)
            assert np.allclose(fn, np.eye(3)[k]) and m.double_sided  # faces +axis; double-sided by the schema fallback
    capsule = meshes["/capsule"]  # height excludes the caps: the whole capsule spans height + 2 radius along X
    extent = capsule.positions.max(0) - capsule.positions.min(0)
    assert extent == pytest.approx([1.2 + 0.8, 0.8, 0.8], abs=1e-6)
    cone = meshes["/cone"]
    assert cone.positions[:, 2].max() == pytest.approx(0.9) and np.all(np.abs(cone.positions[cone.positions[:, 2] > 0.899][:, :2]) < 1e-6)  # apex at +height/2


def test_caps_are_flat_with_their_own_vertices(tmp_path):
    def build(stage):
        UsdGeom.Cylinder.Define(stage, "/Cyl")
        UsdGeom.Cone.Define(stage, "/Cone")

    m = extract(tmp_path, build)
    for path, z in (("/Cyl", 1.0), ("/Cone", -1.0)):
        mesh = m[path]
        rim = (np.abs(mesh.positions[:, 2] - z) < 1e-6) & (np.linalg.norm(mesh.positions[:, :2], axis=1) > 0.999)
        cap = rim & np.all(np.abs(mesh.normals - [0, 0, z]) < 1e-6, axis=1)
        side = rim & (np.abs(mesh.normals[:, 2] - z) > 0.1)
        assert cap.sum() > gprims.FINE.round and side.sum() > gprims.FINE.round, path  # the rim twice: cap and side normals
    cone = m["/Cone"]
    side = cone.normals[:, 2] > 0.1
    assert np.allclose(cone.normals[side][:, 2], 1 / math.sqrt(5), atol=1e-6)  # slope normal (h, r) / |.| for r = 1, h = 2



def test_storm_tessellation_has_usdimagings_segment_counts(tmp_path):
    """scene.tessellation = storm: OpenUSD 24.08's adapters' 10 segments around, a sphere's 10 latitude steps (rings at
    every 18 degrees, the equator among them), 4 per capsule hemisphere; the default fine density is finer."""

    def build(stage):
        UsdGeom.Sphere.Define(stage, "/Sphere")
        UsdGeom.Cylinder.Define(stage, "/Cyl")
        UsdGeom.Capsule.Define(stage, "/Cap")

    stage_path = tmp_path / "solids.usda"
    stage = Usd.Stage.CreateNew(str(stage_path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    build(stage)
    stage.GetRootLayer().Save()

    def rings(positions, axis):  # distinct heights along the spine, and distinct angles about it
        across = [i for i in range(3) if i != axis]
        angles = np.round(np.degrees(np.arctan2(positions[:, across[1]], positions[:, across[0]])), 3) % 360
        on_spine = np.linalg.norm(positions[:, across], axis=1) < 1e-6
        return np.unique(np.round(positions[:, axis], 5)), np.unique(angles[~on_spine])

    storm = {m.path: m for m in extract_scene(Usd.Stage.Open(str(stage_path)), tessellation="storm").meshes}
    fine = {m.path: m for m in extract_scene(Usd.Stage.Open(str(stage_path))).meshes}
    heights, angles = rings(storm["/Sphere"].positions, 2)  # poles on Z
    assert len(angles) == 10 and len(heights) == 11  # 10 latitude steps: 9 rings and the two poles
    np.testing.assert_allclose(np.sort(heights), np.sin(np.radians(np.arange(-90, 91, 18))), atol=1e-5)
    assert len(rings(storm["/Cyl"].positions, 2)[1]) == 10
    cap_heights, cap_angles = rings(storm["/Cap"].positions, 2)
    assert len(cap_angles) == 10 and len(cap_heights) == 2 * (4 + 1)  # each hemisphere: 4 steps, 5 rows (pole and rim)
    assert len(rings(fine["/Sphere"].positions, 2)[1]) == gprims.FINE.sphere and len(rings(fine["/Cyl"].positions, 2)[1]) == gprims.FINE.round
    assert gprims.STORM.sphere < gprims.FINE.sphere  # the default draws the finer silhouette


# --------------------------------------------------------------------------- curves and points


def weights(basis, t):
    return gprims.basis_weights(basis, np.array([t]))[0]


def test_basis_weights_hand_derived():
    assert np.allclose(weights("bezier", 0), [1, 0, 0, 0]) and np.allclose(weights("bezier", 1), [0, 0, 0, 1])
    assert np.allclose(weights("bezier", 0.5), [1 / 8, 3 / 8, 3 / 8, 1 / 8])
    assert np.allclose(weights("catmullRom", 0), [0, 1, 0, 0]) and np.allclose(weights("catmullRom", 1), [0, 0, 1, 0])
    assert np.allclose(weights("catmullRom", 0.5), [-1 / 16, 9 / 16, 9 / 16, -1 / 16])
    assert np.allclose(weights("bspline", 0), [1 / 6, 4 / 6, 1 / 6, 0]) and np.allclose(weights("bspline", 1), [0, 1 / 6, 4 / 6, 1 / 6])
    for basis in ("bezier", "bspline", "catmullRom"):
        for t in (0.0, 0.3, 0.7, 1.0):
            assert weights(basis, t).sum() == pytest.approx(1.0)


# P2, P3, P4 collinear: the two bezier segments meet smoothly
CONTROL = np.array([[0, 0, 0], [1, 1, 0], [2, 0.5, 0.5], [3, 1, 0], [4, 1.5, -0.5], [5, 1, 1], [6, 0, 0]], float)


def curve(stage, path, basis="bezier", wrap="nonperiodic", points=CONTROL, counts=None, widths=(0.1,), interpolation=None, kind="cubic"):
    c = UsdGeom.BasisCurves.Define(stage, path)
    c.CreateTypeAttr(kind)
    c.CreateBasisAttr(basis)
    c.CreateWrapAttr(wrap)
    c.CreatePointsAttr([Gf.Vec3f(*map(float, p)) for p in points])
    c.CreateCurveVertexCountsAttr(counts or [len(points)])
    if widths is not None:
        c.CreateWidthsAttr(list(widths))
    if interpolation:
        c.SetWidthsInterpolation(interpolation)
    return c


def ring_at(mesh, point, width, stretch=1.2):
    """True when the tube has a ring (6 sides) centred on ``point``, ``width / 2`` from it: the curve passes through.

    Up to ``stretch`` times wider across a bend: rings are mitred by the bend between samples.
    """
    unique = np.unique(mesh.positions, axis=0)
    d = np.linalg.norm(unique - point, axis=1)
    ring = np.argsort(d)[:6]
    return d[ring].min() > width / 2 * 0.999 and d[ring].max() < width / 2 * stretch and np.allclose(unique[ring].mean(0), point, atol=1e-3 * width)


def test_curves_pass_through_the_points_of_their_basis(tmp_path):
    def build(stage):
        curve(stage, "/Bezier", "bezier")  # 7 vertices: 2 segments
        curve(stage, "/CatmullRom", "catmullRom")
        curve(stage, "/CatmullRomPeriodic", "catmullRom", "periodic")
        curve(stage, "/Bspline", "bspline")
        curve(stage, "/BsplinePinned", "bspline", "pinned")
        curve(stage, "/CatmullRomPinned", "catmullRom", "pinned")
        curve(stage, "/Linear", kind="linear")

    m = extract(tmp_path, build)
    w = 0.1
    P = CONTROL
    assert all(ring_at(m["/Bezier"], P[i], w) for i in (0, 3, 6))  # end points of each segment
    assert not ring_at(m["/Bezier"], P[1], w)  # handles are not on the curve
    assert all(ring_at(m["/CatmullRom"], P[i], w) for i in range(1, 6))  # interior points
    assert not ring_at(m["/CatmullRom"], P[0], w)  # nonperiodic: the first point only shapes the curve
    assert all(ring_at(m["/CatmullRomPeriodic"], P[i], w) for i in range(7))
    assert all(ring_at(m["/CatmullRomPinned"], P[i], w) for i in range(7))
    bspline_start = (P[0] + 4 * P[1] + P[2]) / 6
    assert ring_at(m["/Bspline"], bspline_start, w) and not ring_at(m["/Bspline"], P[1], w)
    assert ring_at(m["/BsplinePinned"], P[0], w) and ring_at(m["/BsplinePinned"], P[6], w)  # phantom points pin the ends
    assert all(ring_at(m["/Linear"], p, w, stretch=2.0) for p in P)  # sharp corners: mitres up to 1 / cos(60 deg)
    # cubic segments: 8 samples each; linear curves: their vertices only
    assert m["/Linear"].triangle_count == 2 * 6 * 6 + 2 * 4
    assert m["/Bezier"].triangle_count == 2 * 6 * 16 + 2 * 4
    assert m["/CatmullRomPeriodic"].triangle_count == 2 * 6 * 7 * 8  # closed: no caps


def test_tubes_are_outward_and_follow_their_widths(tmp_path):
    corner = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0]], float)

    def build(stage):
        curve(stage, "/Vertex", kind="linear", points=corner, widths=(0.1, 0.2, 0.3), interpolation="vertex")
        curve(stage, "/Varying", "bezier", points=CONTROL[:4], widths=(0.1, 0.3), interpolation="varying")
        curve(stage, "/Uniform", kind="linear", points=np.concatenate([corner, corner + 5]), counts=[3, 3], widths=(0.1, 0.4), interpolation="uniform")
        pts = UsdGeom.Points.Define(stage, "/Points")
        pts.CreatePointsAttr([(0, 0, 0), (2, 0, 0), (0, 3, 0)])
        pts.CreateWidthsAttr([0.2, 0.4, 0.6])
        pts.SetWidthsInterpolation("vertex")

    m = extract(tmp_path, build)
    assert ring_at(m["/Vertex"], corner[0], 0.1) and ring_at(m["/Vertex"], corner[2], 0.3)
    assert ring_at(m["/Varying"], CONTROL[0], 0.1) and ring_at(m["/Varying"], CONTROL[3], 0.3)
    assert ring_at(m["/Uniform"], corner[0], 0.1) and ring_at(m["/Uniform"], corner[2] + 5, 0.4)
    # the 90 degree corner is mitred: its ring lies on both segments' cylinders (radius 0.1 there), in the bisector plane
    p = m["/Vertex"].positions
    ring = p[np.linalg.norm(p - corner[1], axis=1) < 0.2]
    assert len(ring) == 6
    assert np.allclose(np.hypot(ring[:, 1], ring[:, 2]), 0.1, rtol=1e-4) and np.allclose(np.hypot(ring[:, 0] - 1, ring[:, 2]), 0.1, rtol=1e-4)
    for path in ("/Vertex", "/Varying", "/Points"):
        tris, fn = face_normals(m[path])
        assert np.all(np.einsum("ij,ij->i", fn, m[path].normals[tris].mean(1)) > 0.5), path
    points = m["/Points"]
    assert points.triangle_count == 3 * 20
    for i, (p, w) in enumerate(zip([(0, 0, 0), (2, 0, 0), (0, 3, 0)], (0.2, 0.4, 0.6))):
        own = points.point_indices == i
        assert np.allclose(np.linalg.norm(points.positions[own] - p, axis=1), w / 2, atol=1e-6)
    assert set(np.unique(m["/Vertex"].point_indices)) == {0, 1, 2}  # vertices map to control points (skinning)


def test_triangle_budget_draws_coarser_then_skips(tmp_path, caplog, monkeypatch):
    def build(stage):
        curve(stage, "/Hair", "bspline", points=np.tile(CONTROL, (10, 1)), counts=[7] * 10)
        pts = UsdGeom.Points.Define(stage, "/Dust")
        pts.CreatePointsAttr([(i, 0, 0) for i in range(10)])

    full = extract(tmp_path, build, "full.usda")
    assert full["/Hair"].triangle_count == 10 * (2 * 6 * 32 + 8) and full["/Dust"].triangle_count == 200
    monkeypatch.setattr(gprims, "MAX_PRIM_TRIANGLES", 1000)
    with caplog.at_level(logging.WARNING, logger="passkit"):
        coarse = extract(tmp_path, build, "coarse.usda")
    assert coarse["/Hair"].triangle_count == 10 * (2 * 3 * 16 + 2) and coarse["/Dust"].triangle_count == 200
    assert sum("/Hair" in r.getMessage() and "3 sides" in r.getMessage() for r in caplog.records) == 1
    monkeypatch.setattr(gprims, "MAX_PRIM_TRIANGLES", 150)
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="passkit"):
        fewer = extract(tmp_path, build, "fewer.usda")
    assert set(fewer) == {"/Dust"} and fewer["/Dust"].triangle_count == 80
    text = [r.getMessage() for r in caplog.records]
    assert sum(t.startswith("/Hair:") and "not drawn" in t for t in text) == 1 and sum(t.startswith("/Dust:") and "octahedra" in t for t in text) == 1


# --------------------------------------------------------------------------- bad input


BAD = """#usda 1.0
(
    upAxis = "Y"
    metersPerUnit = 1
)
def Sphere "NegativeSphere" {
    double radius = -1
}
def Cylinder "FlatCylinder" {
    double height = 0
}
def Cone "NegativeCone" {
    double radius = -0.5
}
def Capsule "BadCapsule" {
    double height = -1
}
def Plane "ZeroPlane" {
    double width = 0
}
def Cube "NanCube" {
    double size = nan
}
def BasisCurves "Empty" {
}
def BasisCurves "Mismatch" {
    int[] curveVertexCounts = [5]
    point3f[] points = [(0,0,0), (1,0,0)]
}
def BasisCurves "TooShort" {
    uniform token type = "cubic"
    int[] curveVertexCounts = [2, 4]
    point3f[] points = [(0,0,0), (1,0,0), (0,0,0), (1,1,0), (2,0,0), (3,1,0)]
    float[] widths = [0.1]
}
def BasisCurves "BadWidths" {
    uniform token type = "linear"
    int[] curveVertexCounts = [3]
    point3f[] points = [(0,0,0), (1,0,0), (1,1,0)]
    float[] widths = [0.1, 0.2] (interpolation = "vertex")
}
def BasisCurves "Hermite" {
    uniform token basis = "hermite"
    int[] curveVertexCounts = [4]
    point3f[] points = [(0,0,0), (1,0,0), (1,1,0), (0,1,0)]
}
def Points "NoPoints" {
}
def Points "PointWidths" {
    point3f[] points = [(0,0,0), (1,0,0), (2,0,0)]
    float[] widths = [0.1, 0.2] (interpolation = "vertex")
}
def BasisCurves "NoWidths" {
    uniform token type = "linear"
    int[] curveVertexCounts = [2]
    point3f[] points = [(0,0,0), (3,4,0)]
}
def Capsule "Sphere0" {
    double height = 0
}
"""


def test_bad_input_warns_once_naming_the_prim_and_never_raises(tmp_path, caplog):
    path = tmp_path / "bad.usda"
    path.write_text(BAD)
    stage = Usd.Stage.Open(str(path))
    with caplog.at_level(logging.WARNING, logger="passkit"):
        scene = extract_scene(stage)
    text = [r.getMessage() for r in caplog.records if r.name == "passkit"]
    drawn = {m.path for m in scene.meshes}
    # drawn: the valid curve of TooShort; BadWidths, PointWidths and NoWidths at 1% of their extent; a capsule of height 0
    assert drawn == {"/TooShort", "/BadWidths", "/PointWidths", "/NoWidths", "/Sphere0"}
    expected = {
        "/NegativeSphere": "radius = -1 must be > 0",
        "/FlatCylinder": "height = 0 must be > 0",
        "/NegativeCone": "radius = -0.5 must be > 0",
        "/BadCapsule": "height = -1 must be >= 0",
        "/ZeroPlane": "width = 0 must be > 0",
        "/NanCube": "size = nan must be > 0",
        "/Empty": "no points",
        "/Mismatch": "sum to 5 but there are 2 points",
        "/TooShort": "1 of 2 curves have too few vertices",
        "/BadWidths": "2 widths do not fit vertex interpolation (3 expected)",
        "/Hermite": "basis 'hermite' is not supported",
        "/NoPoints": "Points has no points",
        "/PointWidths": "2 widths do not fit vertex interpolation (3 expected); drawn 0.02 wide",
        "/NoWidths": "no widths authored; drawn 0.05 wide",
    }
    for prim, words in expected.items():
        hits = [t for t in text if t.startswith(prim + ":")]
        assert len(hits) == 1 and words in hits[0], (prim, hits)
    sphere0 = next(m for m in scene.meshes if m.path == "/Sphere0")
    assert np.allclose(np.linalg.norm(sphere0.positions, axis=1), 0.5, atol=1e-6)
    fallback = next(m for m in scene.meshes if m.path == "/PointWidths")  # points spanning 2 units: 0.02 wide
    assert np.allclose(np.linalg.norm(fallback.positions[:12], axis=1), gprims.FALLBACK_WIDTH * 2 / 2)


#: the prims of BAD that are not drawn at all (the others draw what is valid of them)
SKIPPED = ("/NegativeSphere", "/FlatCylinder", "/NegativeCone", "/BadCapsule", "/ZeroPlane", "/NanCube", "/Empty", "/Mismatch", "/Hermite", "/NoPoints")


@pytest.mark.gl
def test_bad_gprims_render_from_the_cli_without_a_traceback(tmp_path, capsys):
    """One ``passkit: warning:`` line per bad prim, and the image of the stage without the prims it skips."""
    from passkit.cli import main

    path = tmp_path / "bad.usda"
    path.write_text(BAD)
    profile = str(tiny_profile(tmp_path))
    assert main(["render", str(path), "-o", str(tmp_path / "bad.png"), "--profile", profile, "--pipeline", "forward"]) == 0
    lines = capsys.readouterr().err.splitlines()
    assert all(line.startswith(("passkit: warning: /", "passkit: info: ")) for line in lines), lines
    warned = [line.removeprefix("passkit: warning: ").split(":")[0] for line in lines if line.startswith("passkit: warning: ")]
    assert sorted(warned) == sorted([*SKIPPED, "/TooShort", "/BadWidths", "/PointWidths", "/NoWidths"])
    assert all(line.endswith("; not drawn") for line in lines if line.split(": ")[2] in SKIPPED)
    stage = Usd.Stage.Open(str(path))
    for prim in SKIPPED:
        stage.GetPrimAtPath(prim).SetActive(False)
    stage.GetRootLayer().Export(str(tmp_path / "valid.usda"))
    passkit.render(str(tmp_path / "valid.usda"), str(tmp_path / "valid.png"), profile=profile, pipeline="forward")
    image, valid = read_image(str(tmp_path / "bad.png"))[0], read_image(str(tmp_path / "valid.png"))[0]
    assert (image[..., :3].max(axis=2) > 0).sum() > 50  # the curves, points and the capsule of height 0 are drawn
    np.testing.assert_array_equal(image, valid)


# --------------------------------------------------------------------------- doubleSided in every pass


def quads_stage(path: Path, light_dir, facing: float, ground: bool = False) -> Path:
    """Two 1 x 1 quads at z = 0 facing ``facing`` * +Z (single-sided left, double-sided right), one DistantLight, a camera at -Z."""
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    mat = UsdShade.Material.Define(stage, "/Looks/Matte")
    shader = UsdShade.Shader.Define(stage, "/Looks/Matte/S")
    shader.CreateIdAttr("UsdPreviewSurface")
    shader.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).Set(Gf.Vec3f(0.5, 0.5, 0.5))
    shader.CreateInput("useSpecularWorkflow", Sdf.ValueTypeNames.Int).Set(1)
    shader.CreateInput("specularColor", Sdf.ValueTypeNames.Color3f).Set(Gf.Vec3f(0, 0, 0))
    mat.CreateSurfaceOutput().ConnectToSource(shader.ConnectableAPI(), "surface")
    for name, x, double in (("Single", -0.7, False), ("Double", 0.7, True)):
        quad = UsdGeom.Mesh.Define(stage, f"/{name}")
        corners = [(x - 0.5, -0.5, 0), (x + 0.5, -0.5, 0), (x + 0.5, 0.5, 0), (x - 0.5, 0.5, 0)]
        quad.CreatePointsAttr(corners if facing > 0 else corners[::-1])
        quad.CreateFaceVertexCountsAttr([4])
        quad.CreateFaceVertexIndicesAttr([0, 1, 2, 3])
        quad.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
        quad.CreateDoubleSidedAttr(double)
        UsdShade.MaterialBindingAPI.Apply(quad.GetPrim()).Bind(mat)
    if ground:  # a floor below the quads (which then hang horizontally, see the shadow test)
        g = UsdGeom.Mesh.Define(stage, "/Ground")
        g.CreatePointsAttr([(-5, -5, -2), (5, -5, -2), (5, 5, -2), (-5, 5, -2)])
        g.CreateFaceVertexCountsAttr([4])
        g.CreateFaceVertexIndicesAttr([0, 1, 2, 3])
        g.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
        UsdShade.MaterialBindingAPI.Apply(g.GetPrim()).Bind(mat)
    sun = UsdLux.DistantLight.Define(stage, "/Sun")
    sun.CreateNormalizeAttr(True)  # colour = intensity (no solid-angle factor)
    sun.CreateIntensityAttr(1.0)
    if ground:
        UsdLux.ShadowAPI.Apply(sun.GetPrim()).CreateShadowEnableAttr(True)
    d = np.asarray(light_dir, float) / np.linalg.norm(light_dir)
    sun.AddTransformOp().Set(Gf.Matrix4d().SetLookAt(Gf.Vec3d(*d), Gf.Vec3d(0, 0, 0), Gf.Vec3d(0, 1, 0)).GetInverse())
    cam = UsdGeom.Camera.Define(stage, "/Cam")
    cam.CreateFocalLengthAttr(30)
    cam.CreateHorizontalApertureAttr(36)
    cam.CreateVerticalApertureAttr(24)
    cam.CreateClippingRangeAttr(Gf.Vec2f(0.1, 100))
    cam.AddTransformOp().Set(Gf.Matrix4d().SetLookAt(Gf.Vec3d(0, 0, -3), Gf.Vec3d(0, 0, 0), Gf.Vec3d(0, 1, 0)).GetInverse())
    stage.GetRootLayer().Save()
    return path


@pytest.mark.gl
@pytest.mark.parametrize("pipeline", ["lpp", "forward"])
@pytest.mark.parametrize("cull", [False, True], ids=["both-faces", "cull-back-faces"])
def test_double_sided_quad_seen_from_behind_is_drawn_and_lit_by_its_facing_normal(tmp_path, pipeline, cull):
    """Quads facing +Z seen from -Z, lit from the camera's side: the double-sided one shades as if its normal were -Z
    (Lambert as Storm: 0.5 cos / pi), in the G-buffer + material passes and in forward shading. The single-sided one is drawn
    (as usdrecord draws it) with its own normal, facing away from the light: black; ``scene.cull_back_faces`` culls it."""
    light = np.array([0.3, 0.2, -1.0])
    stage = quads_stage(tmp_path / "quads.usda", light, facing=1.0)
    out = tmp_path / "quads.exr"
    passkit.render(str(stage), str(out), pipeline=pipeline, profile=str(tiny_profile(tmp_path)), camera="/Cam", aovs=["depth"] + (["normals"] if pipeline == "forward" else []),
                   overrides={"scene.cull_back_faces": cull})
    px, spec = read_image(str(out))
    rgb = px[..., :3]
    h, w = rgb.shape[:2]
    # camera at -Z looking at +Z: image left is world +X, so the double-sided quad (x = +0.7) is on the left
    double, single = rgb[h // 2 - 3 : h // 2 + 3, w // 2 - 20 : w // 2 - 14], rgb[h // 2 - 3 : h // 2 + 3, w // 2 + 14 : w // 2 + 20]
    lambert = 0.5 * (-light[2]) / np.linalg.norm(light) / np.pi  # UsdPreviewSurface as Storm: albedo / pi (F0 = 0 here)
    assert np.allclose(double, lambert, rtol=0.02), (double.mean(), lambert)
    assert np.all(single < 1e-3)
    names = list(spec.channelnames)
    depth = px[..., names.index("depth.Z")]
    single_depth = depth[h // 2 - 3 : h // 2 + 3, w // 2 + 14 : w // 2 + 20]
    assert np.all(single_depth == 1.0) if cull else np.all(single_depth < 1.0)  # culled from the depth pass too
    assert np.all(depth[h // 2 - 3 : h // 2 + 3, w // 2 - 20 : w // 2 - 14] < 1.0)
    if pipeline == "forward":
        n = px[..., [names.index(f"normals.{c}") for c in "RGB"]][h // 2, w // 2 - 17]
        assert np.allclose(n, [0, 0, -1], atol=1e-2)  # the facing normal


def shadow_behind_quads(stage: Path, tmp_path: Path, **settings) -> tuple[float, float]:
    """lpp + csm from a camera at (0, 4, 3): (largest shadow-mask value on the floor behind the double-sided quad,
    smallest behind the single-sided one)."""
    layer = Usd.Stage.Open(str(stage))
    cam = layer.GetPrimAtPath("/Cam")
    cam.GetAttribute("xformOp:transform").Set(Gf.Matrix4d().SetLookAt(Gf.Vec3d(0, 4, 3), Gf.Vec3d(0, 0, -2), Gf.Vec3d(0, 1, 0)).GetInverse())
    layer.GetRootLayer().Save()
    session = Session(str(stage), str(tiny_profile(tmp_path)), "lpp", "/Cam", overrides=settings)
    graph = session.compile(["shadow_mask", "depth"])
    session.prepare(graph)
    scene = session.scene_at(session.default_time())
    session.draw(graph, scene)
    mask, depth = session.read("shadow_mask")[..., 0], session.read("depth")[..., 0]
    session.close()
    h, w = depth.shape
    xs, ys = (np.arange(w) + 0.5) / w * 2 - 1, 1 - (np.arange(h) + 0.5) / h * 2
    gx, gy = np.meshgrid(xs, ys)
    ndc = np.stack([gx, gy, depth * 2 - 1, np.ones_like(gx)], -1)
    world = ndc @ np.linalg.inv(scene.camera.projection(w / h) @ scene.camera.view).T
    world = world[..., :3] / world[..., 3:]
    floor = (depth < 1) & (np.abs(world[..., 2] + 2) < 0.05) & (np.abs(world[..., 1]) < 0.35)
    behind_double = floor & (np.abs(world[..., 0] - 0.7) < 0.35)
    behind_single = floor & (np.abs(world[..., 0] + 0.7) < 0.35)
    assert behind_double.sum() > 10 and behind_single.sum() > 10
    return float(mask[behind_double].max()), float(mask[behind_single].min())


@pytest.mark.gl
def test_both_faces_cast_shadows_single_sided_culled_on_request(tmp_path):
    """csm: every caster casts with both faces, as in Storm's shadow pass; with ``scene.cull_back_faces`` the merged
    batch of single-sided casters culls back faces, double-sided ones are drawn unculled.

    The quads face -Z, away from a sun at +Z, above a floor at z = -2.
    """
    stage = quads_stage(tmp_path / "casters.usda", (0.0, 0.0, 1.0), facing=-1.0, ground=True)
    double, single = shadow_behind_quads(stage, tmp_path)
    assert double < 0.1 and single < 0.1
    double, single = shadow_behind_quads(stage, tmp_path, **{"scene.cull_back_faces": True})
    assert double < 0.1 and single > 0.9


def mirror(stage: Path, *paths: str) -> None:
    """Scale the prims by -1 in x (about their own origin: the quads trade places)."""
    layer = Usd.Stage.Open(str(stage))
    for path in paths:
        UsdGeom.Xformable(layer.GetPrimAtPath(path)).AddScaleOp().Set(Gf.Vec3f(-1, 1, 1))
    layer.GetRootLayer().Save()


@pytest.mark.gl
@pytest.mark.parametrize("pipeline", ["lpp", "forward"])
def test_mirrored_quads_keep_their_front(tmp_path, pipeline):
    """A world matrix with negative determinant turns the winding clockwise on screen: drawn with clockwise fronts,
    a mirrored single-sided quad facing the camera is not culled and both shade with their facing normal."""
    light = np.array([0.3, 0.2, -1.0])
    stage = quads_stage(tmp_path / "mirrored.usda", light, facing=-1.0)  # facing the camera at -Z
    mirror(stage, "/Single", "/Double")
    out = tmp_path / "mirrored.exr"
    passkit.render(str(stage), str(out), pipeline=pipeline, profile=str(tiny_profile(tmp_path)), camera="/Cam")
    rgb = read_image(str(out))[0][..., :3]
    h, w = rgb.shape[:2]
    lambert = 0.5 * (-light[2]) / np.linalg.norm(light) / np.pi  # UsdPreviewSurface as Storm: albedo / pi (F0 = 0 here)
    for x0 in (w // 2 - 20, w // 2 + 14):
        assert np.allclose(rgb[h // 2 - 3 : h // 2 + 3, x0 : x0 + 6], lambert, rtol=0.01)


@pytest.mark.gl
def test_mirrored_single_sided_caster_facing_the_light_shadows(tmp_path):
    """The merged caster batch reverses a mirrored mesh's triangles, so its front still faces the light."""
    stage = quads_stage(tmp_path / "mirrored_casters.usda", (0.0, 0.0, 1.0), facing=1.0, ground=True)
    mirror(stage, "/Single", "/Double")
    double, single = shadow_behind_quads(stage, tmp_path)  # mirrored in place: the single-sided quad is now at x = +0.7
    assert double < 0.1 and single < 0.1


def test_points_and_widths_of_other_types_warn_or_read_as_storm_does(tmp_path, caplog):
    """Curves and Points take ``points`` only as a float3 array (Storm's ``GetPoints``): an ``int`` or ``double3[]``
    draws nothing, one warning naming the prim and the type; a single (non-array) ``widths`` value is constant."""
    path = tmp_path / "types.usda"
    path.write_text(
        '#usda 1.0\n(\n    upAxis = "Y"\n    metersPerUnit = 1\n)\n'
        'def BasisCurves "IntCurve"\n{\n    int[] curveVertexCounts = [4]\n    int points = 7\n    float widths = 0.1\n}\n'
        'def BasisCurves "DoubleCurve"\n{\n    int[] curveVertexCounts = [4]\n    double3[] points = [(0,0,0), (1,0,0), (1,1,0), (0,1,0)]\n'
        '    float[] widths = [0.1]\n}\n'
        'def BasisCurves "ScalarWidth"\n{\n    uniform token type = "linear"\n    int[] curveVertexCounts = [2]\n'
        '    point3f[] points = [(0,0,0), (1,0,0)]\n    float widths = 0.1\n}\n'
        'def Points "DoublePoints"\n{\n    double3[] points = [(0,0,0)]\n}\n'
    )
    with caplog.at_level(logging.WARNING, logger="passkit"):
        scene = extract_scene(Usd.Stage.Open(str(path)))
    assert [m.path for m in scene.meshes] == ["/ScalarWidth"]
    tube = scene.meshes[0]
    np.testing.assert_allclose(np.linalg.norm(tube.positions[:, 1:], axis=1).max(), 0.05, atol=1e-4)  # the 0.1 constant width
    warnings = [r.getMessage() for r in caplog.records if r.name == "passkit" and r.levelno >= logging.WARNING]
    for prim, held in (("IntCurve", "int"), ("DoubleCurve", "double3[]"), ("DoublePoints", "double3[]")):
        assert sum(w.startswith(f"/{prim}: points hold {held},") for w in warnings) == 1, warnings
    assert len(warnings) == 3, warnings
