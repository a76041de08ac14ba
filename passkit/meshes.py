"""The triangles of a ``UsdGeom.Mesh``, for plugins that need its surface (collision shapes, queries).

:func:`mesh_triangles` triangulates with the same code the renderer draws
with (every face of any size, holes, ``leftHanded`` orientation), so a
collider is the surface the user sees. Object space, the stage's units.
"""

from __future__ import annotations

import numpy as np

__all__ = ["mesh_triangles"]


def mesh_triangles(mesh, time) -> tuple[np.ndarray, np.ndarray]:
    """``(points float64[V, 3], triangles int64[T, 3])`` of ``mesh`` (a ``UsdGeom.Mesh``) at ``time``.

    ``points`` are the corners the triangles index, in the mesh's object space
    and the stage's units; faces with out-of-range indices are left out (the
    renderer warns about them when it draws). Raises
    :class:`passkit.errors.PasskitError` naming the prim when the topology
    does not match the points.
    """
    from passkit.core.scene.mesh import mesh_geometry  # the renderer's triangulation, loaded on first use

    geo = mesh_geometry(mesh, time)
    return geo.positions.astype(np.float64), geo.triangles.astype(np.int64)
