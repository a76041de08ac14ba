"""The triangles of USD meshes: what the renderer draws, and what plugins that need a surface read.

:func:`mesh_triangles` (collision shapes, queries) and :func:`mesh_surface`
(with the normals the renderer shades with) triangulate with the same code the
renderer draws with (every face of any size, holes, ``leftHanded``
orientation), so a collider is the surface the user sees. Object space, the
stage's units. The rest of the module is the renderer's mesh reading.

Rules (also in ``docs/attributes.md``):

* Polygons are triangulated by :func:`passkit.triangulate.triangulate`:
  the fan from the first corner where it is valid (every triangle and convex
  face), mapbox-earcut in the face's Newell plane otherwise (concave and
  non-planar faces). ``holeIndices`` faces are not drawn; degenerate faces
  (< 3 corners, zero area, non-finite points) are dropped with one warning per
  mesh. ``orientation = "leftHanded"`` flips the winding so every triangle is
  counter-clockwise seen from its front; ``Triangles.tri_face`` keeps each
  triangle's USD face.
* Points: a float3 array, as Storm reads them (:func:`read_points`); another
  value type draws nothing of the mesh, with one warning.
* Normals (:func:`read_normals`, Storm's rule): a polygonal mesh's
  ``primvars:normals`` if authored, else ``normals`` (a float3 array), with any
  interpolation (constant, uniform, vertex/varying, faceVarying; indexed
  primvars are flattened); a subdivision mesh's authored normals are not used.
  Without authored normals, each USD point gets the
  area-weighted mean of the normals of the triangles using it (smooth shading
  across every face sharing the point).
* UVs: ``primvars:st``, else the first ``texCoord2f[]`` primvar, any interpolation.
* If any attribute varies per face or per corner, vertices are expanded per
  corner and then deduplicated on (point, normal, uv); ``point_indices`` maps
  every vertex back to its USD point.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from pxr import Sdf, Usd, UsdGeom, Vt

from passkit.errors import PasskitError

from passkit.triangulate import triangulate

__all__ = ["mesh_surface", "mesh_triangles"]

_PER_POINT = ("vertex", "varying")


@dataclass
class Triangles:
    positions: np.ndarray  # (V, 3) float32
    normals: np.ndarray  # (V, 3) float32
    point_indices: np.ndarray  # (V,) int32
    uvs: np.ndarray | None  # (V, 2) float32
    triangles: np.ndarray  # (T, 3) uint32
    tri_face: np.ndarray  # (T,) int64: the USD face each triangle comes from
    face_count: int
    extra: dict[str, np.ndarray] = field(default_factory=dict)  # further primvars, (V, C) float32 each


@dataclass
class Attr:
    """A primvar-like value with its interpolation."""

    values: np.ndarray  # (N, C)
    interpolation: str


def primvar_rows(value, is_array: bool) -> np.ndarray | None:
    """A primvar value as (N, C) float32 rows: an array's elements, or one row for a single (non-array) value;
    None for a value that is not numbers (strings, tokens, assets)."""
    try:
        arr = np.asarray(value, np.float32)
    except (TypeError, ValueError):
        return None
    if arr.dtype.kind not in "fiub":
        return None
    if not is_array:
        return arr.reshape(1, -1)
    return arr.reshape(len(arr), -1) if arr.ndim else arr.reshape(1, 1)


def read_primvar(prim: Usd.Prim, name: str, time) -> Attr | None:
    """A primvar's flattened value as (N, C) float32 rows with its interpolation; None when unauthored, empty or not numbers."""
    pv = UsdGeom.PrimvarsAPI(prim).GetPrimvar(name)
    if not pv or not pv.HasValue():
        return None
    value = pv.ComputeFlattened(time)
    if value is None:
        return None
    arr = primvar_rows(value, pv.GetTypeName().isArray)
    if arr is None or len(arr) == 0:
        return None
    return Attr(arr, str(pv.GetInterpolation()))


def polygonal(mesh: UsdGeom.Mesh, time) -> bool:
    """Whether ``mesh`` is a polygon mesh (``subdivisionScheme = "none"``); USD's fallback is ``catmullClark``."""
    return mesh.GetSubdivisionSchemeAttr().Get(time) == UsdGeom.Tokens.none


