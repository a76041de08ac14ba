"""Triangulation of ``UsdGeom.Mesh`` polygons: a vectorised fan for convex faces, earcut for the rest.

Conventions (also in ``docs/attributes.md`` 2.3):

* A *corner* is a position in ``faceVertexIndices``. Triangles are returned as
  corner triples, so per-corner (faceVarying) data can follow them, with
  ``tri_face``, the USD face of each triangle (GeomSubsets and uniform primvars
  are per face), in ascending face order.
* Face normal and plane: Newell's method, ``N = sum_i (p_i - p_0) x (p_i+1 - p_0)``
  over the face's corners. ``|N|`` is twice the face's vector area; for a planar
  face ``N`` is its normal, for a non-planar face it is the normal of the plane
  onto which the face projects with the largest area. That plane is the face's
  best-fit plane here: the fan check and earcut work on the face projected onto it.
* Winding: with ``orientation = "rightHanded"`` (USD's fallback) a face's corners
  run counter-clockwise seen from its front, the side ``N`` points to, and so do
  its triangles; ``"leftHanded"`` reverses every triangle, so triangles are
  always counter-clockwise seen from their front.
* Fan or earcut: a face keeps the fan from its first corner, ``(0, k, k + 1)``,
  when no fan triangle faces against N (is clockwise in the face's plane). That
  holds for every triangle and convex face and is decided for all faces at once
  (numpy); it also holds for a concave face whose first corner sees every other
  corner, where the fan is as correct as any triangulation. Every other face
  (concave, bent, or self-intersecting) is cut into ears by mapbox-earcut in its
  plane. A self-intersecting face has no single right answer; earcut's may leave
  part of it uncovered.
* ``holes`` (``holeIndices``) are faces that are not drawn: UsdGeom defines them
  as "faces that should be treated as holes, i.e. made invisible" (they are not
  holes cut inside a polygon). Out-of-range entries are ignored.
* Degenerate faces are dropped with one warning per mesh: fewer than 3 corners, a
  non-finite point, or zero area (``|N| <= 1e-12 L^2``, ``L`` the largest distance
  from the first corner: repeated or collinear points).
"""

from __future__ import annotations

import functools

import mapbox_earcut
import numpy as np

DEGENERATE_AREA = 1e-12  # |N| at most this times the squared face size: zero area
_YZX, _ZXY = np.array([1, 2, 0]), np.array([2, 0, 1])


def triangulate(
    points: np.ndarray,
    counts: np.ndarray,
    indices: np.ndarray,
    *,
    left_handed: bool = False,
    holes: np.ndarray | None = None,
    where: str = "",
    warn=None,
) -> tuple[np.ndarray, np.ndarray]:
    """``(corner_tris (T, 3) int64, tri_face (T,) int64)`` for a validated polygon mesh.

    ``points`` (P, 3) in any units, ``counts`` = faceVertexCounts and ``indices`` =
    faceVertexIndices (already checked to match the points, as ``build_geometry`` does).
    ``warn(key, msg, *args)`` receives the one degenerate-face warning of this mesh
    (``where`` names it).
    """
    counts, indices = np.asarray(counts, np.int64), np.asarray(indices, np.int64)
    with np.errstate(invalid="ignore"):  # non-finite points: inf - inf and 0 * inf below
        k = _uniform_count(counts)
        fans = _all_fans(points, indices, k) if k >= 3 and (holes is None or not len(holes)) else None
        corner_tris, tri_face = fans if fans is not None else _mixed(points, counts, indices, holes, where, warn)
    if left_handed:
        corner_tris = corner_tris[:, [0, 2, 1]]
    return corner_tris, tri_face


