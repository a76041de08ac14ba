"""Every UsdGeom gprim but ``Mesh`` as a triangle :class:`~passkit.meshes.Triangles` (object space, USD units).

:data:`TESSELLATORS` maps each schema class to its tessellator, a function
``(prim, time, warn) -> Triangles``; :func:`tessellator_for` picks the one of a
prim (``None`` for types passkit does not draw). ``warn(key, msg, *args)``
logs once per key. A shape with bad input (a non-positive size, curves
without vertices, ...) warns once naming the prim and yields an empty
Triangles, which the extraction drops; nothing here raises for a user's data.
Rules (also in ``docs/attributes.md`` 2.3a):

* **Solids** follow the UsdGeom schemas and Hydra's generated meshes: centred
  at the origin, the spine along ``axis`` with the local frame ``(u, v,
  spine)`` = ``(Y, Z, X)``, ``(Z, X, Y)``, ``(X, Y, Z)`` for X, Y, Z (the
  Sphere's poles lie on Z). Cylinder and Cone span ``[-height/2, height/2]``
  (the Cone's apex at ``+height/2``); ``Cylinder_1`` has ``radiusBottom`` at
  ``-height/2`` and ``radiusTop`` at ``+height/2``. Capsule ``height`` is the
  cylinder part only: spheres of ``radius`` centred at ``+-height/2``, so the
  capsule spans ``height + 2 radius``; ``Capsule_1`` joins spheres of
  ``radiusBottom`` / ``radiusTop`` with their common tangent cone (latitude
  ``asin((radiusBottom - radiusTop) / height)``, C1 as the schema asks).
  Plane: ``width`` along X (axis Y or Z) or Z (axis X), ``length`` along Y
  (axis X or Z) or Z (axis Y), facing ``+axis``; double-sided by its schema
  fallback. ``orientation`` is not read (Hydra's implicit meshes are always
  right-handed).
* **Normals** are analytic and smooth across curved surfaces; flat caps and
  the cone's base get their own vertices and normals. **st**: round solids
  ``u = angle / 2 pi`` about the spine from the ``u`` axis (seam vertices
  doubled), ``v`` = arc length from the bottom pole along the profile over
  its total; Cube: 0..1 on each face; Plane: 0..1 along width and length.
* **Density** (:class:`Density`; setting ``scene.tessellation``): ``fine`` (default,
  :data:`FINE`) or ``storm`` (:data:`STORM`: OpenUSD 24.08's ``usdImaging`` sphere,
  cylinder, cone and capsule adapters, 10 segments around, a sphere's 10 latitude
  steps, 4 per capsule hemisphere, the silhouettes usdrecord draws). ``fine``: a chord
  spanning angle ``a`` of a circle ``R`` pixels in radius falls
  ``R (1 - cos(a / 2))`` inside it. A shape filling a 480x320 image has
  ``R <= 160``; a silhouette within 1 pixel needs ``a <= 12.8`` degrees.
  Cylinder and cone silhouettes run along rim chords (their side quads are
  planar), so 32 segments (``a = 11.25``, 0.77 px) suffice; sphere and capsule
  silhouettes can run along a quad's diagonal (``a = sqrt(2)`` times the
  step), so they get 48 segments x 24 latitude steps (diagonal 10.6 degrees,
  0.68 px). Measured in ``tests/test_scene_gprims.py`` against 256-segment
  meshes: within 1 pixel at 480x320 in both pipelines.
* **BasisCurves** become tubes and **Points** spheres (:func:`curves_geometry`,
  :func:`points_geometry`): view-independent triangles every pass draws, the
  shadow casters included, with no per-frame expansion; an approximation of
  USD's camera-facing ribbons and sprites. Above :data:`MAX_PRIM_TRIANGLES`
  a prim is drawn coarser, or skipped, with one warning.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import partial
from typing import Callable

import numpy as np
from pxr import Usd, UsdGeom

from passkit.passes import Setting

from passkit.meshes import Attr, Triangles, read_primvar, primvar_rows, build_geometry, read_points


@dataclass(frozen=True)
class Density:
    """Segments of the round solids.

    ``round``: around the spine of cylinders and cones; ``sphere``: around spheres and capsules;
    ``rows``: latitude steps over a sphere's 180 degrees; ``cap_rows``: over a capsule hemisphere's 90.
    """

    round: int
    sphere: int
    rows: int
    cap_rows: int


#: passkit's own density: within a pixel of the true silhouette at 480x320 (module docstring)
FINE = Density(round=32, sphere=48, rows=24, cap_rows=12)
#: OpenUSD 24.08's usdImaging adapters (numRadial 10; sphere numAxial 10; capsule numCapAxial 4)
STORM = Density(round=10, sphere=10, rows=10, cap_rows=4)
DENSITIES = {"fine": FINE, "storm": STORM}

SETTINGS = (
    Setting(
        "scene.tessellation",
        "fine",
        "Segments of Sphere, Cylinder, Cone and Capsule: fine (within a pixel of the true surface) or storm "
        "(the 10 segments around of OpenUSD 24.08's usdImaging, the silhouettes usdrecord draws).",
        choices=tuple(DENSITIES),
    ),
)
#: most triangles one BasisCurves or Points prim may produce before it is drawn coarser (then skipped)
MAX_PRIM_TRIANGLES = 2_000_000
#: width of curves and points without usable widths, as a fraction of their points' bounding-box diagonal
#: (USD gives no fallback; Storm draws such curves as 1-pixel lines, which a view-independent tube cannot be)
FALLBACK_WIDTH = 0.01

Warn = Callable[..., None]
Tessellator = Callable[[Usd.Prim, Usd.TimeCode, Warn], Triangles]

#: (u, v, spine) columns for each ``axis`` token: a rotation (determinant +1), as Hydra's generators
_AXIS_FRAME = {
    "X": np.array([[0, 0, 1], [1, 0, 0], [0, 1, 0]], np.float64),
    "Y": np.array([[0, 1, 0], [0, 0, 1], [1, 0, 0]], np.float64),
    "Z": np.eye(3),
}


def _empty() -> Triangles:
    return Triangles(
        positions=np.zeros((0, 3), np.float32),
        normals=np.zeros((0, 3), np.float32),
        point_indices=np.zeros(0, np.int32),
        uvs=None,
        triangles=np.zeros((0, 3), np.uint32),
        tri_face=np.zeros(0, np.int64),
        face_count=0,
    )


def _geometry(positions, normals, triangles, uvs=None, point_indices=None) -> Triangles:
    """A Triangles whose triangles form one face (GeomSubsets do not apply to these prims)."""
    triangles = np.asarray(triangles, np.uint32).reshape(-1, 3)
    n = np.asarray(normals, np.float64)
    n = n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-20)
    return Triangles(
        positions=np.asarray(positions, np.float32),
        normals=n.astype(np.float32),
        point_indices=np.arange(len(positions), dtype=np.int32) if point_indices is None else np.asarray(point_indices, np.int32),
        uvs=None if uvs is None else np.asarray(uvs, np.float32),
        triangles=triangles,
        tri_face=np.zeros(len(triangles), np.int64),
        face_count=1,
    )


def _value(prim: Usd.Prim, name: str, time) -> float:
    """An attribute's value at ``time`` (its schema fallback when unauthored), as a float."""
    v = prim.GetAttribute(name).Get(time)
    return float("nan") if v is None else float(v)