def read_points(mesh: UsdGeom.PointBased, time, warn=None) -> np.ndarray | None:
    """``points`` of a Mesh, BasisCurves or Points as (V, 3) float32, read as Storm reads them
    (``UsdImagingGprimAdapter::GetPoints``): a float3 array (``point3f[]``, ``float3[]``, ``normal3f[]``,
    ``color3f[]``, ``vector3f[]``). Any other value type (``double3[]``, a single ``point3f``, ``int[]``) is no
    points (None; one warning naming the prim and the type): Storm draws nothing of that prim."""
    value = mesh.GetPointsAttr().Get(time)
    if value is None:
        return None
    if not isinstance(value, Vt.Vec3fArray):
        if warn is not None:
            where = mesh.GetPath()
            warn(("points type", str(where)), "%s: points hold %s, not a float3 array (point3f[]); not drawn, as in Storm", where, _type_of(value))
        return None
    return np.asarray(value, np.float32).reshape(-1, 3)


def _type_of(value) -> str:
    """The USD value type name of ``value`` (``double3[]``, ``int``) for a message, else its Python type."""
    name = Sdf.GetValueTypeNameForValue(value)
    return str(name) if name else type(value).__name__


def read_normals(mesh: UsdGeom.Mesh, time, warn=None) -> Attr | None:
    """Authored normals, read as Storm reads them (``UsdImagingMeshAdapter``): none on a subdivision mesh (only a
    polygonal one uses authored normals); else ``primvars:normals`` (preferred; a 3-vector array of any float type,
    any interpolation, indexed ones flattened) or ``normals``, which Storm takes only as a float3 array (``normal3f[]``,
    ``point3f[]``, ``float3[]``, ``color3f[]``, ``vector3f[]``). Anything else (``double3[]``, a single vector,
    ``int``) is no normals: computed instead, with one warning naming the prim and the type."""
    if not polygonal(mesh, time):
        return None
    where = mesh.GetPath()
    attr = read_primvar(mesh.GetPrim(), "normals", time)
    if attr is not None:
        if attr.values.shape[1] == 3:
            return attr
        if warn is not None:
            warn(("normals type", str(where)), "%s: primvars:normals has %d components per value, not 3; computing normals", where, attr.values.shape[1])
        return None
    n_attr = mesh.GetNormalsAttr()
    if n_attr and n_attr.HasValue():
        value = n_attr.Get(time)
        if value is None:
            return None
        if not isinstance(value, Vt.Vec3fArray):
            if warn is not None:
                warn(("normals type", str(where)), "%s: normals hold %s, not a float3 array (normal3f[]); computing normals, as Storm does", where, _type_of(value))
            return None
        if len(value):
            return Attr(np.asarray(value, np.float32).reshape(-1, 3), str(mesh.GetNormalsInterpolation()))
    return None


def read_uvs(prim: Usd.Prim, time, name: str = "st") -> Attr | None:
    """Primvar ``name`` (default ``st``), else the first ``texCoord2f[]`` (or ``float2[]`` role texCoord) primvar."""
    attr = read_primvar(prim, name, time)
    if attr is not None:
        return attr
    for pv in UsdGeom.PrimvarsAPI(prim).GetPrimvarsWithValues():
        if pv.GetTypeName() == Sdf.ValueTypeNames.TexCoord2fArray:
            return read_primvar(prim, pv.GetPrimvarName(), time)
    return None


def expected_count(interpolation: str, n_points: int, n_faces: int, n_corners: int) -> int | None:
    """How many values a primvar of ``interpolation`` needs on a mesh of this topology (None: any, constant)."""
    if interpolation == "constant":
        return None
    if interpolation == "uniform":
        return n_faces
    if interpolation in _PER_POINT:
        return n_points
    if interpolation == "faceVarying":
        return n_corners
    return -1  # unknown interpolation: nothing matches


