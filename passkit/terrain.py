"""Ray queries against terrain: meshes marked ``passkit:terrain = true``.

A :class:`Terrain` holds the world-space triangles of every terrain mesh
(passkit world: right-handed, +Y up, metres) in a **uniform grid over XZ**:
each triangle is listed in every cell its XZ bounding box overlaps. A ray
query is vectorised over all rays at once:

1. clip each ray ``o + t d``, ``0 <= t <= max_distance``, to the terrain's
   world bounding box (slab method);
2. the candidate cells are those the XZ bounding box of the clipped segment
   overlaps (one or a few cells for the near-vertical rays foot placement
   casts; a horizontal ray across the terrain visits a row of cells);
3. Möller–Trumbore on every (ray, candidate triangle) pair, in numpy;
4. the nearest hit per ray wins.

It returns ``(hit: bool[N], point: float[N, 3], normal: float[N, 3])``. The
normal is the mesh's vertex normal interpolated with the hit's barycentric
coordinates (authored or computed normals, as extraction reads them; the
geometric normal where that is degenerate), unit length, turned to face
the ray (``dot(normal, d) <= 0``). Misses have ``point`` and ``normal`` NaN.

:meth:`Terrain.raycast_down` gives the same answers for rays straight down
with fewer numpy calls (a per-cell candidate table, per-triangle constants).

Terrain comes from extracted :class:`~passkit.model.Mesh` objects
(:meth:`Terrain.from_meshes`, those with ``terrain`` set) or straight from a
stage (:func:`terrain_from_stage`: every active ``UsdGeom.Mesh`` with
``passkit:terrain = true`` that is visible at the time code, triangulated
by :func:`passkit.meshes.mesh_surface`, placed by its world
matrix followed by :func:`passkit.stage.stage_up_axis_matrix`).
:class:`StageTerrain` keeps a stage's terrain across frames, rebuilt only
when it is time-varying or an edit touches it.
"""

from __future__ import annotations

import hashlib
from collections.abc import Iterable

import numpy as np

from passkit.vectors import cross, dot, norm

__all__ = ["StageTerrain", "Terrain", "terrain_from_stage"]

_EPS = 1e-12
_DOWN = np.array([0.0, -1.0, 0.0])