def _sizes(prim: Usd.Prim, time, warn: Warn, positive: tuple[str, ...], non_negative: tuple[str, ...] = ()) -> dict[str, float] | None:
    """The named sizes, or None (warned once) when one is not finite, or not > 0 (``positive``) / >= 0 (``non_negative``)."""
    out = {}
    for name in positive + non_negative:
        v = _value(prim, name, time)
        ok = np.isfinite(v) and (v > 0 if name in positive else v >= 0)
        if not ok:
            need = "> 0" if name in positive else ">= 0"
            warn(("gprim-size", str(prim.GetPath())), "%s: %s %s must be %s; not drawn", prim.GetPath(), prim.GetTypeName(), f"{name} = {v:g}", need)
            return None
        out[name] = v
    return out


def _axis(prim: Usd.Prim, time) -> np.ndarray:
    return _AXIS_FRAME.get(str(prim.GetAttribute("axis").Get(time) or "Z"), _AXIS_FRAME["Z"])


# ---------------------------------------------------------------------------
# Surfaces of revolution
# ---------------------------------------------------------------------------


@dataclass
class _Strip:
    """A profile polyline in the (radial, axial) half-plane, bottom to top, and its outward normals."""

    r: np.ndarray
    z: np.ndarray
    nr: np.ndarray
    nz: np.ndarray


def _arc(cz: float, radius: float, lat0: float, lat1: float, rows: int) -> _Strip:
    """A meridian arc of the sphere centred ``cz`` on the spine, in latitude steps of at most 180 / ``rows`` degrees.

    An arc crossing the equator gets a row there, so the widest ring is exact.
    """
    step = np.pi / rows
    stops = [lat0, 0.0, lat1] if lat0 < 0 < lat1 else [lat0, lat1]
    pieces = [np.linspace(a, b, max(1, int(np.ceil((b - a) / step - 1e-9))) + 1) for a, b in zip(stops, stops[1:])]
    lat = np.concatenate([pieces[0]] + [p[1:] for p in pieces[1:]])
    c, s = np.cos(lat), np.sin(lat)
    return _Strip(np.maximum(radius * c, 0.0), cz + radius * s, c, s)


def _line(r0: float, z0: float, r1: float, z1: float, normal: tuple[float, float]) -> _Strip:
    n = np.asarray(normal, np.float64) / np.linalg.norm(normal)
    return _Strip(np.array([r0, r1]), np.array([z0, z1]), np.full(2, n[0]), np.full(2, n[1]))


def _lathe(strips: list[_Strip], segments: int, frame: np.ndarray) -> Triangles:
    """Revolve profile strips about the spine; faces join consecutive rows of a strip, none between strips.

    A row on the spine (radius 0: a pole or an apex) keeps one triangle per
    segment and takes the segment's middle angle for its normal and ``u``.
    """
    lengths = [np.hypot(np.diff(s.r), np.diff(s.z)) for s in strips]
    total = max(sum(float(x.sum()) for x in lengths), 1e-30)
    columns = segments + 1
    positions, normals, uvs, triangles = [], [], [], []
    base, walked = 0, 0.0
    for strip, length in zip(strips, lengths):
        if not np.any(strip.r > 0):
            continue
        rows = len(strip.r)
        pole = strip.r <= 0
        j = np.arange(columns)
        angle = 2 * np.pi * (j[None, :] + 0.5 * pole[:, None]) / segments  # (rows, columns)
        c, s = np.cos(angle), np.sin(angle)
        positions.append(np.stack([strip.r[:, None] * c, strip.r[:, None] * s, np.broadcast_to(strip.z[:, None], c.shape)], -1).reshape(-1, 3))
        normals.append(np.stack([strip.nr[:, None] * c, strip.nr[:, None] * s, np.broadcast_to(strip.nz[:, None], c.shape)], -1).reshape(-1, 3))
        v = (walked + np.concatenate([[0.0], np.cumsum(length)])) / total
        walked += float(length.sum())
        uvs.append(np.stack([angle / (2 * np.pi), np.broadcast_to(v[:, None], c.shape)], -1).reshape(-1, 2))
        i, k = np.meshgrid(np.arange(rows - 1), np.arange(segments), indexing="ij")
        a = base + i * columns + k
        b, d = a + 1, a + columns
        c_ = d + 1
        lower = np.stack([a, b, c_], -1)  # (a, b, c): degenerate when row i is a pole
        upper = np.stack([a, c_, d], -1)  # (a, c, d): degenerate when row i + 1 is a pole
        top_pole = pole[1:][:, None]
        lower = np.where(top_pole[..., None], np.stack([a, b, d], -1), lower)  # apex above: its vertex of this segment is d
        keep_lower = ~np.broadcast_to(pole[:-1][:, None], a.shape)
        keep_upper = ~np.broadcast_to(top_pole, a.shape)
        triangles += [lower[keep_lower], upper[keep_upper]]
        base += rows * columns
    if not positions:
        return _empty()
    p = np.concatenate(positions) @ frame.T
    n = np.concatenate(normals) @ frame.T
    return _geometry(p, n, np.concatenate(triangles), np.concatenate(uvs))