def _all_fans(points, indices, k) -> tuple[np.ndarray, np.ndarray] | None:
    """The fast path, for faces of ``k`` corners each: their fans if every face keeps its fan, else None.

    Arrays are (3, corner, face), so each step is one numpy call for the whole mesh
    (this runs for almost every mesh: its cost is its number of calls).
    """
    p = np.take(np.asarray(points, np.float64).T, indices.reshape(-1, k).T, axis=1)
    q = p[:, 1:] - p[:, :1]
    c = _cross(q[:, :-1], q[:, 1:])  # (3, k - 2, F): the fan triangles
    normal = c.sum(1)
    if not np.einsum("ikf,if->kf", c, normal).min() >= 0:  # (NaN fails too)
        return None
    if not _nondegenerate(normal, np.einsum("ikf,ikf->kf", q, q).max(0)).all():
        return None
    faces = q.shape[2]
    return (np.arange(0, faces * k, k)[:, None, None] + _fan_of(k)).reshape(-1, 3), np.repeat(np.arange(faces), k - 2)


def _nondegenerate(normal, size2) -> np.ndarray:
    """``|N| > DEGENERATE_AREA * size2`` per face; a non-finite point makes size2 inf or NaN, and this False."""
    return np.einsum("if,if->f", normal, normal) > DEGENERATE_AREA**2 * size2 * size2


def _mixed(points, counts, indices, holes, where, warn) -> tuple[np.ndarray, np.ndarray]:
    """Any mesh: fans where valid, earcut elsewhere, holes and degenerate faces dropped (one warning)."""
    n_faces = len(counts)
    starts = np.cumsum(counts) - counts
    drawn = counts >= 3
    n_holes = 0
    if holes is not None and len(holes):
        h = np.asarray(holes, np.int64)
        hole = np.zeros(n_faces, bool)
        hole[h[(h >= 0) & (h < n_faces)]] = True
        n_holes = int(np.count_nonzero(hole))
        drawn &= ~hole

    normal, facing, size2 = _corner_geometry(points, counts, indices, starts)
    ok = drawn & _nondegenerate(normal, size2)
    on_fan = ok & (facing >= 0)
    dropped = n_faces - n_holes - int(np.count_nonzero(ok))

    corner_tris, tri_face = _fan(starts, counts, on_fan)
    ear = np.flatnonzero(ok & ~on_fan)
    if len(ear):
        ear_tris, ear_face = _earcut(points, indices, starts[ear], counts[ear], normal[:, ear].T, ear)
        corner_tris = np.concatenate([corner_tris, ear_tris])
        tri_face = np.concatenate([tri_face, ear_face])
        order = np.argsort(tri_face, kind="stable")
        corner_tris, tri_face = corner_tris[order], tri_face[order]
    if dropped and warn is not None:
        warn(
            ("degenerate-faces", where),
            "%s: dropped %d degenerate face(s) (fewer than 3 corners, zero area or non-finite points)",
            where,
            dropped,
        )
    return corner_tris, tri_face


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product of vectors stored along the first axis ((3, ...) arrays)."""
    return a[_YZX] * b[_ZXY] - a[_ZXY] * b[_YZX]


def _uniform_count(counts: np.ndarray) -> int:
    """The corner count every face has (0 when they differ or there are no faces)."""
    return int(counts[0]) if len(counts) and counts.min() == counts.max() else 0


def _corner_geometry(points, counts, indices, starts) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per face: the Newell normal N (3, F), ``min_k c_k . N`` and the largest squared corner distance from corner 0.

    With ``q_i = p_i - p_0``, the fan triangle ``(0, k, k + 1)`` has twice its vector
    area ``c_k = q_k x q_k+1``, and the c_k sum to N (the other Newell terms vanish
    as ``q_0 = 0``). The fan is a valid triangulation when no c_k points against N
    (``min c_k . N >= 0``): the fan's signed coverage of a point is the boundary's
    winding number around it, so with no negative triangle nothing is covered twice
    or outside. Every convex face passes; so does a concave one whose first corner
    sees all the others. (:func:`_all_fans` computes the same for equal counts.)

    Arrays are (3, corners), reduced per face. Two zero columns at the end let the
    cross pair every corner with the next one and give empty faces a column.
    """
    m = len(indices)
    q = np.zeros((3, m + 2))
    p = np.take(np.asarray(points, np.float64).T, indices, axis=1)
    q[:, :m] = p - np.take(p, np.repeat(starts, counts), axis=1)
    c = _cross(q[:, :-1], q[:, 1:])  # 0 at each face's first and last corner (q_0 = 0)
    if not len(counts):
        return np.zeros((3, 0)), np.zeros(0), np.zeros(0)
    normal = np.add.reduceat(c, starts, axis=1)
    facing = np.zeros(m + 1)
    facing[:m] = np.einsum("ij,ij->j", c[:, :m], np.repeat(normal, counts, axis=1))
    size2 = np.einsum("ij,ij->j", q, q)
    return normal, np.minimum.reduceat(facing, starts), np.maximum.reduceat(size2, starts)


