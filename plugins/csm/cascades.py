"""Cascade fitting for the shadow-casting directional light (numpy; the shaders only read the result).

Conventions: passkit world space (right-handed, +Y up, metres); ``light_dir``
is the unit vector from surfaces *toward* the light (``Light.direction``).

* **Splits** (practical split scheme, Zhang et al. 2006): for ``N`` cascades over
  ``[near, far]``, ``d_i = lambda * near * (far / near)^(i/N) + (1 - lambda) * (near + (far - near) * i / N)``.
* **Fit**: each slice of the view frustum (a box, for an orthographic camera) is enclosed in a bounding sphere
  (centre = mean of its 8 corners, radius = farthest corner, rounded *up* to a
  multiple of 1/16 m so small rotations of the camera do not resize it). The
  cascade is the orthographic box of half-width ``r`` around the centre, seen
  down ``-light_dir``.
* **Texel snapping**: the centre is moved, in light space, to a multiple of the
  texel size ``2 r / size``, so a moving camera shifts the map by whole texels
  and shadow edges do not swim.
* **Depth range**: the box extends toward the light to the scene bounds, so
  casters between the light and the slice are drawn.
* Matrices are column-vector, 4x4: ``light_view`` (world -> light space, the
  light looking down its -Z), ``light_proj`` (orthographic, to clip space), and
  ``atlas`` (clip -> the cascade's tile of the atlas in [0, 1] uv and depth).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from passkit.depth import view_position
from passkit.model import basis_from_direction, ortho_matrix

RADIUS_QUANTUM = 1.0 / 16.0  # metres
#: texels around a slice's outline whose casters are still drawn: the mask's 2x2 PCF footprint reaches one
HULL_MARGIN_TEXELS = 4


def split_distances(near: float, far: float, count: int, lam: float) -> np.ndarray:
    """``count + 1`` view depths from ``near`` to ``far`` (practical split scheme)."""
    i = np.arange(count + 1) / count
    log = near * (far / near) ** i
    uniform = near + (far - near) * i
    return lam * log + (1.0 - lam) * uniform


def frustum_slice_corners(view: np.ndarray, proj: np.ndarray, d0: float, d1: float) -> np.ndarray:
    """World-space corners (8, 3) of the view frustum between view depths ``d0`` and ``d1``."""
    inv_view = np.linalg.inv(view)
    # points at view depth d through the ndc corners (x, y) = (+-1, +-1): on the rays of a
    # perspective camera, on the parallel lines of an orthographic one
    d, x, y = np.meshgrid([d0, d1], [-1.0, 1.0], [-1.0, 1.0], indexing="ij")
    view_pts = view_position(np.stack([x.ravel(), y.ravel()], 1), d.ravel(), proj)
    return view_pts @ inv_view[:3, :3].T + inv_view[:3, 3]


@dataclass(frozen=True)
class Cascade:
    index: int
    near: float  # view depth where it starts, metres
    far: float  # view depth where it ends
    radius: float
    texel: float  # world size of one shadow-map texel, metres
    depth_range: float  # metres spanned by the map's depth [0, 1]
    light_view: np.ndarray
    light_proj: np.ndarray
    atlas: np.ndarray  # clip -> atlas uv/depth (tile ``index`` of ``count`` side by side)
    #: the slice's outline in light clip x, y: its corners' convex hull (K, 2), counter-clockwise, and how far
    #: (clip units) a caster may lie outside it and still be read (:data:`HULL_MARGIN_TEXELS`); None: the whole map
    hull: np.ndarray | None = None
    hull_margin: float = 0.0

    @property
    def world_to_atlas(self) -> np.ndarray:
        return self.atlas @ self.light_proj @ self.light_view


def fit_cascades(
    view: np.ndarray,
    proj: np.ndarray,
    light_dir: np.ndarray,
    near: float,
    far: float,
    count: int,
    lam: float,
    size: int,
    scene_bounds: np.ndarray,
) -> list[Cascade]:
    """The cascades of one frame (see the module docstring for every step)."""
    splits = split_distances(near, far, count, lam)
    rot = basis_from_direction(light_dir)  # world -> light space: rows x, y, z (z toward the light)
    bounds = np.asarray(scene_bounds, dtype=np.float64)
    box = np.array([[x, y, z] for x in bounds[:, 0] for y in bounds[:, 1] for z in bounds[:, 2]])
    box_z = box @ rot[2]
    out = []
    for i in range(count):
        corners = frustum_slice_corners(view, proj, splits[i], splits[i + 1])
        centre = corners.mean(axis=0)
        radius = np.ceil(np.max(np.linalg.norm(corners - centre, axis=1)) / RADIUS_QUANTUM) * RADIUS_QUANTUM
        texel = 2.0 * radius / size
        c = rot @ centre
        c[:2] = np.floor(c[:2] / texel) * texel  # snap to the texel grid, in light space
        # light space: origin at the snapped centre in x and y; z measured along light_dir
        top = max(float(box_z.max()), c[2] + radius) + 1.0  # toward the light: every caster
        bottom = min(float(box_z.min()), c[2] - radius) - 1.0
        light_view = np.eye(4)
        light_view[:3, :3] = rot
        light_view[:3, 3] = -np.array([c[0], c[1], top])
        light_proj = ortho_matrix(-radius, radius, -radius, radius, 0.0, top - bottom)
        atlas = np.eye(4)
        atlas[0, 0], atlas[0, 3] = 0.5 / count, (i + 0.5) / count
        atlas[1, 1], atlas[1, 3] = 0.5, 0.5
        atlas[2, 2], atlas[2, 3] = 0.5, 0.5
        outline = convex_hull_2d((np.c_[corners, np.ones(8)] @ (light_proj @ light_view).T)[:, :2])
        out.append(Cascade(i, float(splits[i]), float(splits[i + 1]), float(radius), float(texel), float(top - bottom), light_view, light_proj, atlas,
                           outline, HULL_MARGIN_TEXELS * 2.0 / size))
    return out


def shared_basis(cascades: list[Cascade]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The cascades' atlas transforms as one light basis and a per-cascade scale and offset.

    Every cascade of :func:`fit_cascades` looks along the same light basis, and its light
    projection and atlas tile are per-axis scales and offsets, so
    ``world_to_atlas[i] @ (x, 1) = scale[i] * (basis @ (x, 1))[:3] + offset[i]`` with
    ``basis`` the light rotation (a (4, 4) affine, no translation), ``scale`` and ``offset``
    (C, 3). The mask applies one matrix and then picks the cascade's scale and offset
    (``shadow_mask.frag.glsl``). Raises ``ValueError`` for cascades of different bases.
    """
    rot = cascades[0].light_view[:3, :3]
    basis = np.eye(4)
    basis[:3, :3] = rot
    scale, offset = [], []
    for c in cascades:
        proj = (c.atlas @ c.light_proj)[:3]
        if not np.allclose(c.light_view[:3, :3], rot, atol=1e-12) or not np.allclose(proj[:, :3], np.diag(np.diag(proj[:, :3])), atol=1e-12):
            raise ValueError("cascades do not share one light basis with axis-aligned projections")
        full = c.world_to_atlas
        scale.append(np.diag(proj[:, :3]))
        offset.append(full[:3, 3])
    return basis, np.array(scale), np.array(offset)