def _unit(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    n = norm(v)
    return v / np.where(n > _EPS, n, 1.0)[..., None], n


def _ranges(start: np.ndarray, count: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(owner, index)`` of every ``start[i] + k``, ``0 <= k < count[i]``, concatenated."""
    owner = np.repeat(np.arange(len(count)), count)
    return owner, np.arange(len(owner)) + (start - np.cumsum(count) + count)[owner]


class Terrain:
    """World-space triangles in a uniform XZ grid, for vectorised ray queries."""

    def __init__(self, vertices: np.ndarray, triangles: np.ndarray, normals: np.ndarray | None = None, cell_size: float | None = None):
        """``vertices`` (V, 3) world positions, ``triangles`` (T, 3) indices, ``normals`` (V, 3) world vertex normals (optional)."""
        v = np.asarray(vertices, np.float64).reshape(-1, 3)
        tri = np.asarray(triangles, np.int64).reshape(-1, 3)
        self.v0 = v[tri[:, 0]] if len(tri) else np.zeros((0, 3))
        self.e1 = (v[tri[:, 1]] - self.v0) if len(tri) else np.zeros((0, 3))
        self.e2 = (v[tri[:, 2]] - self.v0) if len(tri) else np.zeros((0, 3))
        geometric, area2 = _unit(cross(self.e1, self.e2))
        keep = area2 > _EPS  # degenerate triangles can never be hit
        self.v0, self.e1, self.e2, geometric = self.v0[keep], self.e1[keep], self.e2[keep], geometric[keep]
        tri = tri[keep]
        self.geometric_normals = geometric
        self.e1_length, self.e2_length = norm(self.e1), norm(self.e2)
        self._down = None  # raycast_down's padded cell table and per-triangle data, made on first use
        if normals is not None and len(tri):
            n = np.asarray(normals, np.float64).reshape(-1, 3)
            self.vertex_normals = np.stack([n[tri[:, 0]], n[tri[:, 1]], n[tri[:, 2]]], axis=1)  # (T, 3, 3)
        else:
            self.vertex_normals = None
        self.triangle_count = len(tri)
        if self.triangle_count == 0:
            self.lo = np.zeros(3)
            self.hi = np.zeros(3)
            self.shape = (0, 0)
            self._last_cell = np.zeros(2, np.int64)
            self._cell_stride = np.zeros(2, np.int64)
            self.cell_start = np.zeros(1, np.int64)
            self.cell_tris = np.zeros(0, np.int64)
            self.cell = 1.0
            return
        corners = np.stack([self.v0, self.v0 + self.e1, self.v0 + self.e2], axis=1)  # (T, 3, 3)
        tlo, thi = corners.min(axis=1), corners.max(axis=1)
        span = max(float(np.max(thi[:, [0, 2]].max(0) - tlo[:, [0, 2]].min(0))), 1e-6)
        pad = 1e-9 * max(span, 1.0)
        self.lo = tlo.min(0) - pad
        self.hi = thi.max(0) + pad
        if cell_size is None:
            # about one triangle pair per cell: sqrt(area / T) * 1.5
            ext = self.hi[[0, 2]] - self.lo[[0, 2]]
            cell_size = 1.5 * float(np.sqrt(max(ext[0] * ext[1], 1e-12) / self.triangle_count))
        self.cell = max(float(cell_size), 1e-9)
        nx = max(1, int(np.ceil((self.hi[0] - self.lo[0]) / self.cell)))
        nz = max(1, int(np.ceil((self.hi[2] - self.lo[2]) / self.cell)))
        self.shape = (nx, nz)
        self._last_cell = np.array([nx - 1, nz - 1], np.int64)
        self._cell_stride = np.array([nz, 1], np.int64)  # (ix, iz) -> cell id
        lo_cell = self._cells(tlo[:, ::2])
        span_cells = self._cells(thi[:, ::2]) - lo_cell + 1  # (T, 2): cells covered along x and z
        cx = span_cells[:, 0]
        owner, k = _ranges(np.zeros(self.triangle_count, np.int64), cx * span_cells[:, 1])
        cell_ids = (lo_cell[owner, 0] + k % cx[owner]) * nz + (lo_cell[owner, 1] + k // cx[owner])
        order = np.argsort(cell_ids, kind="stable")
        self.cell_tris = owner[order]
        self.cell_start = np.concatenate([[0], np.cumsum(np.bincount(cell_ids, minlength=nx * nz))])

    # -- construction ------------------------------------------------------------------

    @classmethod
    def from_meshes(cls, meshes: Iterable, cell_size: float | None = None) -> "Terrain":
        """A terrain of the :class:`~passkit.model.Mesh` objects whose ``terrain`` is set."""
        verts, tris, norms, base = [], [], [], 0
        for mesh in meshes:
            if not getattr(mesh, "terrain", False):
                continue
            w = np.asarray(mesh.world, np.float64)
            p = np.asarray(mesh.positions, np.float64) @ w[:3, :3].T + w[:3, 3]
            inv_t = np.linalg.inv(w[:3, :3]).T if abs(np.linalg.det(w[:3, :3])) > 1e-300 else w[:3, :3]
            n = np.asarray(mesh.normals, np.float64) @ inv_t.T
            idx = np.concatenate([part.indices for part in mesh.parts]) if mesh.parts else np.zeros((0, 3))
            verts.append(p)
            norms.append(n)
            tris.append(np.asarray(idx, np.int64).reshape(-1, 3) + base)
            base += len(p)
        if not verts:
            return cls(np.zeros((0, 3)), np.zeros((0, 3), np.int64))
        return cls(np.concatenate(verts), np.concatenate(tris), _unit(np.concatenate(norms))[0], cell_size)

    # -- queries -----------------------------------------------------------------------

    def _cells(self, xz: np.ndarray) -> np.ndarray:
        """Grid cells ``(ix, iz)`` (int, (N, 2)) holding the points ``xz`` ((N, 2): world x and z), clamped to the grid."""
        return np.minimum(np.maximum(np.floor((xz - self.lo[::2]) / self.cell), 0), self._last_cell).astype(np.int64)

    def _rays(self, origins, max_distance):
        o = np.atleast_2d(np.asarray(origins, np.float64))
        tmax = np.empty(len(o))
        tmax[:] = max_distance
        return o, tmax, (np.zeros(len(o), bool), np.full(o.shape, np.nan), np.full(o.shape, np.nan))

    def raycast(self, origins, directions, max_distance=np.inf) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Nearest hit of each ray ``origins[i] + t * directions[i]`` with ``0 <= t <= max_distance``.

        ``directions`` need not be unit (``t`` is measured in its length) and
        may be one (3,) vector for every ray; ``max_distance`` is one number or
        one per ray. Returns ``(hit, point, normal)``.
        """
        o, tmax, out = self._rays(origins, max_distance)
        d = np.empty_like(o)
        d[:] = directions
        if self.triangle_count == 0 or len(o) == 0:
            return out
        # 1. clip to the bounding box (slab method, all three axes at once)
        with np.errstate(divide="ignore", invalid="ignore"):
            ta = (self.lo - o) / d
            tb = (self.hi - o) / d
        flat = np.abs(d) < 1e-300
        outside = np.where((o >= self.lo) & (o <= self.hi), -np.inf, np.inf)  # a flat axis: the slab is all or nothing
        t0 = np.maximum(np.where(flat, outside, np.minimum(ta, tb)).max(axis=1), 0.0)
        t1 = np.minimum(np.where(flat, -outside, np.maximum(ta, tb)).min(axis=1), tmax)
        live = np.flatnonzero(t0 <= t1)
        # 2. candidate cells: the XZ box of the clipped segment
        a = (o[live] + t0[live, None] * d[live])[:, ::2]
        b = (o[live] + t1[live, None] * d[live])[:, ::2]
        first = self._cells(np.minimum(a, b))
        span = self._cells(np.maximum(a, b)) - first + 1
        ray_of_cell, k = _ranges(np.zeros(len(live), np.int64), span[:, 0] * span[:, 1])
        cx = span[ray_of_cell, 0]
        cells = (first[ray_of_cell, 0] + k % cx) * self.shape[1] + (first[ray_of_cell, 1] + k // cx)
        pair_ray, pair_tri = self._pairs(live[ray_of_cell], cells)
        # 3. Möller–Trumbore on every pair
        rd = d[pair_ray]
        pvec = cross(rd, self.e2[pair_tri])
        det = dot(self.e1[pair_tri], pvec)
        ok = np.abs(det) > 1e-15 * self.e1_length[pair_tri] * self.e2_length[pair_tri] * np.maximum(norm(rd), _EPS)
        inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
        return self._nearest(o, d, tmax, pair_ray, pair_tri, pvec, inv, ok, out)

    def raycast_down(self, origins, max_distance=np.inf):
        """Rays straight down passkit world's -Y (the stage's up axis, negated); ``max_distance`` one number or one per ray.

        The same hits as :meth:`raycast` with direction ``(0, -1, 0)``, with fewer numpy
        calls (foot IK casts a handful of these every frame): the slab test reduces to the
        origin lying over the grid; the candidates are the triangles of the one cell under
        the origin, read from a per-cell table padded to the fullest cell (made on first
        use; a never-hit triangle fills the gaps), so every (ray, candidate) pair is one
        (rays, width) array; Möller–Trumbore's ``d x e2`` and ``1 / det`` are the
        triangle's own; the nearest hit is an ``argmin`` over the candidates (the first
        in cell order on ties, as :meth:`raycast`'s sort). A grid too uneven for the table
        (more than four times the padding of its cell lists) goes through :meth:`raycast`.
        """
        if self._down is None:
            self._down = self._down_table()
        if self._down is False:
            return self.raycast(origins, _DOWN, max_distance)
        o, tmax, out = self._rays(origins, max_distance)
        if self.triangle_count == 0 or len(o) == 0:
            return out
        table, data = self._down
        x, y, z = o.T
        lo, hi = self.lo, self.hi
        over = (x >= lo[0]) & (x <= hi[0]) & (z >= lo[2]) & (z <= hi[2])
        live = (over & (np.maximum(y - hi[1], 0.0) <= np.minimum(y - lo[1], tmax))).nonzero()[0]  # the slab test
        xz = o[:, ::2]
        candidates = table[self._cells(xz[live]) @ self._cell_stride]  # (L, width) triangle indices
        tri = data[candidates]  # (L, width, 13): v0, e1, e2, d x e2, 1 / det (NaN: parallel or padding)
        inv = tri[..., 12]
        tvec = o[live, None, :] - tri[..., 0:3]
        u = dot(tvec, tri[..., 9:12]) * inv
        qvec = cross(tvec, tri[..., 3:6])
        v = -qvec[..., 1] * inv  # d . qvec with d = (0, -1, 0)
        t = dot(tri[..., 6:9], qvec) * inv
        tol = 1e-12
        ok = (np.minimum(u, v) >= -tol) & (u + v <= 1 + tol) & (t >= 0) & (t <= tmax[live, None])
        t = np.where(ok, t, np.inf)
        best = np.argmin(t, axis=1)
        rows = np.arange(len(live))
        t_best = t[rows, best]
        found = (t_best < np.inf).nonzero()[0]
        if len(found) == 0:
            return out
        pick = rows[found], best[found]
        self._shade(o, _DOWN, live[found], candidates[pick], t_best[found], u[pick], v[pick], out)
        return out

    def _down_table(self):
        """``(table, data)`` for :meth:`raycast_down`, or False where the padded table would be too large."""
        counts = np.diff(self.cell_start)
        width = int(counts.max()) if len(counts) else 0
        if self.triangle_count == 0 or len(counts) * width > 4 * len(self.cell_tris) + 1024:
            return False
        cell_of_entry = np.repeat(np.arange(len(counts)), counts)
        table = np.full((len(counts), width), self.triangle_count, np.int64)  # the padding triangle
        table[cell_of_entry, np.arange(len(self.cell_tris)) - self.cell_start[cell_of_entry]] = self.cell_tris
        pvec = cross(_DOWN, self.e2)
        det = dot(self.e1, pvec)
        ok = np.abs(det) > 1e-15 * self.e1_length * self.e2_length
        inv = np.full(self.triangle_count + 1, np.nan)
        inv[:-1][ok] = 1.0 / det[ok]
        data = np.zeros((self.triangle_count + 1, 13))
        data[:-1, 0:3], data[:-1, 3:6], data[:-1, 6:9], data[:-1, 9:12] = self.v0, self.e1, self.e2, pvec
        data[:, 12] = inv
        return table, data

    def _pairs(self, ray_of_cell: np.ndarray, cells: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Every (ray, triangle) pair of the given (ray, cell) pairs."""
        start = self.cell_start[cells]
        cell_of_pair, slot = _ranges(start, self.cell_start[cells + 1] - start)
        return ray_of_cell[cell_of_pair], self.cell_tris[slot]

    def _nearest(self, o, d, tmax, pair_ray, pair_tri, pvec, inv, ok, out):
        """Möller–Trumbore's ``u, v, t`` per (ray, triangle) pair given ``pvec = d x e2`` and ``1 / det`` (0 where
        ``ok`` is false: parallel), then the nearest hit per ray into ``out``. ``d`` is (N, 3) or one (3,) direction."""
        hit, point, normal = out
        if len(pair_tri) == 0:
            return out
        tvec = o[pair_ray] - self.v0[pair_tri]
        u = dot(tvec, pvec) * inv
        qvec = cross(tvec, self.e1[pair_tri])
        v = dot(d if d.ndim == 1 else d[pair_ray], qvec) * inv
        t = dot(self.e2[pair_tri], qvec) * inv
        tol = 1e-12
        ok = ok & (np.minimum(u, v) >= -tol) & (u + v <= 1 + tol) & (t >= 0) & (t <= tmax[pair_ray])
        if not ok.any():
            return out
        pair_ray, pair_tri, t, u, v = pair_ray[ok], pair_tri[ok], t[ok], u[ok], v[ok]
        # the nearest per ray
        order = np.lexsort((t, pair_ray))
        ray_sorted = pair_ray[order]
        first = np.ones(len(order), bool)
        first[1:] = ray_sorted[1:] != ray_sorted[:-1]
        sel = order[first]
        self._shade(o, d, pair_ray[sel], pair_tri[sel], t[sel], u[sel], v[sel], out)
        return out

    def _shade(self, o, d, rays, tri, t, u, v, out) -> None:
        """Record the hits of ``rays`` on triangles ``tri`` at ``t`` (barycentric ``u, v``) in ``out``: points and normals facing the ray."""
        hit, point, normal = out
        d_rays = d if d.ndim == 1 else d[rays]
        hit[rays] = True
        point[rays] = o[rays] + t[:, None] * d_rays
        geo = self.geometric_normals[tri]
        if self.vertex_normals is not None:
            w = np.empty((len(tri), 3))  # barycentric weights of the three corners
            w[:, 1] = u
            w[:, 2] = v
            w[:, 0] = 1 - w[:, 1] - w[:, 2]
            n, length = _unit(np.einsum("ij,ijk->ik", w, self.vertex_normals[tri]))
            # interpolated normal on the geometric normal's side; the geometric one where it degenerates
            bad = (length < 1e-6) | (dot(n, geo) <= 0)
            n = np.where(bad[:, None], geo, n)
        else:
            n = geo
        normal[rays] = np.where((dot(geo, d_rays) > 0)[:, None], -n, n)  # facing the ray

    @property
    def digest(self) -> str:
        """A hash of the triangles (caches compare it to rebuild only when the terrain moves)."""
        h = hashlib.sha1()
        for arr in (self.v0, self.e1, self.e2):
            h.update(np.ascontiguousarray(arr).tobytes())
        return h.hexdigest()


def terrain_from_stage(stage, time=None, cell_size: float | None = None, _cache: dict | None = None) -> Terrain:
    """The terrain of ``stage`` at ``time``: every visible ``UsdGeom.Mesh`` with ``passkit:terrain = true``.

    ``_cache`` (a dict the caller keeps) reuses the grid while the meshes'
    points, topology and world matrices are unchanged.
    """
    from pxr import Usd, UsdGeom

    from passkit.meshes import mesh_surface
    from passkit.schema import values
    from passkit.stage import stage_up_axis_matrix

    time = Usd.TimeCode.Default() if time is None else time
    xforms = UsdGeom.XformCache(time)
    to_world = stage_up_axis_matrix(stage)
    found = []
    key = hashlib.sha1()
    for prim in Usd.PrimRange(stage.GetPseudoRoot(), Usd.TraverseInstanceProxies(Usd.PrimDefaultPredicate)):
        if not prim.IsA(UsdGeom.Mesh):
            continue
        if not values.value(prim, "passkit:terrain", time):
            continue
        if UsdGeom.Imageable(prim).ComputeVisibility(time) == UsdGeom.Tokens.invisible:
            continue
        mesh = UsdGeom.Mesh(prim)
        world = to_world @ np.array(xforms.GetLocalToWorldTransform(prim), np.float64).T
        points = mesh.GetPointsAttr().Get(time)
        key.update(str(prim.GetPath()).encode())
        key.update(world.tobytes())
        key.update(np.asarray(points if points is not None else [], np.float32).tobytes())
        key.update(np.asarray(mesh.GetFaceVertexIndicesAttr().Get(time) or [], np.int64).tobytes())
        found.append((mesh, world))
    digest = key.hexdigest()
    if _cache is not None and _cache.get("key") == digest:
        return _cache["terrain"]
    verts, tris, norms, base = [], [], [], 0
    for mesh, world in found:
        points, normals, triangles = mesh_surface(mesh, time)
        if len(triangles) == 0:
            continue
        p = points @ world[:3, :3].T + world[:3, 3]
        det = np.linalg.det(world[:3, :3])
        n = normals @ (np.linalg.inv(world[:3, :3]) if abs(det) > 1e-300 else world[:3, :3].T)
        verts.append(p)
        norms.append(n)
        tris.append(triangles + base)
        base += len(p)
    if verts:
        terrain = Terrain(np.concatenate(verts), np.concatenate(tris), _unit(np.concatenate(norms))[0], cell_size)
    else:
        terrain = Terrain(np.zeros((0, 3)), np.zeros((0, 3), np.int64))
    if _cache is not None:
        _cache["key"] = digest
        _cache["terrain"] = terrain
    return terrain


class StageTerrain:
    """:func:`terrain_from_stage` across the frames of one stage, rebuilt only when the terrain can have changed.

    A scan of the stage lists its ``UsdGeom.Mesh`` prims and decides whether the terrain can
    vary with time: it can when a mesh's ``passkit:terrain`` might be time-varying, or, for a
    terrain mesh, any of its attributes (``Usd.Attribute.ValueMightBeTimeVarying``: points,
    topology, normals, visibility, ...) or the transform or visibility of an ancestor
    (``UsdGeom.Xformable.TransformMightBeTimeVarying``). A static terrain is built once (one
    for the default time code, one for numeric ones: an attribute's default and its single
    time sample may differ) and returned for every frame; a time-varying one is rebuilt by
    :func:`terrain_from_stage` each call, which reuses the grid while the meshes are unchanged.

    Edits to the stage between frames are followed through ``Usd.Notice.ObjectsChanged``: an
    edit of a terrain mesh, of an ancestor of one, of a prototype, of the stage's metadata, a
    resync that adds a mesh, or an edit of another mesh's ``passkit:terrain`` or metadata (it
    may become terrain) marks the scan stale; anything else (the physics modifier moving
    crates, their first ``xformOp`` attribute created on a non-terrain mesh, another modifier's
    lights, the foot IK's own SkelAnimation overrides, an empty ``over`` appearing for them)
    leaves the cached terrain alone.
    """

    def __init__(self, stage, cell_size: float | None = None):
        import weakref

        from pxr import Tf, Usd

        self.cell_size = cell_size
        self._scanned = False
        self._varying = False
        self._watched: set = set()  # every terrain mesh's prim path and its ancestors
        self._meshes: set = set()  # the other meshes: only their passkit:terrain or metadata matters
        self._ignored: set = set()  # changed paths already found not to matter
        self._static: dict = {}  # time.IsDefault() -> Terrain
        self._digest_cache: dict = {}
        me = weakref.ref(self)

        def changed(notice, sender):
            cache = me()
            if cache is not None:
                cache._changed(notice, sender)

        self._callback = changed  # Tf holds the callback weakly
        self._listener = Tf.Notice.Register(Usd.Notice.ObjectsChanged, changed, stage)

    def at(self, stage, time) -> Terrain:
        """The terrain of ``stage`` (the stage this cache was made for) at ``time`` (a ``Usd.TimeCode``)."""
        if not self._scanned:
            self._scan(stage)
        if self._varying:
            return terrain_from_stage(stage, time, self.cell_size, _cache=self._digest_cache)
        key = time.IsDefault()
        terrain = self._static.get(key)
        if terrain is None:
            terrain = self._static[key] = terrain_from_stage(stage, time, self.cell_size)
        return terrain

    def _scan(self, stage) -> None:
        from pxr import Sdf, Usd, UsdGeom

        from passkit.schema import values

        watched, varying, ancestors = set(), False, {}

        def ancestors_vary(prim) -> bool:
            p = prim.GetParent()
            path = p.GetPath()
            if path in ancestors:
                return ancestors[path]
            if path == Sdf.Path.absoluteRootPath:
                result = False
            else:
                xf = UsdGeom.Xformable(p)
                vis = p.GetAttribute("visibility")
                result = bool((xf and xf.TransformMightBeTimeVarying()) or (vis and vis.ValueMightBeTimeVarying()) or ancestors_vary(p))
            ancestors[path] = result
            return result

        meshes = set()
        for prim in Usd.PrimRange(stage.GetPseudoRoot(), Usd.TraverseInstanceProxies(Usd.PrimDefaultPredicate)):
            if not prim.IsA(UsdGeom.Mesh):
                continue
            flag = values.readable(prim, "passkit:terrain")  # None: the fallback, false, which never varies
            terrain = flag is not None and (flag.ValueMightBeTimeVarying() or bool(flag.Get(Usd.TimeCode.Default()) or flag.Get(Usd.TimeCode.EarliestTime())))
            if not terrain:
                meshes.add(prim.GetPath())
                continue
            path = prim.GetPath()
            while path not in watched and path != Sdf.Path.absoluteRootPath:
                watched.add(path)
                path = path.GetParentPath()
            if flag.ValueMightBeTimeVarying():
                varying = True
            else:
                varying = varying or any(a.ValueMightBeTimeVarying() for a in prim.GetAttributes()) or ancestors_vary(prim)
        self._watched, self._meshes, self._varying, self._scanned = watched, meshes - watched, varying, True
        self._ignored = set()
        self._static = {}

    def _changed(self, notice, stage) -> None:
        if not self._scanned:
            return
        from pxr import Sdf, Usd, UsdGeom

        resynced = notice.GetResyncedPaths()
        info = notice.GetChangedInfoOnlyPaths()
        if not resynced and self._ignored.issuperset(info):
            return
        for path, resync in [(p, True) for p in resynced] + [(p, False) for p in info]:
            if not resync and not notice.HasChangedFields(path):
                continue  # an empty (over) spec came or went: nothing composed changed
            prim_path = path.GetPrimPath()
            stale = (prim_path == Sdf.Path.absoluteRootPath or prim_path in self._watched
                     or prim_path.pathString.startswith("/__Prototype")
                     or prim_path in self._meshes and (not path.IsPropertyPath() or path.name.startswith("passkit:terrain")))
            if not stale and resync and not path.IsPropertyPath():  # a property added or removed adds no mesh
                prim = stage.GetPrimAtPath(prim_path)
                stale = bool(prim) and any(p.IsA(UsdGeom.Mesh) for p in Usd.PrimRange(prim, Usd.TraverseInstanceProxies(Usd.PrimDefaultPredicate)))
            if stale:
                self._scanned = False
                return
            if not resync:
                if len(self._ignored) > 10000:  # paths that change once each: keep the memo small
                    self._ignored.clear()
                self._ignored.add(path)