def sphere_geometry(prim: Usd.Prim, time, warn: Warn, density: Density = FINE) -> Triangles:
    """``UsdGeom.Sphere``: ``density.sphere`` segments x ``density.rows`` latitude steps, poles on Z."""
    size = _sizes(prim, time, warn, ("radius",))
    if size is None:
        return _empty()
    return _lathe([_arc(0.0, size["radius"], -np.pi / 2, np.pi / 2, density.rows)], density.sphere, np.eye(3))


def _capsule(prim, time, warn, bottom: str, top: str, density: Density) -> Triangles:
    size = _sizes(prim, time, warn, (bottom, top) if bottom != top else (bottom,), ("height",))
    if size is None:
        return _empty()
    rb, rt, h = size[bottom], size[top], size["height"]
    if abs(rb - rt) < h:  # the common tangent touches both spheres at this latitude
        lat = float(np.arcsin((rb - rt) / h))
    else:  # one sphere holds the other (or equal spheres at height 0): the larger alone
        lat = np.pi / 2 * float(np.sign(rb - rt))
    rows = 2 * density.cap_rows  # _arc's steps over 180 degrees
    lower, upper = _arc(-h / 2, rb, -np.pi / 2, lat, rows), _arc(h / 2, rt, lat, np.pi / 2, rows)
    joined = _Strip(*(np.concatenate([getattr(lower, f), getattr(upper, f)]) for f in ("r", "z", "nr", "nz")))
    return _lathe([joined], density.sphere, _axis(prim, time))


def capsule_geometry(prim: Usd.Prim, time, warn: Warn, density: Density = FINE) -> Triangles:
    """``UsdGeom.Capsule``: a cylinder of ``height`` between two hemispheres of ``radius``."""
    return _capsule(prim, time, warn, "radius", "radius", density)


def capsule1_geometry(prim: Usd.Prim, time, warn: Warn, density: Density = FINE) -> Triangles:
    """``UsdGeom.Capsule_1``: spheres of ``radiusBottom`` / ``radiusTop`` at ``-+height/2`` and their tangent cone."""
    return _capsule(prim, time, warn, "radiusBottom", "radiusTop", density)


def _frustum(prim, time, rb: float, rt: float, h: float, density: Density) -> Triangles:
    """Closed conical frustum: flat caps (own vertices) and a smooth side, ``density.round`` segments around."""
    strips = [
        _line(0.0, -h / 2, rb, -h / 2, (0.0, -1.0)),
        _line(rb, -h / 2, rt, h / 2, (h, rb - rt)),
        _line(rt, h / 2, 0.0, h / 2, (0.0, 1.0)),
    ]
    return _lathe(strips, density.round, _axis(prim, time))


def cylinder_geometry(prim: Usd.Prim, time, warn: Warn, density: Density = FINE) -> Triangles:
    """``UsdGeom.Cylinder``: ``radius``, ``height`` along ``axis``, capped."""
    size = _sizes(prim, time, warn, ("radius", "height"))
    return _empty() if size is None else _frustum(prim, time, size["radius"], size["radius"], size["height"], density)


def cylinder1_geometry(prim: Usd.Prim, time, warn: Warn, density: Density = FINE) -> Triangles:
    """``UsdGeom.Cylinder_1``: ``radiusBottom`` at ``-height/2``, ``radiusTop`` at ``+height/2`` (either may be 0)."""
    size = _sizes(prim, time, warn, ("height",), ("radiusBottom", "radiusTop"))
    if size is None:
        return _empty()
    if size["radiusBottom"] == 0 and size["radiusTop"] == 0:
        warn(("gprim-size", str(prim.GetPath())), "%s: Cylinder_1 radiusBottom and radiusTop are both 0; not drawn", prim.GetPath())
        return _empty()
    return _frustum(prim, time, size["radiusBottom"], size["radiusTop"], size["height"], density)


def cone_geometry(prim: Usd.Prim, time, warn: Warn, density: Density = FINE) -> Triangles:
    """``UsdGeom.Cone``: base of ``radius`` at ``-height/2``, apex at ``+height/2``."""
    size = _sizes(prim, time, warn, ("radius", "height"))
    return _empty() if size is None else _frustum(prim, time, size["radius"], 0.0, size["height"], density)


# ---------------------------------------------------------------------------
# Flat solids
# ---------------------------------------------------------------------------

_CUBE_POINTS = np.array(
    [[-1, -1, -1], [1, -1, -1], [1, 1, -1], [-1, 1, -1], [-1, -1, 1], [1, -1, 1], [1, 1, 1], [-1, 1, 1]], np.float32
)
_CUBE_FACES = np.array(
    [[4, 5, 6, 7], [1, 0, 3, 2], [5, 1, 2, 6], [0, 4, 7, 3], [7, 6, 2, 3], [0, 1, 5, 4]], np.int64
)
_CUBE_NORMALS = np.array([[0, 0, 1], [0, 0, -1], [1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0]], np.float32)
_QUAD_ST = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], np.float32)