def cascade_coords(view_points: np.ndarray, depth: np.ndarray, view_to_light: np.ndarray, scale: np.ndarray, offset: np.ndarray,
                   far: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """numpy twin of the cascade pick in ``shadow_mask.frag.glsl``: atlas (u, v, depth) and cascade index per point.

    ``view_points`` (N, 3) view-space positions at positive view depths ``depth`` (N,);
    ``view_to_light`` the (4, 4) light basis after the inverse view; ``scale``, ``offset``
    (C, 3) per cascade (:func:`shared_basis`; the offset's z already less the receiver
    bias); ``far`` (C,) where each cascade ends. The cascade is the first with
    ``depth < far``; index -1 (coordinates 0) where none is.
    """
    q = view_points @ view_to_light[:3, :3].T + view_to_light[:3, 3]
    index = np.full(len(depth), -1)
    for i in range(len(far) - 1, -1, -1):
        index = np.where(depth < far[i], i, index)
    picked = np.clip(index, 0, None)
    coords = np.where((index >= 0)[:, None], q * scale[picked] + offset[picked], 0.0)
    return coords, index


def lit_in_tile(atlas_depth: np.ndarray, coords: np.ndarray, index: np.ndarray, count: int) -> np.ndarray:
    """numpy twin of ``shadow_in_tile`` (``shadow_lookup.glsl``) after the mask's cascade pick: the lit fraction.

    ``coords`` (N, 3) atlas (u, v, depth) and ``index`` (N,) from :func:`cascade_coords`; ``count``
    cascades side by side in ``atlas_depth`` ((H, W), row 0 at v = 0). The 2x2 footprint is
    kept inside the tile (u clamped to half a texel inside ``[i / count, (i + 1) / count]``);
    1 beyond the cascade's depth (``depth >= 1``) and where no cascade holds the point (index -1).
    """
    h, w = atlas_depth.shape
    lo = np.clip(index, 0, None) / count
    u = np.clip(coords[:, 0], lo + 0.5 / w, lo + 1.0 / count - 0.5 / w)
    v = np.clip(coords[:, 1], 0.5 / h, 1.0 - 0.5 / h)
    lit = pcf_2x2(atlas_depth, np.stack([u, v], 1), coords[:, 2])
    return np.where((index >= 0) & (coords[:, 2] < 1.0), lit, 1.0)


def convex_hull_2d(points: np.ndarray) -> np.ndarray:
    """The convex hull (K, 2) of 2D ``points``, counter-clockwise, collinear points dropped (monotone chain)."""
    pts = sorted({(float(x), float(y)) for x, y in np.asarray(points, np.float64)})
    if len(pts) < 3:
        return np.array(pts)

    def chain(seq):
        out: list[tuple[float, float]] = []
        for q in seq:
            while len(out) >= 2 and (out[-1][0] - out[-2][0]) * (q[1] - out[-2][1]) - (out[-1][1] - out[-2][1]) * (q[0] - out[-2][0]) <= 0:
                out.pop()
            out.append(q)
        return out[:-1]

    return np.array(chain(pts) + chain(reversed(pts)))


def aabb_corners(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """(N, 8, 4) homogeneous corners of N world AABBs given as (N, 3) minima and maxima."""
    pick = np.array([[i >> 2 & 1, i >> 1 & 1, i & 1] for i in range(8)], bool)
    corners = np.where(pick[None], hi[:, None, :], lo[:, None, :])
    return np.concatenate([corners, np.ones(corners.shape[:2] + (1,))], axis=-1)


def casters_visible(cascade: Cascade, corners: np.ndarray) -> np.ndarray:
    """Which AABBs ((N, 8, 4) corners) may shadow the cascade's slice: overlap, in light x and y (any depth),
    the slice's outline grown by its margin (``cascade.hull``), else the cascade's whole box.

    Each box is taken as its light-space rectangle in x and y, and tested against the outline by
    separating axes (the rectangle's two, the outline's edge normals). A receiver in the slice
    reads the map at its own light x, y, inside the outline, and its 2x2 filter a texel around
    it: a caster outside the grown outline writes no texel the slice reads, although the
    cascade's square (around the slice's bounding sphere) may hold it.
    """
    clip = corners @ (cascade.light_proj @ cascade.light_view).T
    lo, hi = clip[..., :2].min(axis=1), clip[..., :2].max(axis=1)
    seen = np.all(hi >= -1.0, axis=1) & np.all(lo <= 1.0, axis=1)
    if cascade.hull is None or len(cascade.hull) < 3:
        return seen
    hull, m = cascade.hull, cascade.hull_margin
    seen &= np.all(hi >= hull.min(axis=0) - m, axis=1) & np.all(lo <= hull.max(axis=0) + m, axis=1)
    edges = np.roll(hull, -1, axis=0) - hull
    normals = np.stack([edges[:, 1], -edges[:, 0]], axis=1)  # outward for a counter-clockwise outline
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    # the rectangle's corner farthest against each outward normal, and its distance past that edge
    near_x = np.where(normals[None, :, 0] > 0, lo[:, None, 0], hi[:, None, 0])
    near_y = np.where(normals[None, :, 1] > 0, lo[:, None, 1], hi[:, None, 1])
    past = (near_x - hull[None, :, 0]) * normals[None, :, 0] + (near_y - hull[None, :, 1]) * normals[None, :, 1]
    return seen & np.all(past <= m, axis=1)


def pcf_2x2(atlas_depth: np.ndarray, uv: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """Bilinear 2x2 percentage-closer filter, as GL_LINEAR on a depth-compare sampler does.

    ``atlas_depth`` is (H, W) with row 0 at v = 0 (GL order); ``uv`` (N, 2), ``ref`` (N,).
    Lit (1) where ``ref <= stored``.
    """
    h, w = atlas_depth.shape
    st = uv * np.array([w, h]) - 0.5
    base = np.floor(st).astype(int)
    f = st - base
    out = np.zeros(len(uv))
    for dx, dy, wgt in ((0, 0, (1 - f[:, 0]) * (1 - f[:, 1])), (1, 0, f[:, 0] * (1 - f[:, 1])), (0, 1, (1 - f[:, 0]) * f[:, 1]), (1, 1, f[:, 0] * f[:, 1])):
        x = np.clip(base[:, 0] + dx, 0, w - 1)
        y = np.clip(base[:, 1] + dy, 0, h - 1)
        out += wgt * (ref <= atlas_depth[y, x])
    return out
