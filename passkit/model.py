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
  facing the light shows (no 1/pi; the convention of
  "Extracting dominant light from Spherical Harmonics").
* **Textures** are stored bottom row first (row 0 is ``v = 0``), the layout
  OpenGL uploads, so USD ``st`` coordinates sample them without a flip.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import Literal, NamedTuple

import numpy as np

__all__ = [
    "BASIS_HELPER_SWAP", "MAX_INFLUENCES", "TEXTURE_INPUTS", "WRAP_MODES", "Camera", "CameraMatrices", "Light", "Material",
    "Mesh", "MeshPart", "Scene", "Skin", "Texture", "TextureInput", "basis_from_direction", "frustum_matrix", "gl_matrix",
    "ortho_matrix"
]


@dataclass(frozen=True, eq=False)
class Texture:
    """An image read through OpenImageIO, decoded to linear values.

    ``scale``/``bias`` of the UsdUVTexture that reads it are already applied, so
    ``pixels`` hold exactly what the node outputs; one :class:`Texture` is shared by
    every input that reads the same file with the same decode, scale and bias.
    """

    path: str
    pixels: np.ndarray  # (H, W, C) float32, linear, bottom row first, C in 1..4


#: UsdPreviewSurface inputs a texture may drive, in the order their textures are dropped when a
#: profile's ``max_texture_units`` cannot hold them all (least visible first).
TEXTURE_INPUTS = ("occlusion", "specularColor", "metallic", "roughness", "emissiveColor", "normal", "opacity", "diffuseColor")
#: UsdUVTexture ``wrapS``/``wrapT`` modes passkit draws (``useMetadata`` is resolved to one of these)
WRAP_MODES = ("repeat", "clamp", "mirror", "black")


@dataclass(frozen=True, eq=False)
class TextureInput:
    """One UsdPreviewSurface input read from a ``UsdUVTexture``.

    ``channels`` are the texture channels the input takes, as a GLSL swizzle of
    the texture's stored channels (``"rgb"``, ``"rrr"`` for a one-channel image
    read as a colour, ``"a"``, ...). ``st`` is the ``UsdTransform2d`` applied to
    the texture coordinates, as the 2x3 affine ``st' = st @ A[:, :2].T + A[:, 2]``
    (``in * scale * rotate + translation``), or ``None`` for none.
    """

    texture: Texture
    channels: str
    wrap: tuple[str, str] = ("black", "black")  # (wrapS, wrapT), from WRAP_MODES
    st: np.ndarray | None = None  # (2, 3) float32 affine of the texture coordinates
    st_primvar: str | None = None  # the UsdPrimvarReader_float2's varname (None: the mesh's st)

    def key(self) -> tuple:
        """What makes two inputs share one texture unit: the same image, wrap and coordinates."""
        st = None if self.st is None else tuple(np.round(self.st, 6).ravel())
        return (id(self.texture), self.wrap, st)