def cube_geometry(prim: Usd.Prim, time, warn: Warn) -> Triangles:
    """``UsdGeom.Cube`` of edge ``size``: 6 flat quads (12 triangles, 24 vertices)."""
    size = _sizes(prim, time, warn, ("size",))
    if size is None:
        return _empty()
    return build_geometry(
        _CUBE_POINTS * (size["size"] / 2),
        np.full(6, 4),
        _CUBE_FACES.reshape(-1),
        normals=Attr(_CUBE_NORMALS, "uniform"),
        uvs=Attr(np.tile(_QUAD_ST, (6, 1)), "faceVarying"),
        where=str(prim.GetPath()),
    )


#: (width axis, length axis) per ``axis`` token, from the Plane schema
_PLANE_AXES = {"X": (2, 1), "Y": (0, 2), "Z": (0, 1)}


def plane_geometry(prim: Usd.Prim, time, warn: Warn) -> Triangles:
    """``UsdGeom.Plane``: one ``width`` x ``length`` quad facing ``+axis`` (double-sided by its schema fallback)."""
    size = _sizes(prim, time, warn, ("width", "length"))
    if size is None:
        return _empty()
    axis = str(prim.GetAttribute("axis").Get(time) or "Z")
    wa, la = _PLANE_AXES.get(axis, _PLANE_AXES["Z"])
    na = 3 - wa - la
    p = np.zeros((4, 3))
    p[:, wa] = (_QUAD_ST[:, 0] - 0.5) * size["width"]
    p[:, la] = (_QUAD_ST[:, 1] - 0.5) * size["length"]
    n = np.zeros((4, 3))
    n[:, na] = 1.0
    tris = np.array([[0, 1, 2], [0, 2, 3]])
    if np.cross(p[1] - p[0], p[2] - p[0])[na] < 0:
        tris = tris[:, ::-1]
    return _geometry(p, n, tris, _QUAD_ST)


# ---------------------------------------------------------------------------
# Curves and points
# ---------------------------------------------------------------------------

#: tube sides and samples per cubic segment: the normal density, then the coarser one used above the budget
CURVE_DENSITIES = ((6, 8), (3, 4))

_BASIS = {  # row k: coefficients of t**(3-k); point(t) = [t^3 t^2 t 1] @ M @ P[0:4]
    "bezier": np.array([[-1, 3, -3, 1], [3, -6, 3, 0], [-3, 3, 0, 0], [1, 0, 0, 0]], np.float64),
    "bspline": np.array([[-1, 3, -3, 1], [3, -6, 3, 0], [-3, 0, 3, 0], [1, 4, 1, 0]], np.float64) / 6,
    "catmullRom": np.array([[-1, 3, -3, 1], [2, -5, 4, -1], [-1, 0, 1, 0], [0, 2, 0, 0]], np.float64) / 2,
}


def basis_weights(basis: str, t: np.ndarray) -> np.ndarray:
    """(len(t), 4) weights of a cubic segment's 4 control points at parameters ``t`` in [0, 1]."""
    t = np.asarray(t, np.float64)
    powers = np.stack([t**3, t**2, t, np.ones_like(t)], -1)
    return powers @ _BASIS[basis]


@dataclass
class _Curves:
    """Every curve's segments as control-point index rows into ``points`` (phantom points appended for pinned)."""

    points: np.ndarray  # (P', 3) control points, phantoms last
    source: np.ndarray  # (P',) authored point each control point stands for
    segments: np.ndarray  # (S, 2 | 4) control indices per segment
    curve_of_segment: np.ndarray  # (S,)
    periodic: bool
    counts: np.ndarray  # (C,) authored vertex count per curve
    segment_counts: np.ndarray  # (C,) segments per curve (0: skipped)


