"""Light volumes: a low-poly convex sphere that encloses the unit sphere, and the flat polygon
drawn around a volume's silhouette instead (``lpp.stencil = silhouette``)."""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from passkit.model import basis_from_direction


#: circumradius of the subdivision-1 volume with inradius 1 (its vertices lie this far out)
VOLUME_CIRCUMRADIUS = 1.0705


@lru_cache(maxsize=None)
def light_volume(subdivisions: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """(positions (V, 3), triangles (T, 3)) of an icosphere scaled so its *inradius* is 1.

    Scaled by a light's radius it contains the whole sphere of that radius
    (its faces are tangent to or outside it), so no lit pixel is missed.
    Triangles wind counter-clockwise seen from outside (GL front faces).
    Subdivision 1: 42 vertices, 80 triangles.
    """
    t = (1.0 + 5.0**0.5) / 2.0
    verts = [(-1, t, 0), (1, t, 0), (-1, -t, 0), (1, -t, 0), (0, -1, t), (0, 1, t), (0, -1, -t), (0, 1, -t), (t, 0, -1), (t, 0, 1), (-t, 0, -1), (-t, 0, 1)]
    faces = [
        (0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9), (5, 11, 4), (11, 10, 2), (10, 7, 6), (7, 1, 8),
        (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8), (3, 8, 9), (4, 9, 5), (2, 4, 11), (6, 2, 10), (8, 6, 7), (9, 8, 1),
    ]
    points = [np.array(v, float) / np.linalg.norm(v) for v in verts]
    for _ in range(subdivisions):
        cache: dict[tuple[int, int], int] = {}

        def midpoint(a: int, b: int) -> int:
            key = (min(a, b), max(a, b))
            if key not in cache:
                m = points[a] + points[b]
                points.append(m / np.linalg.norm(m))
                cache[key] = len(points) - 1
            return cache[key]

        new_faces = []
        for a, b, c in faces:
            ab, bc, ca = midpoint(a, b), midpoint(b, c), midpoint(c, a)
            new_faces += [(a, ab, ca), (b, bc, ab), (c, ca, bc), (ab, bc, ca)]
        faces = new_faces
    pos = np.array(points)
    tri = np.array(faces, dtype=np.uint32)
    normals = np.cross(pos[tri[:, 1]] - pos[tri[:, 0]], pos[tri[:, 2]] - pos[tri[:, 0]])
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    inradius = float(np.min(np.sum(normals * pos[tri[:, 0]], axis=1)))
    return (pos / inradius).astype(np.float32), tri


#: sides of the silhouette polygon: its area is 1.055 times the circle's, in 6 triangles
SILHOUETTE_SIDES = 8


@lru_cache(maxsize=None)
def silhouette_polygon(sides: int = SILHOUETTE_SIDES) -> tuple[np.ndarray, np.ndarray]:
    """(corners (sides, 3) with z = 0, triangles (sides - 2, 3)) of a regular polygon of *inradius* 1 in xy.

    ``light_volume.vert.glsl`` (``SILHOUETTE 1``) places it around a volume's silhouette
    (:func:`silhouette_clip`); a fan from corner 0, so each covered pixel is drawn once.
    """
    angles = 2.0 * np.pi * np.arange(sides) / sides
    corners = np.stack([np.cos(angles), np.sin(angles), np.zeros(sides)], axis=1) / np.cos(np.pi / sides)
    fan = np.array([(0, i, i + 1) for i in range(1, sides - 1)], dtype=np.uint32)
    return corners.astype(np.float32), fan


def silhouette_clip(centre: np.ndarray, radius: float, proj: np.ndarray, corners: np.ndarray) -> np.ndarray:
    """Clip coordinates (N, 4) of the silhouette polygon's ``corners`` (N, 2 or 3; unit inradius) for a
    sphere of view-space ``centre`` and ``radius`` (metres) under the GL projection ``proj``
    (numpy twin of ``silhouette_vertex`` in ``light_volume.vert.glsl``).

    The polygon lies in the plane through the centre perpendicular to the axis from the eye
    (-Z for an orthographic ``proj``), circumscribing the circle where the sphere's tangent cone
    from the eye meets that plane; every corner's window depth is that of the view depth
    ``centre.z - radius``, the sphere's farthest. Valid for spheres whose every point is farther
    than ``radius`` from the eye.
    """
    c = np.asarray(centre, np.float64)
    proj = np.asarray(proj, np.float64)
    ortho = proj[3, 3] > 0.5
    d = float(np.linalg.norm(c))
    axis = np.array([0.0, 0.0, -1.0]) if ortho else c / d
    rho = radius if ortho else radius * d / np.sqrt(max(d * d - radius * radius, 1e-12))
    x, y, _ = basis_from_direction(axis)
    u, v = -x, -y  # the shader's frame: basis_from_direction's turned half a turn about the axis
    xy = np.asarray(corners, np.float64)[:, :2]
    points = c + rho * (xy[:, :1] * u + xy[:, 1:2] * v)
    clip = np.concatenate([points, np.ones((len(points), 1))], axis=1) @ proj.T
    z_far = c[2] - radius
    clip[:, 2] = (proj[2, 2] * z_far + proj[2, 3]) / (proj[3, 2] * z_far + proj[3, 3]) * clip[:, 3]
    return clip