@dataclass(eq=False)
class Material:
    """A UsdPreviewSurface's inputs, and what Storm derives from them.

    ``diffuse_color``, ``specular_color`` and ``f90`` are the *derived* diffuse
    albedo and specular colours at normal (F0) and grazing (F90) incidence of the
    constant inputs, as Storm's previewSurface derives them (metallic workflow,
    with ``R = (1 - ior) / (1 + ior)`` and ``spec = lerp(1, base, metallic)``:
    ``F0 = lerp(R^2 spec, spec, metallic)``, ``F90 = spec``, ``diffuse = base * (1 - metallic)``;
    specular workflow: ``F0 = specularColor``, ``F90 = 1``, ``diffuse = base``);
    ``base_color``, ``metallic`` and ``use_specular_workflow`` keep the authored
    values the shader needs when a texture or a primvar varies them per pixel.
    ``glossiness`` is the Blinn-Phong exponent ``n`` derived from ``roughness``
    (see :func:`passkit.surface_model.glossiness_from_roughness`).

    ``textures`` maps an input name of :data:`TEXTURE_INPUTS` to its texture;
    ``primvars`` maps ``diffuseColor`` / ``opacity`` to the primvar a
    ``UsdPrimvarReader`` (or the display-colour fallback) reads for it, drawn per
    vertex from :attr:`Mesh.colors`. ``st_primvar`` names the texture coordinates.
    ``opacity_threshold > 0`` makes the material *masked* (cut out below the
    threshold); ``opacity < 1`` (or an opacity texture or primvar) without a
    threshold makes it *blended* (:attr:`blended`).
    """

    path: str
    diffuse_color: np.ndarray  # (3,)
    specular_color: np.ndarray  # (3,)
    emissive_color: np.ndarray  # (3,)
    roughness: float
    glossiness: float
    opacity: float = 1.0
    base_color: np.ndarray | None = None  # (3,) authored diffuseColor (None: equals diffuse_color)
    metallic: float = 0.0
    use_specular_workflow: bool = False
    opacity_threshold: float = 0.0
    occlusion: float = 1.0
    f90: np.ndarray | None = None  # (3,) specular colour at grazing incidence (None: 1, the specular workflow's)
    ior: float = 1.5
    clearcoat: float = 0.0
    clearcoat_roughness: float = 0.01
    textures: dict[str, TextureInput] = field(default_factory=dict)
    primvars: dict[str, str] = field(default_factory=dict)
    st_primvar: str = "st"
    #: ``"preview"``: a UsdPreviewSurface (or what maps onto one); ``"simple"``: Storm's fallback
    #: surface for geometry without a material (Lambert + Blinn-Phong of ``glossiness``, its simple lighting).
    model: Literal["preview", "simple"] = "preview"

    @cached_property
    def masked(self) -> bool:
        return self.opacity_threshold > 0.0

    @cached_property
    def blended(self) -> bool:
        """Drawn by the transparent pass: opacity below 1 somewhere, and no threshold (asked per part per draw: cached)."""
        if self.masked:
            return False
        return self.opacity < 1.0 or "opacity" in self.textures or "opacity" in self.primvars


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
    uvs: np.ndarray | None = None  # (V, 2) float32, the texture coordinates (``Material.st_primvar``)
    double_sided: bool = False
    casts_shadow: bool = True
    terrain: bool = False
    skin: Skin | None = None  # GPU linear-blend skinning; ``world`` is then the Skeleton's
    shadow_proxy: "Mesh | None" = None  # drawn into shadow maps instead (``passkit:shadowProxy``)
    # (V, 4) float32 per-vertex diffuseColor (rgb) and opacity (a) from primvars (``Material.primvars``)
    colors: np.ndarray | None = None
    # (V, 4) float32 object-space unit tangents (xyz) and bitangent sign (w), for normal maps
    tangents: np.ndarray | None = None
    # (N, 4, 4) float64: drawn once per matrix (PointInstancer or native instances of one prototype);
    # each replaces ``world`` (which is then the identity)
    instances: np.ndarray | None = None
    # may change from frame to frame (set by the scene sync): left out of merged caster batches
    animated: bool = False

    @property
    def triangle_count(self) -> int:
        return sum(len(p.indices) for p in self.parts) * self.instance_count

    @property
    def instance_count(self) -> int:
        return 1 if self.instances is None else len(self.instances)

    @property
    def worlds(self) -> np.ndarray:
        """(N, 4, 4) object -> world matrix of every drawn copy (one row without instances)."""
        return self.world[None] if self.instances is None else self.instances

    @cached_property
    def local_bounds(self) -> np.ndarray:
        """(2, 3) (min, max) of the vertices in the space ``world`` maps from (skinned: skinned points)."""
        p = self.skin.skin_points(self.positions) if self.skin is not None else self.positions.astype(np.float64)
        p = p[np.isfinite(p).all(axis=1)]
        if not len(p):
            return np.zeros((2, 3))
        return np.stack([p.min(axis=0), p.max(axis=0)])

    @cached_property
    def instance_bounds(self) -> np.ndarray:
        """(N, 2, 3) world-space (min, max) of each drawn copy: the local box through each matrix."""
        lo, hi = self.local_bounds
        pick = np.array([[i >> 2 & 1, i >> 1 & 1, i & 1] for i in range(8)], bool)
        corners = np.where(pick, hi, lo)  # (8, 3)
        m = self.worlds
        world = np.einsum("nij,kj->nki", m[:, :3, :3], corners) + m[:, None, :3, 3]
        return np.stack([world.min(axis=1), world.max(axis=1)], axis=1)

    @cached_property
    def world_bounds(self) -> np.ndarray:
        """(2, 3) world-space (min, max) of its finite vertices; skinned meshes use their skinned points.

        Computed once: meshes are immutable per extracted frame, and scene bounds,
        frustum culling and shadow-caster culling all ask. Instanced meshes take
        the union of their copies' boxes. Non-finite points (only ever in faces the
        triangulation dropped) are left out.
        """
        if self.instances is not None:
            boxes = self.instance_bounds
            return np.stack([boxes[:, 0].min(axis=0), boxes[:, 1].max(axis=0)])
        p = self.skin.skin_points(self.positions) if self.skin is not None else self.positions.astype(np.float64)
        p = p @ self.world[:3, :3].T + self.world[:3, 3]
        p = p[np.isfinite(p).all(axis=1)]
        if not len(p):
            return np.zeros((2, 3))
        return np.stack([p.min(axis=0), p.max(axis=0)])