def _curve_segments(points: np.ndarray, counts: np.ndarray, cubic: bool, basis: str, wrap: str) -> _Curves:
    starts = np.cumsum(counts) - counts
    periodic = wrap == "periodic"
    pinned = wrap == "pinned" and cubic and basis != "bezier"
    step = 3 if cubic and basis == "bezier" else 1
    order = 4 if cubic else 2
    n = counts.astype(np.int64)
    if periodic:  # closed curves need 3 vertices
        segs = np.where(n >= 3, n // step, 0)
    elif pinned:
        segs = np.where(n >= 2, n - 1, 0)
    else:
        segs = np.where(n >= order, (n - order) // step + 1, 0)
    pts, src = [points], [np.arange(len(points))]
    phantom_first = phantom_last = None
    if pinned:  # P[-1] = 2 P[0] - P[1], P[n] = 2 P[n-1] - P[n-2]: the curve then reaches its end points
        ok = segs > 0
        first, last = starts[ok], starts[ok] + n[ok] - 1
        phantom_first = np.full(len(counts), -1)
        phantom_last = np.full(len(counts), -1)
        phantom_first[ok] = len(points) + np.arange(ok.sum())
        phantom_last[ok] = len(points) + ok.sum() + np.arange(ok.sum())
        pts += [2 * points[first] - points[first + 1], 2 * points[last] - points[last - 1]]
        src += [first, last]
    curve = np.repeat(np.arange(len(counts)), segs)
    k = np.arange(int(segs.sum())) - np.repeat(np.cumsum(segs) - segs, segs)  # segment index within its curve
    local = k[:, None] * step + np.arange(order)[None, :]  # control indices within the curve
    if pinned:
        local = local - 1  # segment k spans P[k-1] .. P[k+2]
    nc = n[curve][:, None]
    if periodic:
        local = local % nc
    index = starts[curve][:, None] + np.clip(local, 0, None)
    if pinned:
        index = np.where(local < 0, phantom_first[curve][:, None], index)
        index = np.where(local >= nc, phantom_last[curve][:, None], index)
    return _Curves(np.concatenate(pts), np.concatenate(src), index, curve, periodic, n, segs)


def _widths(prim: Usd.Prim, time, warn: Warn, per: dict[str, int], points: np.ndarray) -> tuple[np.ndarray, str]:
    """``primvars:widths`` (preferred) or ``widths`` with its interpolation; ``per`` = values expected per interpolation.

    A single value is constant whatever its interpolation (a common shortcut
    for the schema's default ``vertex``). ``faceVarying`` reads as ``varying``
    (the same for curves); negative widths are taken as 0. Unauthored widths,
    or a count that fits no interpolation, warn once naming the prim and use
    :data:`FALLBACK_WIDTH` times the diagonal of the points' bounding box.
    """
    attr = read_primvar(prim, "widths", time)
    if attr is None:
        widths = prim.GetAttribute("widths")
        raw = widths.Get(time)
        rows = None if raw is None else primvar_rows(raw, widths.GetTypeName().isArray)
        if rows is not None and rows.size:
            interp = str(UsdGeom.Curves(prim).GetWidthsInterpolation() if prim.IsA(UsdGeom.Curves) else UsdGeom.Points(prim).GetWidthsInterpolation())
            attr = Attr(rows.reshape(-1, 1), interp)
    fallback = FALLBACK_WIDTH * float(np.linalg.norm(np.ptp(points, axis=0)))
    path = str(prim.GetPath())
    if attr is None:
        warn(("widths", path), "%s: no widths authored; drawn %.3g wide (%g of its extent)", path, fallback, FALLBACK_WIDTH)
        return np.array([fallback]), "constant"
    interp = "varying" if attr.interpolation == "faceVarying" else attr.interpolation
    values = np.asarray(attr.values[:, 0], np.float64)
    if len(values) == 1:  # one value is a constant, whatever the (default vertex) interpolation says
        interp = "constant"
    want = per.get(interp)
    if want is None or len(values) != want:
        warn(
            ("widths", path),
            "%s: %d widths do not fit %s interpolation (%s expected); drawn %.3g wide (%g of its extent)",
            path, len(values), attr.interpolation, "a known interpolation" if want is None else want, fallback, FALLBACK_WIDTH,
        )
        return np.array([fallback]), "constant"
    return np.maximum(np.nan_to_num(values), 0.0), interp


def _unit(v: np.ndarray) -> np.ndarray:
    length = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.where(length > 1e-12, v / np.maximum(length, 1e-30), 0.0)


def _any_perpendicular(t: np.ndarray) -> np.ndarray:
    return _unit(np.cross(t, np.eye(3)[np.argmin(np.abs(t), axis=1)]))


def _tube_frames(centres: np.ndarray, curve_start: np.ndarray, curve_len: np.ndarray, closed: bool):
    """Per sample: unit tangent (the bisector at joints), a rotation-minimising normal, and the mitre axis and stretch.

    Consecutive samples must differ (:func:`_drop_repeats`). Normals are
    transported along each curve by double reflection (Wang et al. 2008); on
    closed curves the twist left after a full turn is spread evenly so the
    last ring meets the first. At a joint bending by ``b`` the ring is
    stretched by ``1 / cos(b / 2)`` across the bend (a mitre; bends over 120
    degrees are stretched as 120).
    """
    m = len(centres)
    curve = np.repeat(np.arange(len(curve_start)), curve_len)
    local = np.arange(m) - curve_start[curve]
    end = curve_start + curve_len - 1
    nxt = np.where(local + 1 < curve_len[curve], np.arange(m) + 1, curve_start[curve] if closed else np.arange(m))
    prv = np.where(local > 0, np.arange(m) - 1, end[curve] if closed else np.arange(m))
    u_out = _unit(centres[nxt] - centres)
    u_in = _unit(centres - centres[prv])
    u_in = np.where(np.any(u_in != 0, axis=1)[:, None], u_in, u_out)  # open ends: the one side there is
    u_out = np.where(np.any(u_out != 0, axis=1)[:, None], u_out, u_in)
    tangent = _unit(u_in + u_out)
    folded = ~np.any(tangent != 0, axis=1)  # a 180 degree turn: any direction across it
    tangent[folded] = _any_perpendicular(u_in[folded])
    bend = _unit(u_out - u_in)
    stretch = 1.0 / np.clip(np.einsum("ij,ij->i", u_in, tangent), 0.5, 1.0) - 1.0

    normal = np.zeros_like(centres)
    normal[curve_start] = _any_perpendicular(tangent[curve_start])
    order = np.argsort(-curve_len, kind="stable")
    longest_first = -curve_len[order]
    for k in range(1, int(curve_len.max(initial=0))):
        active = order[: int(np.searchsorted(longest_first, -k, side="left"))]  # curves with more than k samples
        i = curve_start[active] + k
        normal[i] = _reflect_frame(centres[i - 1], centres[i], tangent[i - 1], tangent[i], normal[i - 1])
    if closed:
        first = curve_start
        carried = _reflect_frame(centres[end], centres[first], tangent[end], tangent[first], normal[end])
        b0 = np.cross(tangent[first], normal[first])
        twist = np.arctan2(np.einsum("ij,ij->i", carried, b0), np.einsum("ij,ij->i", carried, normal[first]))
        angle = (-twist[curve] * local / curve_len[curve])[:, None]
        normal = np.cos(angle) * normal + np.sin(angle) * np.cross(tangent, normal)
    return tangent, normal, bend, stretch


def _reflect_frame(x0, x1, t0, t1, r0) -> np.ndarray:
    """Double-reflection transport of normals ``r0`` at (x0, t0) to (x1, t1), re-orthogonalised against ``t1``."""

    def reflect(v, c, w):  # w reflected in the plane normal to v (c = v.v)
        return w - (2 / c) * np.einsum("ij,ij->i", v, w)[:, None] * v

    v1 = x1 - x0
    c1 = np.maximum(np.einsum("ij,ij->i", v1, v1), 1e-30)[:, None]
    r_l, t_l = reflect(v1, c1, r0), reflect(v1, c1, t0)
    v2 = t1 - t_l
    c2 = np.einsum("ij,ij->i", v2, v2)[:, None]
    r1 = np.where(c2 > 1e-24, reflect(v2, np.maximum(c2, 1e-30), r_l), r_l)
    r1 = _unit(r1 - np.einsum("ij,ij->i", r1, t1)[:, None] * t1)
    lost = ~np.any(r1 != 0, axis=1)
    r1[lost] = _any_perpendicular(t1[lost])
    return r1


def _curve_samples(curves: _Curves, cubic: bool, basis: str, samples: int, widths: np.ndarray, interp: str):
    """Centre-line samples of every drawn curve: positions, widths, source points, and per-curve (start, count).

    Linear curves are sampled at their vertices (exact); cubic segments at
    ``samples`` equal parameter steps. Nonperiodic curves end with their last
    segment's ``t = 1``; periodic ones close back to their first sample.
    Widths: ``vertex`` values follow the curve's basis like the points (pinned
    phantoms extrapolated alike), ``varying`` ones are linear along each
    segment, ``uniform`` ones are per curve.
    """
    per_seg = samples if cubic else 1
    seg_curve = curves.curve_of_segment
    n_seg = len(curves.segments)
    seg_rows = np.repeat(np.arange(n_seg), per_seg)
    t_rows = np.tile(np.arange(per_seg) / per_seg, n_seg)
    if not curves.periodic and n_seg:  # t = 1 on the last segment of each curve
        ends = np.r_[np.nonzero(np.diff(seg_curve))[0], n_seg - 1]
        seg_rows = np.insert(seg_rows, (ends + 1) * per_seg, ends)
        t_rows = np.insert(t_rows, (ends + 1) * per_seg, 1.0)
    weights = basis_weights(basis, t_rows) if cubic else np.stack([1 - t_rows, t_rows], -1)
    ctrl = curves.segments[seg_rows]
    centres = np.einsum("sk,skc->sc", weights, curves.points[ctrl])
    source = curves.source[ctrl[np.arange(len(ctrl)), np.argmax(weights, axis=1)]]
    row_curve = seg_curve[seg_rows]
    if interp == "vertex":
        phantoms = curves.source[len(widths) :]
        half = len(phantoms) // 2
        firsts, lasts = phantoms[:half], phantoms[half:]
        w_ctrl = np.concatenate([widths, 2 * widths[firsts] - widths[firsts + 1], 2 * widths[lasts] - widths[lasts - 1]])
        w = np.einsum("sk,sk->s", weights, w_ctrl[ctrl])
    elif interp == "varying":
        per_curve = _varying_counts(curves)
        k = seg_rows - (np.cumsum(curves.segment_counts) - curves.segment_counts)[row_curve]
        a = (np.cumsum(per_curve) - per_curve)[row_curve] + k
        b = np.where(k + 1 < per_curve[row_curve], a + 1, a + 1 - per_curve[row_curve])  # periodic: back to the first
        w = (1 - t_rows) * widths[a] + t_rows * widths[b]
    elif interp == "uniform":
        w = widths[row_curve]
    else:
        w = np.full(len(t_rows), widths[0])
    count = np.bincount(row_curve, minlength=len(curves.counts))
    drawn = count > 0
    return centres, np.maximum(w, 0.0), source, (np.cumsum(count) - count)[drawn], count[drawn]


def _varying_counts(curves: _Curves) -> np.ndarray:
    """Varying values per curve: one per segment end (periodic curves share the first), none for curves not drawn."""
    return np.where(curves.segment_counts > 0, curves.segment_counts + (0 if curves.periodic else 1), 0)


def _drop_repeats(centres, widths, source, starts, lengths, closed: bool):
    """Remove samples equal to the one before them on their curve (and, closed, a last equal to the first); drop curves left with one."""
    curve = np.repeat(np.arange(len(starts)), lengths)
    idx = np.arange(len(centres))
    first = idx == starts[curve]
    keep = first | np.any(np.abs(centres - centres[np.maximum(idx - 1, 0)]) > 1e-7 * (1 + np.abs(centres)), axis=1)
    if closed:
        last = idx == (starts + lengths - 1)[curve]
        same_as_first = ~np.any(np.abs(centres - centres[starts[curve]]) > 1e-7 * (1 + np.abs(centres)), axis=1)
        keep &= ~(last & same_as_first & ~first)
    lengths = np.bincount(curve[keep], minlength=len(starts))
    keep &= (lengths >= 2)[curve]
    lengths = lengths[lengths >= 2]
    return centres[keep], widths[keep], source[keep], np.cumsum(lengths) - lengths, lengths


def _tube_triangles(starts: np.ndarray, lengths: np.ndarray, sides: int, closed: bool) -> np.ndarray:
    """Side quads between consecutive rings (ring ``i`` holds vertices ``i * sides + a``), counter-clockwise from outside."""
    pieces = lengths if closed else lengths - 1
    curve = np.repeat(np.arange(len(starts)), pieces)
    ring = starts[curve] + np.arange(int(pieces.sum())) - np.repeat(np.cumsum(pieces) - pieces, pieces)
    nxt = np.where(ring + 1 < starts[curve] + lengths[curve], ring + 1, starts[curve])
    a = np.arange(sides)
    b = (a + 1) % sides
    r0, r1 = ring[:, None] * sides, nxt[:, None] * sides
    quads = np.stack([r0 + a, r0 + b, r1 + b, r1 + a], -1).reshape(-1, 4)  # around the tangent, then along it
    return np.concatenate([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]])


def _curve_triangle_count(curves: _Curves, cubic: bool, sides: int, samples: int) -> int:
    drawn = curves.segment_counts[curves.segment_counts > 0]
    rings = drawn * (samples if cubic else 1) + (0 if curves.periodic else 1)
    pieces = rings if curves.periodic else rings - 1
    caps = 0 if curves.periodic else 2 * (sides - 2) * len(rings)
    return int(2 * sides * pieces.sum()) + caps


def curves_geometry(prim: Usd.Prim, time, warn: Warn) -> Triangles:
    """``UsdGeom.BasisCurves`` as closed tubes of diameter ``widths`` (an approximation of USD's ribbons).

    :data:`CURVE_DENSITIES`: 6 sides and 8 samples per cubic segment (linear
    curves: their vertices, exact); above :data:`MAX_PRIM_TRIANGLES` 3 sides
    and 4 samples, then skipped. Cubic segments follow ``basis`` (bezier:
    vstep 3; bspline, catmullRom: vstep 1) and ``wrap`` (periodic closes the
    curve; pinned adds the phantom points ``2 P0 - P1`` and ``2 Pn-1 - Pn-2``
    so bspline and catmullRom reach their end points). Open tubes get flat
    end caps. Each vertex maps (``point_indices``) to the control point
    weighing most at its sample, so skinned curves follow their joints.
    ``normals`` (oriented ribbons) are not read.
    """
    path = str(prim.GetPath())
    schema = UsdGeom.BasisCurves(prim)
    points = read_points(schema, time, warn)
    if points is None and schema.GetPointsAttr().HasValue():
        return _empty()  # points of a type Storm does not read: read_points warned
    counts = schema.GetCurveVertexCountsAttr().Get(time)
    points = np.zeros((0, 3)) if points is None else points.astype(np.float64)
    counts = np.zeros(0, np.int64) if counts is None else np.asarray(counts, np.int64).reshape(-1)
    if len(points) == 0 or len(counts) == 0:
        warn(("curves", path), "%s: BasisCurves has no points or curveVertexCounts; not drawn", path)
        return _empty()
    if counts.min() < 0 or counts.sum() != len(points):
        warn(("curves", path), "%s: curveVertexCounts sum to %d but there are %d points; not drawn", path, int(counts.sum()), len(points))
        return _empty()
    cubic = str(schema.GetTypeAttr().Get(time)) != UsdGeom.Tokens.linear
    basis = str(schema.GetBasisAttr().Get(time) or "bezier")
    if cubic and basis not in _BASIS:
        warn(("curves", path), "%s: basis '%s' is not supported (bezier, bspline, catmullRom); not drawn", path, basis)
        return _empty()
    wrap = str(schema.GetWrapAttr().Get(time) or "nonperiodic")
    curves = _curve_segments(points, counts, cubic, basis, wrap)
    kind = f"{wrap} {basis} cubic" if cubic else f"{wrap} linear"
    skipped = int((curves.segment_counts == 0).sum())
    if skipped:
        warn(("curve-counts", path), "%s: %d of %d curves have too few vertices for %s curves; those are not drawn", path, skipped, len(counts), kind)
    if cubic and basis == "bezier":
        extra = counts % 3 if wrap == "periodic" else (counts - 4) % 3
        if np.any((curves.segment_counts > 0) & (extra != 0)):
            warn(("bezier-counts", path), "%s: bezier curve vertex counts should be %s; the vertices after the last whole segment are ignored", path, "3k" if wrap == "periodic" else "4 + 3k")
    if not curves.segment_counts.any():
        return _empty()
    per = {"constant": 1, "uniform": len(counts), "vertex": len(points), "varying": int(_varying_counts(curves).sum())}
    widths, interp = _widths(prim, time, warn, per, points)
    level = _within_budget(prim, warn, [_curve_triangle_count(curves, cubic, s, k) for s, k in CURVE_DENSITIES], "with 3 sides and 4 samples per segment")
    if level is None:
        return _empty()
    sides, samples = CURVE_DENSITIES[level]
    centres, w, source, starts, lengths = _drop_repeats(*_curve_samples(curves, cubic, basis, samples, widths, interp), curves.periodic)
    if len(lengths) == 0:
        return _empty()
    tangent, normal, bend, stretch = _tube_frames(centres, starts, lengths, curves.periodic)
    angle = 2 * np.pi * np.arange(sides) / sides
    binormal = np.cross(tangent, normal)
    radial = np.cos(angle)[None, :, None] * normal[:, None, :] + np.sin(angle)[None, :, None] * binormal[:, None, :]  # (m, sides, 3)
    offset = radial * (w / 2)[:, None, None]
    offset = offset + np.einsum("msc,mc->ms", offset, bend)[..., None] * stretch[:, None, None] * bend[:, None, :]
    ring_points = centres[:, None, :] + offset
    positions, normals, point_idx = [ring_points.reshape(-1, 3)], [radial.reshape(-1, 3)], [np.repeat(source, sides)]
    triangles = [_tube_triangles(starts, lengths, sides, curves.periodic)]
    if not curves.periodic:  # flat end caps on their own vertices, facing out of the tube
        fan = np.stack([np.zeros(sides - 2, np.int64), np.arange(1, sides - 1), np.arange(2, sides)], -1)
        base = len(ring_points) * sides
        for ring, sign in ((starts, -1.0), (starts + lengths - 1, 1.0)):
            positions.append(ring_points[ring].reshape(-1, 3))
            normals.append(np.repeat(sign * tangent[ring], sides, axis=0))
            point_idx.append(np.repeat(source[ring], sides))
            tri = (base + np.arange(len(ring)) * sides)[:, None, None] + (fan if sign > 0 else fan[:, ::-1])[None]
            triangles.append(tri.reshape(-1, 3))
            base += len(ring) * sides
    return _geometry(np.concatenate(positions), np.concatenate(normals), np.concatenate(triangles), None, np.concatenate(point_idx))


def _icosahedron() -> tuple[np.ndarray, np.ndarray]:
    g = (1 + 5**0.5) / 2
    v = np.array([[-1, g, 0], [1, g, 0], [-1, -g, 0], [1, -g, 0], [0, -1, g], [0, 1, g], [0, -1, -g], [0, 1, -g], [g, 0, -1], [g, 0, 1], [-g, 0, -1], [-g, 0, 1]], np.float64)
    f = np.array([[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4], [11, 10, 2], [10, 7, 6], [7, 1, 8],
                  [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8], [3, 8, 9], [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1]])
    return v / np.linalg.norm(v, axis=1, keepdims=True), f


def _octahedron() -> tuple[np.ndarray, np.ndarray]:
    v = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], np.float64)
    f = np.array([[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4], [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]])
    return v, f


