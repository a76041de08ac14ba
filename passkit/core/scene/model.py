"""Render-ready scene data, extracted from a USD stage at one time code.

Conventions (every pass relies on them):

* **World space** is passkit's render space: right-handed, +Y up, metres. The
  stage's ``upAxis`` and ``metersPerUnit`` are folded into each ``world``
  matrix, so a Z-up centimetre stage and a Y-up metre stage render alike.
* **Matrices** are 4x4 ``float64`` numpy arrays in column-vector convention,
  ``p_world = M @ p_local`` (the transpose of USD's row-vector ``Gf.Matrix4d``).
* **View space** is OpenGL's: camera at the origin looking down -Z, +Y up.
  Clip space maps the near plane to z = -1 and the far plane to z = +1.
* **Colours** are linear Rec.709, ``float32``. A light's ``color`` is
  ``color * intensity * 2**exposure``: the colour a white Lambertian surface
  facing the light shows (no 1/pi; the convention of the SH seed post).
* **Textures** are stored bottom row first (row 0 is ``v = 0``), the layout
  OpenGL uploads, so USD ``st`` coordinates sample them without a flip.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import Literal

import numpy as np


@dataclass(frozen=True, eq=False)
class Texture:
    """An image read through OpenImageIO, decoded to linear values."""

    path: str
    pixels: np.ndarray  # (H, W, C) float32, linear, bottom row first, C in 1..4


@dataclass(eq=False)
class Material:
    """A UsdPreviewSurface reduced to the Lambert + Blinn-Phong model.

    ``glossiness`` is the Blinn-Phong exponent ``n`` derived from
    ``roughness`` (see :func:`passkit.core.scene.material.glossiness_from_roughness`).
    """

    path: str
    diffuse_color: np.ndarray  # (3,)
    specular_color: np.ndarray  # (3,)
    emissive_color: np.ndarray  # (3,)
    roughness: float
    glossiness: float
    opacity: float = 1.0
    diffuse_texture: Texture | None = None


@dataclass(eq=False)
class MeshPart:
    """Triangles of one mesh that share a material (the whole mesh or a GeomSubset)."""

    indices: np.ndarray  # (T, 3) uint32 into the mesh's vertex arrays
    material: Material
    subset: str | None = None  # GeomSubset prim path, when the part is one


#: joint influences per GPU vertex (one vec4 of joint indices, one of weights)
MAX_INFLUENCES = 4


@dataclass(eq=False)
class Skin:
    """Linear-blend skinning of one mesh by a UsdSkel Skeleton at the extracted time code.

    ``world = skel_world @ sum_k weights[v, k] * palette[joint_indices[v, k]] @ geom_bind @ p``
    for a vertex ``p`` of :attr:`Mesh.positions`, where ``skel_world`` is the
    owning :class:`Mesh`'s ``world`` (the Skeleton prim's world transform,
    ``upAxis``/``metersPerUnit`` folded in). ``palette`` holds the skeleton's
    skinning transforms (``UsdSkel.SkeletonQuery.ComputeSkinningTransforms``) in
    the *mesh's* joint order: the skeleton's order, or the mesh's ``skel:joints``
    when it authors one (joints the skeleton lacks get identity). Influences are
    per GPU vertex (mapped through ``Mesh.point_indices``; ``constant``
    interpolation expanded), at most :data:`MAX_INFLUENCES` per vertex, padded
    with weight 0; more were cut to the largest by ``UsdSkel.ResizeInfluences``
    (renormalised). See ``docs/skinning.md``.
    """

    skeleton: str  # Skeleton prim path
    joint_indices: np.ndarray  # (V, 4) int32 into ``palette``
    weights: np.ndarray  # (V, 4) float32
    geom_bind: np.ndarray  # (4, 4) float64, column-vector: mesh object space -> skeleton bind space
    palette: np.ndarray  # (J, 4, 4) float64, column-vector skinning transforms, mesh joint order
    joints: tuple[str, ...] = ()  # joint names of ``palette`` (mesh-local order)
    interpolation: str = "vertex"  # "vertex" or "constant" (rigid)
    authored_influences: int = 4  # influences per point as authored (before resizing to 4)

    def matrices(self) -> np.ndarray:
        """(V, 4, 4) blended skinning matrix per vertex, ``geom_bind`` included (the shader's)."""
        per_joint = self.palette @ self.geom_bind
        w = self.weights.astype(np.float64)
        return np.einsum("vk,vkij->vij", w, per_joint[self.joint_indices])

    def skin_points(self, positions: np.ndarray) -> np.ndarray:
        """(V, 3) skeleton-space skinned positions, float64 (numpy twin of ``mesh.vert.glsl``)."""
        m = self.matrices()
        p = np.asarray(positions, np.float64)
        return np.einsum("vij,vj->vi", m[:, :3, :3], p) + m[:, :3, 3]

    def bind_normals(self, normals: np.ndarray) -> np.ndarray:
        """(V, 3) unit normals in skeleton bind space: the inverse-transpose of ``geom_bind``'s 3x3."""
        n = np.asarray(normals, np.float64) @ np.linalg.inv(self.geom_bind[:3, :3])
        return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-20)

    def skin_normals(self, normals: np.ndarray) -> np.ndarray:
        """(V, 3) skeleton-space unit normals: the blended palette 3x3 applied to :meth:`bind_normals`."""
        w = self.weights.astype(np.float64)
        m = np.einsum("vk,vkij->vij", w, self.palette[self.joint_indices][:, :, :3, :3])
        n = np.einsum("vij,vj->vi", m, self.bind_normals(normals))
        return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-20)


