"""Mesh geometry: triangulation, normals, uvs and per-face part assignment (all numpy-vectorised).

Rules (also in ``docs/attributes.md``):

* Polygons are triangulated by :func:`passkit.core.scene.triangulate.triangulate`:
  the fan from the first corner where it is valid (every triangle and convex
  face), mapbox-earcut in the face's Newell plane otherwise (concave and
  non-planar faces). ``holeIndices`` faces are not drawn; degenerate faces
  (< 3 corners, zero area, non-finite points) are dropped with one warning per
  mesh. ``orientation = "leftHanded"`` flips the winding so every triangle is
  counter-clockwise seen from its front; ``Geometry.tri_face`` keeps each
  triangle's USD face.
* Normals: ``primvars:normals`` if authored, else ``normals``, with any
  interpolation (constant, uniform, vertex/varying, faceVarying; indexed
  primvars are flattened). Without authored normals, each USD point gets the
  area-weighted mean of the normals of the triangles using it (smooth shading
  across every face sharing the point).
* UVs: ``primvars:st``, else the first ``texCoord2f[]`` primvar, any interpolation.
* If any attribute varies per face or per corner, vertices are expanded per
  corner and then deduplicated on (point, normal, uv); ``point_indices`` maps
  every vertex back to its USD point.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pxr import Sdf, Usd, UsdGeom

from .triangulate import triangulate

_PER_POINT = ("vertex", "varying")


@dataclass
class Geometry:
    positions: np.ndarray  # (V, 3) float32
    normals: np.ndarray  # (V, 3) float32
    point_indices: np.ndarray  # (V,) int32
    uvs: np.ndarray | None  # (V, 2) float32
    triangles: np.ndarray  # (T, 3) uint32
    tri_face: np.ndarray  # (T,) int64: the USD face each triangle comes from
    face_count: int


@dataclass
class Attr:
    """A primvar-like value with its interpolation."""

    values: np.ndarray  # (N, C)
    interpolation: str


def _primvar(prim: Usd.Prim, name: str, time) -> Attr | None:
    pv = UsdGeom.PrimvarsAPI(prim).GetPrimvar(name)
    if not pv or not pv.HasValue():
        return None
    value = pv.ComputeFlattened(time)
    if value is None or len(value) == 0:
        return None
    arr = np.asarray(value, np.float32)
    return Attr(arr.reshape(len(arr), -1), str(pv.GetInterpolation()))


def read_normals(mesh: UsdGeom.Mesh, time) -> Attr | None:
    """``primvars:normals`` (preferred) or ``normals``."""
    attr = _primvar(mesh.GetPrim(), "normals", time)
    if attr is not None:
        return attr
    n_attr = mesh.GetNormalsAttr()
    if n_attr and n_attr.HasValue():
        value = n_attr.Get(time)
        if value is not None and len(value):
            return Attr(np.asarray(value, np.float32).reshape(-1, 3), str(mesh.GetNormalsInterpolation()))
    return None


def read_uvs(prim: Usd.Prim, time) -> Attr | None:
    """``primvars:st``, else the first ``texCoord2f[]`` (or ``float2[]`` role texCoord) primvar."""
    attr = _primvar(prim, "st", time)
    if attr is not None:
        return attr
    for pv in UsdGeom.PrimvarsAPI(prim).GetPrimvarsWithValues():
        if pv.GetTypeName() == Sdf.ValueTypeNames.TexCoord2fArray:
            return _primvar(prim, pv.GetPrimvarName(), time)
    return None


def _expand(attr: Attr, corner_points: np.ndarray, corner_faces: np.ndarray, n_corners: int, n_points: int, n_faces: int, what: str, where: str) -> np.ndarray | None:
    """Attribute values per corner (None when the element count does not match)."""
    v, interp = attr.values, attr.interpolation
    if interp == "constant":
        return np.broadcast_to(v[0], (len(corner_points), v.shape[1]))
    if interp == "uniform":
        if len(v) < n_faces:
            return None
        return v[corner_faces]
    if interp in _PER_POINT:
        if len(v) < n_points:
            return None
        return v[corner_points]
    if interp == "faceVarying":
        if len(v) < n_corners:
            return None
        return v
    return None


def _normalize(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    length = np.linalg.norm(n, axis=1)
    ok = length > 1e-20
    out = np.zeros_like(n)
    out[ok] = n[ok] / length[ok, None]
    return out.astype(np.float32), ok


def area_weighted_normals(
    points: np.ndarray,
    triangles: np.ndarray,
    tri_face: np.ndarray | None = None,
    corner_points: np.ndarray | None = None,
    corner_faces: np.ndarray | None = None,
) -> np.ndarray:
    """Per-point normals: the area-weighted mean of the normals of the polygons using each point.

    With ``tri_face`` / ``corner_points`` / ``corner_faces`` the weights are whole
    polygons (the sum of a polygon's triangle cross products is twice its
    vector area), so the triangulation does not bias the result; without
    them each triangle counts on its own.
    """
    p = points.astype(np.float64)
    a, b, c = p[triangles[:, 0]], p[triangles[:, 1]], p[triangles[:, 2]]
    fn = np.cross(b - a, c - a)  # |fn| = 2 * area, so the sum is area-weighted
    acc = np.zeros((len(points), 3))
    if tri_face is not None and corner_points is not None and corner_faces is not None:
        n_faces = int(corner_faces.max()) + 1 if len(corner_faces) else 0
        face_n = np.stack([np.bincount(tri_face, weights=fn[:, k], minlength=n_faces) for k in range(3)], 1)
        corner_n = face_n[corner_faces]
        for axis in range(3):
            acc[:, axis] = np.bincount(corner_points, weights=corner_n[:, axis], minlength=len(points))
    else:
        for k in range(3):
            idx = triangles[:, k]
            for axis in range(3):
                acc[:, axis] += np.bincount(idx, weights=fn[:, axis], minlength=len(points))
    n, ok = _normalize(acc)
    n[~ok] = (0.0, 1.0, 0.0)
    return n


def build_geometry(
    points: np.ndarray,
    counts: np.ndarray,
    indices: np.ndarray,
    *,
    normals: Attr | None = None,
    uvs: Attr | None = None,
    left_handed: bool = False,
    holes: np.ndarray | None = None,
    where: str = "",
    warn=None,
) -> Geometry:
    """Triangulate a polygon mesh and lay its attributes out per vertex."""
    points = np.asarray(points, np.float32).reshape(-1, 3)
    counts = np.asarray(counts, np.int64).reshape(-1)
    indices = np.asarray(indices, np.int64).reshape(-1)
    n_points, n_faces, n_corners = len(points), len(counts), len(indices)

    if counts.sum() != n_corners or (n_faces and counts.min() < 0) or (n_corners and (indices.min() < 0 or indices.max() >= n_points)):
        from passkit.errors import PasskitError

        raise PasskitError(f"{where}: faceVertexCounts / faceVertexIndices do not match the points")

    corner_faces = np.repeat(np.arange(n_faces), counts)
    corner_tris, tri_face = triangulate(points, counts, indices, left_handed=left_handed, holes=holes, where=where, warn=warn)

    point_tris = indices[corner_tris] if len(corner_tris) else np.zeros((0, 3), np.int64)

    _smooth = []

    def smooth():
        if not _smooth:
            _smooth.append(area_weighted_normals(points, point_tris, tri_face, indices, corner_faces))
        return _smooth[0]

    def expand(attr, what):
        if attr is None:
            return None
        out = _expand(attr, indices, corner_faces, n_corners, n_points, n_faces, what, where)
        if out is None and warn is not None:
            warn(("count", what), "%s: %s has too few values for %s interpolation; ignoring it", where, what, attr.interpolation)
        return out

    split = any(a is not None and a.interpolation in ("uniform", "faceVarying") for a in (normals, uvs))
    if not split:
        # One vertex per USD point.
        if normals is not None:
            nv = expand(normals, "normals")
            if nv is not None:
                per_point = np.zeros((n_points, 3), np.float32)
                per_point[indices] = nv[:, :3]
                nrm, ok = _normalize(per_point)
                if not ok.all():
                    fallback = smooth()
                    nrm[~ok] = fallback[~ok]
            else:
                nrm = smooth()
        else:
            nrm = smooth()
        uv = None
        if uvs is not None:
            uc = expand(uvs, "st")
            if uc is not None:
                uv = np.zeros((n_points, 2), np.float32)
                uv[indices] = uc[:, :2]
        return Geometry(
            positions=points,
            normals=nrm,
            point_indices=np.arange(n_points, dtype=np.int32),
            uvs=uv,
            triangles=point_tris.astype(np.uint32),
            tri_face=tri_face,
            face_count=n_faces,
        )

    # Per-corner expansion, then dedupe.
    cols = [indices[:, None].astype(np.float64)]
    nc = expand(normals, "normals") if normals is not None else None
    if nc is None:
        pn = smooth()
        nc = pn[indices]
    nc, ok = _normalize(np.asarray(nc[:, :3], np.float32))
    if not ok.all():
        nc[~ok] = smooth()[indices[~ok]]
    cols.append(nc.astype(np.float64))
    uc = expand(uvs, "st") if uvs is not None else None
    if uc is not None:
        uc = np.asarray(uc[:, :2], np.float32)
        cols.append(uc.astype(np.float64))
    table = np.ascontiguousarray(np.concatenate(cols, axis=1))
    rows = table.view(np.dtype((np.void, table.dtype.itemsize * table.shape[1]))).reshape(-1)
    _, first_of, inverse = np.unique(rows, return_index=True, return_inverse=True)
    inverse = inverse.reshape(-1)
    # Keep vertices in first-use order (stable, cache friendly).
    order = np.argsort(first_of, kind="stable")
    remap = np.empty_like(order)
    remap[order] = np.arange(len(order))
    corner_to_vertex = remap[inverse]
    src = first_of[order]
    return Geometry(
        positions=points[indices[src]],
        normals=nc[src],
        point_indices=indices[src].astype(np.int32),
        uvs=None if uc is None else uc[src],
        triangles=corner_to_vertex[corner_tris].astype(np.uint32),
        tri_face=tri_face,
        face_count=n_faces,
    )


def mesh_geometry(mesh: UsdGeom.Mesh, time, warn=None) -> Geometry:
    """Triangulated geometry of a ``UsdGeom.Mesh`` at ``time`` (object space, USD units)."""
    prim = mesh.GetPrim()
    where = str(prim.GetPath())
    points = mesh.GetPointsAttr().Get(time)
    counts = mesh.GetFaceVertexCountsAttr().Get(time)
    indices = mesh.GetFaceVertexIndicesAttr().Get(time)
    if points is None or counts is None or indices is None:
        return build_geometry(np.zeros((0, 3)), np.zeros(0), np.zeros(0), where=where)
    holes = mesh.GetHoleIndicesAttr().Get(time)
    orientation = mesh.GetOrientationAttr().Get(time)
    return build_geometry(
        np.asarray(points),
        np.asarray(counts),
        np.asarray(indices),
        normals=read_normals(mesh, time),
        uvs=read_uvs(prim, time),
        left_handed=(orientation == UsdGeom.Tokens.leftHanded),
        holes=None if holes is None else np.asarray(holes),
        where=where,
        warn=warn,
    )


# ---------------------------------------------------------------------------
# Tessellated gprims
# ---------------------------------------------------------------------------

_CUBE_POINTS = np.array(
    [[-1, -1, -1], [1, -1, -1], [1, 1, -1], [-1, 1, -1], [-1, -1, 1], [1, -1, 1], [1, 1, 1], [-1, 1, 1]], np.float32
)
_CUBE_FACES = np.array(
    [[4, 5, 6, 7], [1, 0, 3, 2], [5, 1, 2, 6], [0, 4, 7, 3], [7, 6, 2, 3], [0, 1, 5, 4]], np.int64
)
_CUBE_NORMALS = np.array([[0, 0, 1], [0, 0, -1], [1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0]], np.float32)


def cube_geometry(cube: UsdGeom.Cube, time) -> Geometry:
    """A ``UsdGeom.Cube`` of edge ``size`` as 6 flat quads (12 triangles)."""
    size = float(cube.GetSizeAttr().Get(time) or 2.0)
    return build_geometry(
        _CUBE_POINTS * (size / 2),
        np.full(6, 4),
        _CUBE_FACES.reshape(-1),
        normals=Attr(_CUBE_NORMALS, "uniform"),
        where=str(cube.GetPath()),
    )


def sphere_geometry(sphere: UsdGeom.Sphere, time, segments: int = 32, rings: int = 16) -> Geometry:
    """A ``UsdGeom.Sphere`` as a UV sphere (``segments`` x ``rings``) with analytic normals."""
    radius = float(sphere.GetRadiusAttr().Get(time) or 1.0)
    theta = np.linspace(0, np.pi, rings + 1)[1:-1]  # interior rings
    phi = np.linspace(0, 2 * np.pi, segments, endpoint=False)
    t, p = np.meshgrid(theta, phi, indexing="ij")
    ring_pts = np.stack([np.sin(t) * np.cos(p), np.cos(t), -np.sin(t) * np.sin(p)], axis=-1).reshape(-1, 3)
    unit = np.concatenate([[[0, 1, 0]], ring_pts, [[0, -1, 0]]]).astype(np.float32)
    top, bottom = 0, len(unit) - 1

    def ring(i, j):
        return 1 + i * segments + (j % segments)

    faces, counts = [], []
    for j in range(segments):
        faces += [top, ring(0, j), ring(0, j + 1)]
        counts.append(3)
    for i in range(rings - 3 + 1):
        for j in range(segments):
            faces += [ring(i, j), ring(i + 1, j), ring(i + 1, j + 1), ring(i, j + 1)]
            counts.append(4)
    for j in range(segments):
        faces += [bottom, ring(rings - 2, j + 1), ring(rings - 2, j)]
        counts.append(3)
    return build_geometry(
        unit * radius,
        np.array(counts),
        np.array(faces),
        normals=Attr(unit, "vertex"),
        where=str(sphere.GetPath()),
    )


# ---------------------------------------------------------------------------
# Subsets
# ---------------------------------------------------------------------------


def material_subsets(imageable: UsdGeom.Imageable, face_count: int, time) -> list[tuple[Usd.Prim, np.ndarray]]:
    """``(subset prim, face indices)`` for each ``materialBind`` face GeomSubset, in order."""
    out = []
    for subset in UsdGeom.Subset.GetGeomSubsets(imageable, UsdGeom.Tokens.face, "materialBind"):
        idx = subset.GetIndicesAttr().Get(time)
        if idx is None:
            continue
        faces = np.asarray(idx, np.int64)
        faces = faces[(faces >= 0) & (faces < face_count)]
        out.append((subset.GetPrim(), faces))
    return out