#: unit spheres for points: an icosahedron (20 triangles), then an octahedron (8) above the budget
POINT_SHAPES = (_icosahedron(), _octahedron())


def points_geometry(prim: Usd.Prim, time, warn: Warn) -> Triangles:
    """``UsdGeom.Points`` as low-poly spheres of diameter ``widths`` (an approximation of USD's sprites).

    An icosahedron per point with vertex normals of the sphere; above
    :data:`MAX_PRIM_TRIANGLES` an octahedron, then skipped. Widths are
    constant or per point (vertex / varying).
    """
    path = str(prim.GetPath())
    raw = read_points(UsdGeom.Points(prim), time, warn)
    if raw is None and UsdGeom.Points(prim).GetPointsAttr().HasValue():
        return _empty()  # points of a type Storm does not read: read_points warned
    points = np.zeros((0, 3)) if raw is None else raw.astype(np.float64)
    if len(points) == 0:
        warn(("points", path), "%s: Points has no points; not drawn", path)
        return _empty()
    n = len(points)
    widths, interp = _widths(prim, time, warn, {"constant": 1, "vertex": n, "varying": n}, points)
    shape = _within_budget(prim, warn, [n * len(f) for _, f in POINT_SHAPES], "as octahedra")
    if shape is None:
        return _empty()
    unit, faces = POINT_SHAPES[shape]
    radius = (widths if interp != "constant" else np.full(n, widths[0])) / 2
    positions = (points[:, None, :] + radius[:, None, None] * unit[None]).reshape(-1, 3)
    normals = np.tile(unit, (n, 1))
    triangles = (np.arange(n) * len(unit))[:, None, None] + faces[None]
    return _geometry(positions, normals, triangles.reshape(-1, 3), None, np.repeat(np.arange(n), len(unit)))