@dataclass(eq=False)
class Mesh:
    """A triangulated mesh with per-vertex attributes, ready for one vertex buffer.

    Vertices are split wherever an attribute is face-varying, so ``positions``
    may hold a USD point several times; ``point_indices`` maps each vertex back
    to its USD point (skinning and IK use it).
    """

    path: str
    positions: np.ndarray  # (V, 3) float32, object space (USD units, before ``world``)
    normals: np.ndarray  # (V, 3) float32, object space, unit length
    point_indices: np.ndarray  # (V,) int32
    parts: list[MeshPart]
    world: np.ndarray  # (4, 4) float64 object -> passkit world
    uvs: np.ndarray | None = None  # (V, 2) float32, USD st
    double_sided: bool = False
    casts_shadow: bool = True
    terrain: bool = False
    skin: Skin | None = None  # GPU linear-blend skinning; ``world`` is then the Skeleton's
    shadow_proxy: "Mesh | None" = None  # drawn into shadow maps instead (``passkit:shadowProxy``)

    @property
    def triangle_count(self) -> int:
        return sum(len(p.indices) for p in self.parts)

    @cached_property
    def world_bounds(self) -> np.ndarray:
        """(2, 3) world-space (min, max) of its finite vertices; skinned meshes use their skinned points.

        Computed once: meshes are immutable per extracted frame, and scene bounds,
        frustum culling and shadow-caster culling all ask. Non-finite points (only
        ever in faces the triangulation dropped) are left out.
        """
        p = self.skin.skin_points(self.positions) if self.skin is not None else self.positions.astype(np.float64)
        p = p @ self.world[:3, :3].T + self.world[:3, 3]
        p = p[np.isfinite(p).all(axis=1)]
        return np.stack([p.min(axis=0), p.max(axis=0)])


@dataclass(eq=False)
class Light:
    """A UsdLux light in passkit world space.

    ``direction`` (distant lights) is the unit vector from a surface *toward*
    the light, i.e. the light prim's +Z axis in world space (UsdLux lights
    shine down their local -Z). ``range`` (sphere lights) is in metres: the
    distance where ``saturate(1 - d / range) ** falloff_exponent`` reaches 0.
    """

    path: str
    kind: Literal["distant", "sphere", "dome"]
    color: np.ndarray  # (3,) float32
    direction: np.ndarray | None = None  # (3,) distant
    position: np.ndarray | None = None  # (3,) sphere
    range: float = 0.0
    falloff_exponent: float = 1.0
    casts_shadow: bool = False
    diffuse: float = 1.0  # UsdLux inputs:diffuse, multiplier of the diffuse term
    specular: float = 1.0  # UsdLux inputs:specular, multiplier of the specular term


@dataclass(eq=False)
class Camera:
    """A pinhole camera: view matrix and projection for a given image aspect.

    Apertures and focal length are in the same unit (USD authors them in
    tenths of scene units; only their ratios matter); ``near``/``far`` are
    metres in passkit world space.
    """

    path: str | None  # None for the default camera framing the bounds
    view: np.ndarray  # (4, 4) world -> view
    focal_length: float
    horizontal_aperture: float
    vertical_aperture: float
    near: float
    far: float
    horizontal_aperture_offset: float = 0.0
    vertical_aperture_offset: float = 0.0

    def projection(self, aspect: float) -> np.ndarray:
        """OpenGL projection for an image of ``width / height == aspect``.

        The aperture is conformed to the image by expanding it (UsdRender's
        default ``aspectRatioConformPolicy``, ``expandAperture``).
        """
        h, v = self.horizontal_aperture, self.vertical_aperture
        if h / v < aspect:
            h = v * aspect
        else:
            v = h / aspect
        n, f = self.near, self.far
        right = 0.5 * h / self.focal_length * n
        top = 0.5 * v / self.focal_length * n
        ox = self.horizontal_aperture_offset / self.focal_length * n
        oy = self.vertical_aperture_offset / self.focal_length * n
        return frustum_matrix(-right + ox, right + ox, -top + oy, top + oy, n, f)

    @property
    def world_position(self) -> np.ndarray:
        return np.linalg.inv(self.view)[:3, 3]


def frustum_matrix(left: float, right: float, bottom: float, top: float, near: float, far: float) -> np.ndarray:
    """The ``glFrustum`` matrix (column-vector convention)."""
    m = np.zeros((4, 4))
    m[0, 0] = 2 * near / (right - left)
    m[1, 1] = 2 * near / (top - bottom)
    m[0, 2] = (right + left) / (right - left)
    m[1, 2] = (top + bottom) / (top - bottom)
    m[2, 2] = -(far + near) / (far - near)
    m[2, 3] = -2 * far * near / (far - near)
    m[3, 2] = -1.0
    return m


@dataclass(eq=False)
class Scene:
    """Everything a pipeline draws for one frame."""

    source: str  # the stage's root layer path
    time: float  # the time code extracted (``nan`` for the default time)
    meshes: list[Mesh]
    lights: list[Light]
    camera: Camera
    ambient: np.ndarray = field(default_factory=lambda: np.zeros(3, np.float32))  # DomeLight constant
    bounds: np.ndarray = field(default_factory=lambda: np.zeros((2, 3)))  # world (min, max)
    # (9, 3) radiance SH coefficients, passkit world space (passkit.core.sh conventions), from
    # ``passkit:sh:ambient``; when set, shaders use it for the ambient instead of ``ambient``
    sh: np.ndarray | None = None
    # > 0: the Blinn-Phong exponent every material uses (``passkit:glossinessOverride``)
    glossiness_override: float | None = None

    @property
    def triangle_count(self) -> int:
        return sum(m.triangle_count for m in self.meshes)
