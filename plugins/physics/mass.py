"""Mass properties of collision shapes and of the bodies they make up (SI units: kg, m, kg m^2).

Per shape, in its own frame and about its own centroid, for density 1
(:func:`unit_properties` returns volume ``V``, centroid ``c`` and inertia
``J`` such that a shape of density ``rho`` has mass ``rho V`` and inertia
``rho J``):

* box of half extents ``(a, b, c)``: ``V = 8abc``, ``J = V diag(b^2 + c^2, a^2 + c^2, a^2 + b^2) / 3``;
* sphere of radius ``r``: ``V = 4/3 pi r^3``, ``J = 2/5 V r^2 I``;
* cylinder of radius ``r`` and half height ``h`` along ``z``: ``V = 2 pi r^2 h``,
  ``J_zz = V r^2 / 2``, ``J_xx = J_yy = V (3 r^2 + 4 h^2) / 12``;
* capsule (a cylinder of half height ``h`` with hemispherical caps of radius
  ``r``) along ``z``: cylinder ``V_c`` as above, both caps ``V_s = 4/3 pi r^3``,
  ``J_zz = V_c r^2 / 2 + 2/5 V_s r^2``,
  ``J_xx = V_c (r^2 / 4 + h^2 / 3) + V_s (2/5 r^2 + h^2 + 3/4 h r)``;
* closed triangle mesh: the divergence theorem over the tetrahedra each
  triangle spans with the origin (the second moment of a tetrahedron
  ``(0, a, b, c)`` is ``det(A) / 120 * A S A^T`` with ``A = [a b c]`` and
  ``S = [[2,1,1],[1,2,1],[1,1,2]]``); a mesh that encloses no volume (open,
  flat, inside out) gets its bounding box's properties instead.

:func:`combine` puts shapes together in the body's frame (parallel-axis
theorem) and :func:`principal` diagonalises the result.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .poses import qfrom_matrix, qmatrix

_S = np.array([[2.0, 1.0, 1.0], [1.0, 2.0, 1.0], [1.0, 1.0, 2.0]])


@dataclass(frozen=True)
class UnitProperties:
    """Volume (m^3), centroid (m, shape frame) and inertia about the centroid for density 1 (m^5)."""

    volume: float
    centroid: np.ndarray
    inertia: np.ndarray


def box(half: np.ndarray) -> UnitProperties:
    a, b, c = np.asarray(half, np.float64)
    v = 8.0 * a * b * c
    return UnitProperties(v, np.zeros(3), v / 3.0 * np.diag([b * b + c * c, a * a + c * c, a * a + b * b]))


def sphere(r: float) -> UnitProperties:
    v = 4.0 / 3.0 * np.pi * r**3
    return UnitProperties(v, np.zeros(3), 0.4 * v * r * r * np.eye(3))


def cylinder(r: float, h: float) -> UnitProperties:
    """Along ``z``."""
    v = 2.0 * np.pi * r * r * h
    side = v * (3.0 * r * r + 4.0 * h * h) / 12.0
    return UnitProperties(v, np.zeros(3), np.diag([side, side, 0.5 * v * r * r]))


def capsule(r: float, h: float) -> UnitProperties:
    """Along ``z``; ``h`` is the half height of the cylinder between the caps."""
    vc = 2.0 * np.pi * r * r * h
    vs = 4.0 / 3.0 * np.pi * r**3
    side = vc * (r * r / 4.0 + h * h / 3.0) + vs * (0.4 * r * r + h * h + 0.75 * h * r)
    return UnitProperties(vc + vs, np.zeros(3), np.diag([side, side, 0.5 * vc * r * r + 0.4 * vs * r * r]))


def mesh(vertices: np.ndarray, triangles: np.ndarray) -> UnitProperties:
    """A closed triangle mesh (outward, counter-clockwise faces); its bounding box when it encloses no volume."""
    v = np.asarray(vertices, np.float64)
    if len(triangles):
        a, b, c = (v[np.asarray(triangles)[:, k]] for k in range(3))
        det = np.einsum("ij,ij->i", a, np.cross(b, c))
        volume = det.sum() / 6.0
        lo, hi = v.min(axis=0), v.max(axis=0)
        if volume > 1e-9 * max(np.prod(hi - lo), 1e-300):
            centroid = (det[:, None] * (a + b + c)).sum(axis=0) / (24.0 * volume)
            A = np.stack([a, b, c], axis=-1)  # columns a, b, c
            second = np.einsum("t,tij,jk,tlk->il", det / 120.0, A, _S, A)  # integral of x x^T over the solid
            second -= volume * np.outer(centroid, centroid)
            return UnitProperties(volume, centroid, np.trace(second) * np.eye(3) - second)
    lo, hi = v.min(axis=0), v.max(axis=0)
    props = box(np.maximum((hi - lo) / 2.0, 0.0))
    return UnitProperties(props.volume, (lo + hi) / 2.0, props.inertia)


@dataclass(frozen=True)
class MassPart:
    """One shape's share of a body: mass (kg), centroid (m) and rotation (x, y, z, w) in the body's frame."""

    mass: float
    centroid: np.ndarray
    rotation: np.ndarray
    unit: UnitProperties  # the shape's own properties for density 1


def combine(parts: list[MassPart], mass: float | None = None, com: np.ndarray | None = None) -> tuple[float, np.ndarray, np.ndarray]:
    """``(mass, centre of mass, inertia about it)`` of a body made of ``parts``, in the body's frame.

    ``mass`` (authored) rescales the parts' masses, keeping their ratios; ``com`` (authored)
    replaces the computed centre, the inertia then taken about it.
    """
    masses = np.array([p.mass for p in parts])
    total = float(masses.sum())
    scale = 1.0 if mass is None or total <= 0 else mass / total
    masses = masses * scale
    total = float(masses.sum()) if mass is None else mass
    centroids = np.array([p.centroid for p in parts])
    centre = (masses[:, None] * centroids).sum(axis=0) / total if com is None else np.asarray(com, np.float64)
    inertia = np.zeros((3, 3))
    for m, c, part in zip(masses, centroids, parts):
        if part.unit.volume <= 0:
            continue
        r = qmatrix(part.rotation)
        d = c - centre
        inertia += m / part.unit.volume * (r @ part.unit.inertia @ r.T) + m * (d @ d * np.eye(3) - np.outer(d, d))
    return total, centre, inertia


def principal(inertia: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(principal moments, rotation (x, y, z, w) of the principal axes)`` of a symmetric 3x3 inertia."""
    moments, axes = np.linalg.eigh(0.5 * (inertia + inertia.T))
    if np.linalg.det(axes) < 0:
        axes[:, 2] = -axes[:, 2]
    return np.maximum(moments, 0.0), qfrom_matrix(axes)