@functools.lru_cache(maxsize=64)
def _fan_of(k: int) -> np.ndarray:
    """The fan of a k-gon, (k - 2, 3) corner offsets."""
    fan = np.stack([np.zeros(k - 2, np.int64), np.arange(1, k - 1), np.arange(2, k)], axis=1)
    fan.flags.writeable = False
    return fan


def _fan(starts, counts, which) -> tuple[np.ndarray, np.ndarray]:
    """Fan of the faces ``which`` (bool per face): corners ``(s, s + k, s + k + 1)``, k = 1 .. count - 2."""
    ntri = np.where(which, counts - 2, 0)
    tri_face = np.repeat(np.arange(len(counts)), ntri)
    first = np.cumsum(ntri) - ntri
    k = np.arange(len(tri_face)) - np.repeat(first, ntri) + 1
    s = starts[tri_face]
    return np.stack([s, s + k, s + k + 1], axis=1), tri_face


def _earcut(points, indices, starts, counts, normals, faces) -> tuple[np.ndarray, np.ndarray]:
    """Ear-cut each face in its plane (through its first corner, normal to its Newell normal).

    Returns corner triangles, counter-clockwise seen from where the normal points
    (slivers of zero area that earcut leaves along collinear corners removed), and
    the face (from ``faces``) of each. Everything but the earcut call is vectorised
    over the faces.
    """
    n = normals / np.linalg.norm(normals, axis=1, keepdims=True)
    u = np.cross(n, np.eye(3)[np.argmin(np.abs(n), axis=1)])
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    v = np.cross(n, u)  # u x v = n: counter-clockwise in (u, v) is counter-clockwise seen from the front
    local = np.cumsum(counts) - counts  # each face's first row below
    corners = np.repeat(starts - local, counts) + np.arange(int(counts.sum()))
    p = np.asarray(points, np.float64)[indices[corners]]
    q = p - np.repeat(p[local], counts, axis=0)
    xy = np.stack([np.einsum("ij,ij->i", q, np.repeat(u, counts, axis=0)), np.einsum("ij,ij->i", q, np.repeat(v, counts, axis=0))], axis=1)
    rings = counts.astype(np.uint32).reshape(-1, 1)
    cut = [mapbox_earcut.triangulate_float64(xy[s : s + c], ring) for s, c, ring in zip(local, counts, rings)]
    owner = np.repeat(np.arange(len(counts)), [len(t) // 3 for t in cut])
    tris = np.concatenate(cut).astype(np.int64).reshape(-1, 3) + local[owner, None]
    a, b, d = xy[tris[:, 0]], xy[tris[:, 1]], xy[tris[:, 2]]
    area2 = (b[:, 0] - a[:, 0]) * (d[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (d[:, 0] - a[:, 0])
    size2 = np.maximum.reduceat(np.einsum("ij,ij->i", xy, xy), local)
    tris = np.where((area2 < 0)[:, None], tris[:, ::-1], tris)
    keep = np.abs(area2) > DEGENERATE_AREA * size2[owner]
    return corners[tris[keep]], faces[owner[keep]]