@dataclass(eq=False)
class Light:
    """A UsdLux light in passkit world space.

    ``kind`` is ``"distant"``, ``"point"`` (every light at a position:
    SphereLight, RectLight, DiskLight, CylinderLight) or ``"dome"``.

    ``direction`` (distant lights) is the unit vector from a surface *toward*
    the light, i.e. the light prim's +Z axis in world space (UsdLux lights
    shine down their local -Z). ``range`` (point lights) is in metres: the
    distance where the falloff reaches 0. ``falloff`` (point lights):
    ``"linear"``, ``saturate(1 - d / range) ** falloff_exponent`` (a light that
    authors ``passkit:range`` or ``passkit:falloffExponent``), or
    ``"inverse-square"``, Storm's ``1 / d^2`` (``d`` in metres; ``color`` is then
    the intensity at 1 m) cut to 0 at ``range`` (``docs/attributes.md`` 2.5).

    A point light's emission may depend on direction (``shaped``): ``frame``
    holds the light's local X, Y, Z axes in world space as columns (unit,
    orthogonal); ``lobe`` is the emitter's own lobe (``"cosine"``: one-sided
    ``max(cos, 0)`` to the local -Z axis, rect and disk lights; ``"sine"``: sine
    of the angle to the local X axis, cylinder lights); ``cone_angle``
    (radians, ``None``: no cone), ``cone_softness`` and ``focus`` are
    UsdLux.ShapingAPI's. The factor is :func:`passkit.lighting.emission_shape`.
    """

    path: str
    kind: Literal["distant", "point", "dome"]
    color: np.ndarray  # (3,) float32
    direction: np.ndarray | None = None  # (3,) distant
    position: np.ndarray | None = None  # (3,) point
    range: float = 0.0
    falloff_exponent: float = 1.0
    falloff: Literal["linear", "inverse-square"] = "linear"
    casts_shadow: bool = False
    diffuse: float = 1.0  # UsdLux inputs:diffuse, multiplier of the diffuse term
    specular: float = 1.0  # UsdLux inputs:specular, multiplier of the specular term
    frame: np.ndarray = field(default_factory=lambda: np.eye(3))  # (3, 3) point: local axes (columns) in world space
    lobe: Literal["none", "cosine", "sine"] = "none"
    cone_angle: float | None = None  # radians, in [0, pi]
    cone_softness: float = 0.0  # in [0, 1]
    focus: float = 0.0  # >= 0
    texture: str | None = None  # dome: the resolved inputs:texture:file (lat-long); ``frame`` is then the dome's (passkit.dome)

    @property
    def shaped(self) -> bool:
        """Whether the emission depends on direction (the pipelines' shaped-light programs)."""
        return self.kind == "point" and (self.lobe != "none" or self.cone_angle is not None or self.focus > 0.0)


@dataclass(eq=False)
class Camera:
    """A ``UsdGeom.Camera`` (or the default framing camera): view matrix and projection.

    Apertures, aperture offsets and the focal length are as USD authors them, in
    tenths of a scene unit (millimetres on a centimetre stage). A perspective
    camera only uses their ratios; an orthographic one sees a window of
    ``aperture * aperture_unit`` metres (``aperture_unit = 0.1 * metersPerUnit``,
    ``Gf.Camera``'s ``APERTURE_UNIT`` in passkit's metres) and ignores the
    focal length. ``near``/``far`` are metres in passkit world space.
    ``exposure_scale`` is ``UsdGeom.Camera.ComputeLinearExposureScale``: the
    multiplier of the radiance the post passes grade (with ``2^post.exposure``).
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
    orthographic: bool = False
    aperture_unit: float = 0.001  # metres per aperture unit: 0.1 * metersPerUnit
    exposure_scale: float = 1.0

    def window(self, aspect: float) -> tuple[float, float, float, float]:
        """(left, right, bottom, top) of the image window for ``width / height == aspect``.

        In aperture units, offsets applied, conformed to the image by expanding the
        aperture about its centre (UsdRender's default ``aspectRatioConformPolicy``,
        ``expandAperture``; the offsets are kept, as ``CameraUtilConformWindow`` does).
        """
        h, v = self.horizontal_aperture, self.vertical_aperture
        if h / v < aspect:
            h = v * aspect
        else:
            v = h / aspect
        ox, oy = self.horizontal_aperture_offset, self.vertical_aperture_offset
        return -h / 2 + ox, h / 2 + ox, -v / 2 + oy, v / 2 + oy

    def projection(self, aspect: float) -> np.ndarray:
        """OpenGL projection for an image of ``width / height == aspect`` (the window of :meth:`window`).

        Perspective: the window over the focal length is the tangent window at
        distance 1, scaled to the near plane (``glFrustum``). Orthographic: the
        window in metres (``glOrtho``). ``Gf.Camera.frustum.ComputeProjectionMatrix()``
        gives the same matrix, in scene units and row-vector form.
        """
        left, right, bottom, top = self.window(aspect)
        if self.orthographic:
            s = self.aperture_unit
            return ortho_matrix(left * s, right * s, bottom * s, top * s, self.near, self.far)
        s = self.near / self.focal_length
        return frustum_matrix(left * s, right * s, bottom * s, top * s, self.near, self.far)

    @property
    def world_position(self) -> np.ndarray:
        """The camera's origin in world space (the centre of projection of a perspective camera)."""
        return np.linalg.inv(self.view)[:3, 3]

    @property
    def eye(self) -> np.ndarray:
        """(4,) the centre of projection in homogeneous world coordinates.

        ``(position, 1)`` for a perspective camera; ``(backward axis, 0)``, the point at
        infinity behind the image, for an orthographic one. The unit vector from a
        surface point ``p`` toward the eye is ``normalize(eye.xyz - p * eye.w)``
        (:func:`passkit.lighting.toward_eye`).
        """
        world = np.linalg.inv(self.view)
        return np.r_[world[:3, 2], 0.0] if self.orthographic else np.r_[world[:3, 3], 1.0]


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