def _within_budget(prim: Usd.Prim, warn: Warn, triangles: list[int], coarser: str) -> int | None:
    """Index of the first density within :data:`MAX_PRIM_TRIANGLES` (warned when not the first), or None (warned: skipped)."""
    path = str(prim.GetPath())
    for level, count in enumerate(triangles):
        if count <= MAX_PRIM_TRIANGLES:
            if level:
                warn(("budget", path), "%s: %d triangles exceed the %d per prim; drawn %s (%d triangles)", path, triangles[0], MAX_PRIM_TRIANGLES, coarser, count)
            return level
    warn(("budget", path), "%s: %d triangles even when drawn %s exceed the %d per prim; not drawn", path, triangles[-1], coarser, MAX_PRIM_TRIANGLES)
    return None


#: schema class -> tessellator (``UsdGeom.Mesh`` is read by :func:`passkit.meshes.mesh_geometry`)
TESSELLATORS: dict[type, Tessellator] = {
    UsdGeom.Cube: cube_geometry,
    UsdGeom.Sphere: sphere_geometry,
    UsdGeom.Cylinder: cylinder_geometry,
    UsdGeom.Cylinder_1: cylinder1_geometry,
    UsdGeom.Cone: cone_geometry,
    UsdGeom.Capsule: capsule_geometry,
    UsdGeom.Capsule_1: capsule1_geometry,
    UsdGeom.Plane: plane_geometry,
    UsdGeom.BasisCurves: curves_geometry,
    UsdGeom.Points: points_geometry,
}


#: the tessellators that take a :class:`Density`
_ROUND = (UsdGeom.Sphere, UsdGeom.Cylinder, UsdGeom.Cylinder_1, UsdGeom.Cone, UsdGeom.Capsule, UsdGeom.Capsule_1)


def tessellators(density: str = "fine") -> dict[type, Tessellator]:
    """:data:`TESSELLATORS` with the round solids at the ``scene.tessellation`` density named ``density``."""
    if density == "fine":
        return TESSELLATORS
    chosen = DENSITIES[density]
    return {schema: partial(fn, density=chosen) if schema in _ROUND else fn for schema, fn in TESSELLATORS.items()}


def tessellator_for(prim: Usd.Prim, table: dict[type, Tessellator] = TESSELLATORS) -> Tessellator | None:
    """The tessellator of the first schema class in ``table`` that ``prim`` is (``None``: not drawn)."""
    for schema, tessellate in table.items():
        if prim.IsA(schema):
            return tessellate
    return None