def _expand(attr: Attr, corner_points: np.ndarray, corner_faces: np.ndarray, n_corners: int, n_points: int, n_faces: int, what: str, where: str) -> np.ndarray | None:
    """Attribute values per corner (None when the element count disagrees with the topology)."""
    v, interp = attr.values, attr.interpolation
    expected = expected_count(interp, n_points, n_faces, n_corners)
    if expected is None:
        return np.broadcast_to(v[0], (len(corner_points), v.shape[1])) if len(v) else None
    if len(v) != expected:
        return None
    if interp == "uniform":
        return v[corner_faces]
    if interp in _PER_POINT:
        return v[corner_points]
    return v


def _normalize(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit vectors (float32) and which rows had a usable length (in float64: a 1e38 normal normalises too)."""
    n = np.asarray(n, np.float64)
    length = np.linalg.norm(n, axis=1)
    ok = np.isfinite(length) & (length > 1e-20)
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
    extra: dict[str, Attr] | None = None,
    left_handed: bool = False,
    holes: np.ndarray | None = None,
    where: str = "",
    warn=None,
) -> Triangles:
    """Triangulate a polygon mesh and lay its attributes out per vertex.

    ``extra`` are further primvars (any interpolation) laid out like ``uvs``, returned in
    :attr:`Triangles.extra` under the same names (a primvar with too few values warns and is left out).
    """
    extra = {name: attr for name, attr in (extra or {}).items() if attr is not None}
    points = np.asarray(points, np.float32).reshape(-1, 3)
    counts = np.asarray(counts, np.int64).reshape(-1)
    indices = np.asarray(indices, np.int64).reshape(-1)
    n_points, n_faces, n_corners = len(points), len(counts), len(indices)

    if counts.sum() != n_corners or (n_faces and counts.min() < 0) or (n_corners and (indices.min() < 0 or indices.max() >= n_points)):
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
        if out is not None and not np.isfinite(out).all():
            if warn is not None:
                warn(("non-finite", where, what), "%s: %s has values that are not finite (NaN or infinite); ignoring it", where, what)
            return None
        if out is None and warn is not None:
            expected = expected_count(attr.interpolation, n_points, n_faces, n_corners)
            need = f"expected {expected}" if expected is not None and expected >= 0 else "an interpolation passkit knows"
            warn(("count", where, what), "%s: %s has %d values for %s interpolation, %s; ignoring it", where, what, len(attr.values), attr.interpolation, need)
        return out

    split = any(a is not None and a.interpolation in ("uniform", "faceVarying") for a in (normals, uvs, *extra.values()))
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
        def per_point(attr, what, width):
            corner = expand(attr, what)
            if corner is None:
                return None
            out = np.zeros((n_points, width), np.float32)
            out[indices] = corner[:, :width]
            return out

        return Triangles(
            positions=points,
            normals=nrm,
            point_indices=np.arange(n_points, dtype=np.int32),
            uvs=None if uvs is None else per_point(uvs, "st", 2),
            triangles=point_tris.astype(np.uint32),
            tri_face=tri_face,
            face_count=n_faces,
            extra={k: v for k, v in ((k, per_point(a, k, a.values.shape[1])) for k, a in extra.items()) if v is not None},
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
    ec = {k: v for k, v in ((k, expand(a, k)) for k, a in extra.items()) if v is not None}
    ec = {k: np.asarray(v, np.float32) for k, v in ec.items()}
    cols.extend(v.astype(np.float64) for v in ec.values())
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
    return Triangles(
        positions=points[indices[src]],
        normals=nc[src],
        point_indices=indices[src].astype(np.int32),
        uvs=None if uc is None else uc[src],
        triangles=corner_to_vertex[corner_tris].astype(np.uint32),
        tri_face=tri_face,
        face_count=n_faces,
        extra={k: v[src] for k, v in ec.items()},
    )


def vertex_tangents(positions: np.ndarray, normals: np.ndarray, uvs: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """(V, 4) float32 unit tangents (xyz, along +u) and bitangent signs (w) for normal mapping.

    Per triangle, the edge vectors solved for ``dP/du`` and ``dP/dv`` (Lengyel,
    "Computing Tangent Space Basis Vectors for an Arbitrary Mesh", 2001), summed at
    its vertices weighted by the triangle's uv area, then made orthogonal to the
    vertex normal (Gram-Schmidt). ``w = sign((n x t) . dP/dv)``, so the shader's
    bitangent is ``cross(n, t) * w``. Where the uvs are degenerate the tangent is any
    unit vector perpendicular to the normal. Normal maps baked with MikkTSpace agree
    up to that tool's per-corner splitting.
    """
    p = np.asarray(positions, np.float64)
    uv = np.asarray(uvs, np.float64)
    n = np.asarray(normals, np.float64)
    tri = np.asarray(triangles, np.int64).reshape(-1, 3)
    e1, e2 = p[tri[:, 1]] - p[tri[:, 0]], p[tri[:, 2]] - p[tri[:, 0]]
    d1, d2 = uv[tri[:, 1]] - uv[tri[:, 0]], uv[tri[:, 2]] - uv[tri[:, 0]]
    det = d1[:, 0] * d2[:, 1] - d2[:, 0] * d1[:, 1]
    # Lengyel's directions are (...) / det; weighted by the uv area |det| that is (...) * sign(det)
    weight = np.where(np.abs(det) > 1e-20, np.sign(det), 0.0)[:, None]
    sdir = (e1 * d2[:, 1:2] - e2 * d1[:, 1:2]) * weight
    tdir = (e2 * d1[:, 0:1] - e1 * d2[:, 0:1]) * weight
    t_acc = np.zeros_like(p)
    b_acc = np.zeros_like(p)
    for k in range(3):
        for axis in range(3):
            t_acc[:, axis] += np.bincount(tri[:, k], weights=sdir[:, axis], minlength=len(p))
            b_acc[:, axis] += np.bincount(tri[:, k], weights=tdir[:, axis], minlength=len(p))
    t = t_acc - n * np.sum(n * t_acc, axis=1, keepdims=True)
    length = np.linalg.norm(t, axis=1)
    bad = length < 1e-12
    if bad.any():  # any perpendicular: n x (the axis least aligned with n)
        axis = np.eye(3)[np.argmin(np.abs(n[bad]), axis=1)]
        t[bad] = np.cross(n[bad], axis)
        length[bad] = np.linalg.norm(t[bad], axis=1)
    t /= np.maximum(length, 1e-20)[:, None]
    w = np.where(np.sum(np.cross(n, t) * b_acc, axis=1) < 0.0, -1.0, 1.0)
    return np.concatenate([t, w[:, None]], axis=1).astype(np.float32)


def mesh_geometry(mesh: UsdGeom.Mesh, time, warn=None, st: str = "st", primvars: tuple[str, ...] = ()) -> Triangles:
    """Triangulated geometry of a ``UsdGeom.Mesh`` at ``time`` (object space, USD units).

    ``st`` names the texture-coordinate primvar (:func:`read_uvs`); ``primvars`` are
    further primvars to lay out per vertex (:attr:`Triangles.extra`, when authored).
    """
    prim = mesh.GetPrim()
    where = str(prim.GetPath())
    points = read_points(mesh, time, warn)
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
        normals=read_normals(mesh, time, warn),
        uvs=read_uvs(prim, time, st),
        extra={name: read_primvar(prim, name, time) for name in primvars},
        left_handed=(orientation == UsdGeom.Tokens.leftHanded),
        holes=None if holes is None else np.asarray(holes),
        where=where,
        warn=warn,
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


def mesh_triangles(mesh, time) -> tuple[np.ndarray, np.ndarray]:
    """``(points float64[V, 3], triangles int64[T, 3])`` of ``mesh`` (a ``UsdGeom.Mesh``) at ``time``.

    ``points`` are the corners the triangles index, in the mesh's object space
    and the stage's units; faces with out-of-range indices are left out (the
    renderer warns about them when it draws). Raises
    :class:`passkit.errors.PasskitError` naming the prim when the topology
    does not match the points.
    """
    geo = mesh_geometry(mesh, time)
    return geo.positions.astype(np.float64), geo.triangles.astype(np.int64)


def mesh_surface(mesh, time) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(points float64[V, 3], normals float64[V, 3], triangles int64[T, 3])`` of ``mesh`` at ``time``: the
    vertices the renderer draws (authored normals, else area-weighted smooth ones), object space, unit normals."""
    geo = mesh_geometry(mesh, time)
    return geo.positions.astype(np.float64), geo.normals.astype(np.float64), geo.triangles.astype(np.int64)