def gl_matrix(m: np.ndarray) -> bytes:
    """A column-vector numpy matrix as the column-major float32 bytes GL uniforms expect."""
    return np.ascontiguousarray(np.asarray(m, dtype=np.float32).T).tobytes()


def ortho_matrix(left: float, right: float, bottom: float, top: float, near: float, far: float) -> np.ndarray:
    """The ``glOrtho`` matrix (column-vector convention)."""
    m = np.eye(4)
    m[0, 0] = 2.0 / (right - left)
    m[1, 1] = 2.0 / (top - bottom)
    m[2, 2] = -2.0 / (far - near)
    m[0, 3] = -(right + left) / (right - left)
    m[1, 3] = -(top + bottom) / (top - bottom)
    m[2, 3] = -(far + near) / (far - near)
    return m


#: :func:`basis_from_direction` swaps its helper axis from +Y to +X when the direction's |y| reaches this
BASIS_HELPER_SWAP = 0.99


def basis_from_direction(direction) -> np.ndarray:
    """A right-handed orthonormal frame around a direction: (3, 3) rows x, y, z, z the unit ``direction``.

    As a matrix it rotates world vectors into the frame (its transpose's columns are the frame's
    axes). ``x = normalize(helper x z)`` with helper +Y, or +X once ``|z.y| >= 0.99``
    (:data:`BASIS_HELPER_SWAP`); ``y = z x x``. Why 0.99: the helper only has to be far enough from
    ``z`` for the cross product to keep its precision, and at 0.99 ``|helper x z| >= sin(8.1 deg) =
    0.14`` costs under 3 of float64's 52 bits; a swap as late as that keeps the frame continuous
    over all but the 8 degrees around the poles, and it is the frame the shadow cascades have
    always been fitted in (``csm``), so their texel grid, and every shadow rendered with it, stays
    as it is. The frame of a direction within those 8 degrees differs from one using a lower
    threshold (0.9) by a rotation about ``z`` only; ``z`` is the same.
    """
    z = np.asarray(direction, dtype=np.float64)
    z = z / np.linalg.norm(z)
    helper = np.array([0.0, 1.0, 0.0]) if abs(z[1]) < BASIS_HELPER_SWAP else np.array([1.0, 0.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return np.stack([x, y, z])


class CameraMatrices(NamedTuple):
    """The frame camera's matrices as a pass draws with them (``ctx.camera()``): column-vector (4, 4),
    ``view`` world -> view, ``projection`` view -> clip for the back buffer's aspect."""

    view: np.ndarray
    projection: np.ndarray

    @property
    def view_projection(self) -> np.ndarray:
        """World -> clip: ``projection @ view``."""
        return self.projection @ self.view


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
    # (9, 3) radiance SH coefficients, passkit world space (passkit.sh conventions), from
    # ``passkit:sh:ambient``; when set, shaders use it for the ambient instead of ``ambient``
    sh: np.ndarray | None = None
    # > 0: the Blinn-Phong exponent every material uses (``passkit:glossinessOverride``)
    glossiness_override: float | None = None

    @property
    def triangle_count(self) -> int:
        return sum(m.triangle_count for m in self.meshes)
