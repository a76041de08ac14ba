"""``extract_scene``: a ``Usd.Stage`` at one time code -> a render-ready :class:`Scene`.

Traversal rules (also in ``docs/attributes.md``):

* Every active, defined, non-abstract prim is visited, instance proxies
  included (``Usd.TraverseInstanceProxies``); ``Material`` subtrees are not
  entered. Subtrees whose ``visibility`` is ``invisible`` at the time code are
  skipped. Gprims and lights whose computed ``purpose`` is ``proxy`` or
  ``guide`` are skipped (``default`` and ``render`` are drawn).
* Every drawn prim becomes a :class:`Mesh` through one table from schema
  class to tessellator (:func:`_geometry_table`): ``UsdGeom.Mesh`` (subdivision meshes
  as their control cage, with one warning), and the gprims of
  :mod:`passkit.core.scene.gprims`: Cube, Sphere, Cylinder, Cylinder_1, Cone,
  Capsule, Capsule_1, Plane, BasisCurves (tubes) and Points (spheres). A
  gprim with bad input warns once naming it and is not drawn. Other gprims
  (NurbsPatch, NurbsCurves, HermiteCurves, TetMesh, ...), ``PointInstancer``
  and ``Volume`` warn once per type and are skipped.
* ``materialBind`` GeomSubsets apply to Meshes only.
* World matrices (``UsdGeom.XformCache`` at the time) are followed by
  :func:`passkit.stage.stage_up_axis_matrix`.
* Skinned meshes (UsdSkel) carry a :class:`Skin` (joint palette at the time
  code, influences per vertex, ``geomBindTransform``) and are skinned on the GPU;
  their ``world`` is the Skeleton prim's (:mod:`passkit.core.scene.skinning`,
  ``docs/skinning.md``). Their points stay as authored.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field, replace

import numpy as np
from pxr import Usd, UsdGeom, UsdLux, UsdShade, UsdSkel

from passkit.schema import values
from passkit.stage import stage_meters_per_unit, stage_up_axis_matrix
from passkit.errors import PasskitError

from .camera import authored_camera, default_camera
from .default_light import apply_default_light
from .lights import extract_light
from .gprims import Tessellator, tessellator_for, tessellators
from .instancing import instance_transforms
from .material import MaterialReader
from passkit.meshes import Triangles, material_subsets, mesh_geometry, vertex_tangents
from passkit.model import Light, Material, Mesh, MeshPart, Scene
from .skinning import SkinningReader
from .transforms import normal_matrix
from passkit.textures import TextureCache

log = logging.getLogger("passkit")

_SKIP_PURPOSES = (UsdGeom.Tokens.proxy, UsdGeom.Tokens.guide)


class Warnings:
    """One warning per key for one extraction."""

    def __init__(self):
        self.seen: set = set()

    def __call__(self, key, msg, *args):
        if key in self.seen:
            return
        self.seen.add(key)
        log.warning(msg, *args)


def _gf_to_np(m) -> np.ndarray:
    return np.array(m, np.float64).T


@dataclass(eq=False)
class Source:
    """Where a :class:`Mesh` of the extraction came from (what :mod:`passkit.core.scene.sync` updates).

    ``kind``: ``"mesh"`` (a gprim drawn once), ``"native"`` (the gprims of native
    instances of one prototype, ``members`` their instance-proxy prims) or
    ``"proto"`` (a PointInstancer prototype's gprim, ``instancer`` the instancer).
    """

    prim: Usd.Prim
    tessellate: Tessellator
    kind: str = "mesh"
    members: list[Usd.Prim] = field(default_factory=list)
    instancer: Usd.Prim | None = None


class GeometryMemo:
    """Tessellated geometry and part triangles per prim, kept across extractions of one stage.

    The sync drops a prim's entry when its geometry may have changed; an entry
    is only reused for the same texture coordinates, primvars and GeomSubsets.
    """

    def __init__(self):
        self._entries: dict[str, tuple[tuple, Triangles, list]] = {}

    def get(self, path: str, key: tuple) -> tuple[Triangles, list] | None:
        found = self._entries.get(path)
        return (found[1], found[2]) if found is not None and found[0] == key else None

    def put(self, path: str, key: tuple, geo: Triangles, parts: list) -> None:
        self._entries[path] = (key, geo, parts)

    def drop(self, path: str) -> None:
        self._entries.pop(path, None)

    def drop_under(self, roots) -> None:
        """Drop every entry of a prim at or below one of ``roots`` (``Sdf.Path``)."""
        if not roots:
            return
        prefixes = [str(r).rstrip("/") for r in roots]
        for path in [p for p in self._entries if any(r == "" or p == r or p.startswith(r + "/") for r in prefixes)]:
            del self._entries[path]


def _geometry_table(density: str) -> dict[type, Tessellator]:
    """Schema class -> tessellator at the ``scene.tessellation`` density (``UsdGeom.Mesh`` first)."""
    return {UsdGeom.Mesh: _mesh_geometry, **tessellators(density)}


class Extractor:
    def __init__(self, stage: Usd.Stage, time, textures: TextureCache | None = None, warn=None, memo: GeometryMemo | None = None, tessellation: str = "fine"):
        self.stage = stage
        self.geometry_table = _geometry_table(tessellation)
        self.warn = warn or Warnings()
        self.memo = memo
        self.materials = MaterialReader(time, self.warn, textures)
        self.to_world = stage_up_axis_matrix(stage)
        self.mpu = stage_meters_per_unit(stage)
        self.meshes: list[Mesh] = []
        self.sources: list[Source] = []  # one per mesh, in the same order
        self.lights: list[Light] = []
        self.light_prims: list[Usd.Prim] = []  # one per light, in the same order
        self.environment: list[Usd.Prim] = []  # Scopes/Xforms with passkit:sh:ambient or passkit:glossinessOverride
        self.hidden: list[Usd.Prim] = []  # the roots of the subtrees skipped as invisible
        self.tessellated = 0  # meshes tessellated (not taken from the memo)
        self.sh: np.ndarray | None = None  # summed ``passkit:sh:ambient`` (9, 3)
        self.glossiness_override: float | None = None
        self._deferred: list = []  # dome-texture warnings, emitted only without an SH environment
        self._geometry_cache: dict[str, Triangles] = {}
        self._native: dict[tuple, list[tuple[Mesh, Usd.Prim]]] = {}  # native-instance gprims by prototype prim and materials
        self.skinning = SkinningReader(time, self.world, self.warn)
        self.set_time(time)

    def set_time(self, time) -> None:
        """Read at ``time`` from now on (the sync moves one extractor through a sequence)."""
        self.time = time
        self.xforms = UsdGeom.XformCache(time)
        self.materials.time = time
        self.skinning.set_time(time)

    def world(self, prim: Usd.Prim) -> np.ndarray:
        return self.to_world @ _gf_to_np(self.xforms.GetLocalToWorldTransform(prim))

    # -- traversal ---------------------------------------------------------

    def run(self) -> None:
        it = iter(Usd.PrimRange(self.stage.GetPseudoRoot(), Usd.TraverseInstanceProxies(Usd.PrimDefaultPredicate)))
        t = self.time
        for prim in it:
            if prim.IsPseudoRoot():
                continue
            if prim.IsA(UsdShade.Material) or prim.IsA(UsdShade.Shader):
                it.PruneChildren()
                continue
            if prim.IsA(UsdSkel.Root):
                self.skinning.add_root(prim)
            if not prim.IsA(UsdGeom.Imageable):
                continue
            img = UsdGeom.Imageable(prim)
            if img.GetVisibilityAttr().Get(t) == UsdGeom.Tokens.invisible:
                self.hidden.append(prim)
                it.PruneChildren()
                continue
            if prim.IsA(UsdGeom.Gprim) or prim.HasAPI(UsdLux.LightAPI):
                if img.ComputePurpose() in _SKIP_PURPOSES:
                    continue
            if prim.IsA(UsdGeom.Gprim) and prim.HasAPI(UsdLux.LightAPI):
                self.warn(("light", str(prim.GetPath())), "%s: lights on geometry (MeshLightAPI) are not supported; drawn as geometry only", prim.GetPath())
            tessellate = tessellator_for(prim, self.geometry_table)
            if tessellate is not None:
                self.add_mesh(prim, tessellate)
            elif prim.IsA(UsdGeom.PointInstancer):
                self.add_instancer(prim, self.world(prim)[None])
                it.PruneChildren()  # prototypes beneath it are drawn only as its instances
            elif prim.HasAPI(UsdLux.LightAPI):
                light = extract_light(prim, self.world(prim), self.mpu, t, self.light_warn)
                if light is not None:
                    self.lights.append(light)
                    self.light_prims.append(prim)
            elif prim.IsA(UsdGeom.Scope) or prim.IsA(UsdGeom.Xform):
                self.read_environment(prim)
            elif prim.IsA(UsdGeom.Gprim) or prim.IsA(UsdGeom.Boundable) and not _silently_skipped(prim):
                type_name = str(prim.GetTypeName()) or "typeless prim"
                self.warn(("type", type_name), "%s: prim type %s is not supported; skipping prims of this type", prim.GetPath(), type_name)
        self.group_native_instances()

    # -- instancing (docs/attributes.md 2.3b) ----------------------------------

    def add_instancer(self, prim: Usd.Prim, outers: np.ndarray) -> None:
        """A PointInstancer's prototypes, each gprim one :class:`Mesh` drawn once per instance.

        ``outers`` (K, 4, 4) map the instancer's local space to world: one matrix at the
        top level, one per enclosing instance for an instancer inside a prototype.
        """
        found = instance_transforms(UsdGeom.PointInstancer(prim), self.time, self.warn)
        if found is None:
            return
        roots, indices, matrices = found
        for j, root in enumerate(roots):
            picked = matrices[indices == j]
            if root is not None and len(picked):
                self.add_prototype(root, (outers[:, None] @ picked[None]).reshape(-1, 4, 4), prim)

    def add_prototype(self, root: Usd.Prim, placed: np.ndarray, instancer: Usd.Prim) -> None:
        """The gprims (and nested instancers) under a prototype root, ``placed`` (M, 4, 4) root-local -> world."""
        it = iter(Usd.PrimRange(root, Usd.TraverseInstanceProxies(Usd.PrimDefaultPredicate)))
        for prim in it:
            if prim.IsA(UsdShade.Material) or not prim.IsA(UsdGeom.Imageable):
                if prim.IsA(UsdShade.Material):
                    it.PruneChildren()
                continue
            img = UsdGeom.Imageable(prim)
            if img.GetVisibilityAttr().Get(self.time) == UsdGeom.Tokens.invisible:
                it.PruneChildren()
                continue
            local = np.eye(4) if prim == root else _gf_to_np(self.xforms.ComputeRelativeTransform(prim, root)[0])
            if prim.IsA(UsdGeom.PointInstancer):
                self.add_instancer(prim, placed @ local)
                it.PruneChildren()
                continue
            tessellate = tessellator_for(prim, self.geometry_table)
            if tessellate is None or img.ComputePurpose() in _SKIP_PURPOSES:
                continue
            mesh = self.build_mesh(prim, tessellate)
            if mesh is None:
                continue
            if mesh.skin is not None:
                self.warn(("proto-skin", str(prim.GetPath())), "%s: skinned prototypes of a PointInstancer are drawn in their bind pose", prim.GetPath())
            self.append(replace(mesh, world=np.eye(4), skin=None, instances=placed @ local), Source(prim, tessellate, "proto", instancer=instancer))

    def group_native_instances(self) -> None:
        """Gprims of native instances (instance proxies of one prototype prim, with the same materials): one Mesh each
        with every instance's world matrix, so they share one GPU upload and draw instanced."""
        for group in self._native.values():
            meshes, prims = [m for m, _ in group], [p for _, p in group]
            tessellate = tessellator_for(prims[0], self.geometry_table)
            if len(group) == 1:
                self.append(meshes[0], Source(prims[0], tessellate))
            else:
                self.append(replace(meshes[0], world=np.eye(4), instances=np.array([m.world for m in meshes])), Source(prims[0], tessellate, "native", members=prims))
        self._native.clear()

    def append(self, mesh: Mesh, source: Source) -> None:
        self.meshes.append(mesh)
        self.sources.append(source)

    # -- SH environment (docs/attributes.md 1.2, docs/sh.md) -------------------

    def light_warn(self, key, msg, *args):
        if key == ("dome-texture",):
            self._deferred.append((key, msg, args))
        else:
            self.warn(key, msg, *args)

    def read_environment(self, prim: Usd.Prim) -> None:
        """``passkit:sh:ambient`` (float3[9], world-space radiance SH) and ``passkit:glossinessOverride`` on a Scope/Xform."""
        sh = values.value(prim, "passkit:sh:ambient", self.time, self.warn)
        gloss = values.value(prim, "passkit:glossinessOverride", self.time, self.warn)
        if sh is not None or gloss is not None:
            self.environment.append(prim)
        if sh is not None:
            value = np.asarray(sh, np.float64)
            if value.shape == (9, 3):
                self.sh = value if self.sh is None else self.sh + value
            else:
                self.warn(("sh-shape", str(prim.GetPath())), "%s: passkit:sh:ambient must hold 9 float3 values; ignored", prim.GetPath())
        if gloss is not None and float(gloss) > 0:
            self.glossiness_override = float(gloss)

    def finish_environment(self) -> None:
        """Dome-texture warnings when no SH environment was found; the glossiness override applied to every part."""
        if self.sh is None:
            for key, msg, args in self._deferred:
                self.warn(key, msg, *args)
        g = self.glossiness_override
        if g is not None:
            swapped: dict[int, object] = {}
            for mesh in self.meshes:
                for part in mesh.parts:
                    m = part.material
                    if id(m) not in swapped:
                        swapped[id(m)] = replace(m, glossiness=g)
                    part.material = swapped[id(m)]

    # -- meshes ------------------------------------------------------------

    def geometry(self, prim: Usd.Prim, tessellate: Tessellator, st: str = "st", primvars: tuple[str, ...] = ()) -> Triangles:
        """The prim's geometry; a Mesh also lays out the ``st`` primvar and ``primvars`` its materials read."""
        key = None
        if prim.IsInstanceProxy():
            key = (str(prim.GetPrimInPrototype().GetPath()), st, primvars)
            if key in self._geometry_cache:
                return self._geometry_cache[key]
        if tessellate is _mesh_geometry:
            geo = _mesh_geometry(prim, self.time, self.warn, st, primvars)
        else:
            geo = tessellate(prim, self.time, self.warn)
        if key is not None:
            self._geometry_cache[key] = geo
        return geo

    def add_mesh(self, prim: Usd.Prim, tessellate: Tessellator) -> None:
        built = self.drawn_mesh(prim, tessellate)
        if built is None:
            return
        if prim.IsInstanceProxy() and built.skin is None and built.shadow_proxy is None and not built.terrain:
            key = (str(prim.GetPrimInPrototype().GetPath()), tuple(id(p.material) for p in built.parts), built.double_sided, built.casts_shadow)
            self._native.setdefault(key, []).append((built, prim))
        else:
            self.append(built, Source(prim, tessellate))

    def drawn_mesh(self, prim: Usd.Prim, tessellate: Tessellator) -> Mesh | None:
        """The :class:`Mesh` of a gprim drawn once, its shadow proxy attached (None: nothing to draw)."""
        built = self.build_mesh(prim, tessellate)
        if built is not None:
            built.shadow_proxy = self.shadow_proxy(prim)
        return built

    def shadow_proxy(self, prim: Usd.Prim) -> Mesh | None:
        """The low-poly caster a mesh names with ``passkit:shadowProxy`` (drawn into shadow maps instead)."""
        targets = values.targets(prim, "passkit:shadowProxy")
        if not targets:
            return None
        target = self.stage.GetPrimAtPath(targets[0])
        if not target or not target.IsA(UsdGeom.Mesh):
            raise PasskitError(f"{prim.GetPath()}: passkit:shadowProxy target {targets[0]} is not a Mesh")
        return self.build_mesh(target, _mesh_geometry)

    def warn_black_wrap(self, prim: Usd.Prim, parts: list[MeshPart], uvs: np.ndarray) -> None:
        """One warning per texture that reads black outside [0, 1] (wrap ``black``, or ``useMetadata``
        with no wrap metadata in the file) on a mesh whose coordinates go there: usually a tiling
        texture whose author expected ``repeat``."""
        for part in parts:
            for name, tex in part.material.textures.items():
                if "black" in tex.wrap and _outside_unit_square(uvs, tex.st):
                    self.warn(("black-wrap", tex.texture.path, part.material.path), "%s: texture %s (material %s, %s) reads black outside st [0, 1], "
                              "where this mesh's coordinates go: its wrap mode is black (UsdUVTexture wrapS/wrapT, or useMetadata without "
                              "metadata in the file); author wrapS/wrapT = \"repeat\" for a tiling texture", prim.GetPath(), tex.texture.path, part.material.path, name)

    def part_materials(self, prim: Usd.Prim, face_count) -> tuple[Material, list[tuple[str, Material, np.ndarray]]]:
        """(the mesh's own material, [(subset path, material, face indices)] of subsets binding another)."""
        own = self.materials.for_prim(prim)
        subsets = []
        if face_count is not None:
            for sub_prim, faces in material_subsets(UsdGeom.Imageable(prim), face_count, self.time):
                mat = self.materials.for_prim(sub_prim, prim)
                if mat is not own:
                    subsets.append((str(sub_prim.GetPath()), mat, faces))
        return own, subsets

    def vertex_streams(self, prim: Usd.Prim, materials: list[Material]) -> tuple[str, dict[str, str]]:
        """The texture-coordinate primvar and the per-vertex colour/opacity primvars the materials read.

        One of each per mesh: a second, different one warns and is not drawn per vertex.
        """
        sts = [m.st_primvar for m in materials if m.textures]
        wanted: dict[str, str] = {}
        for m in materials:
            for role, name in m.primvars.items():
                if wanted.setdefault(role, name) != name:
                    self.warn(("streams", str(prim.GetPath()), role), "%s: materials read %s from two primvars (%s, %s); passkit draws %s",
                              prim.GetPath(), role, wanted[role], name, wanted[role])
        if len(set(sts)) > 1:
            self.warn(("st", str(prim.GetPath())), "%s: materials read several texture-coordinate primvars (%s); passkit draws %s", prim.GetPath(), ", ".join(sorted(set(sts))), sts[0])
        return (sts[0] if sts else "st"), wanted

    def build_mesh(self, prim: Usd.Prim, tessellate: Tessellator) -> Mesh | None:
        counts = UsdGeom.Mesh(prim).GetFaceVertexCountsAttr().Get(self.time) if prim.IsA(UsdGeom.Mesh) else None
        own, subset_defs = self.part_materials(prim, None if counts is None else len(counts))  # subsets: Meshes only
        st, streams = self.vertex_streams(prim, [own, *(m for _, m, _ in subset_defs)])
        primvars = tuple(sorted(set(streams.values())))
        path = str(prim.GetPath())
        memo_key = (st, primvars, tuple((sub_path, faces.tobytes()) for sub_path, _, faces in subset_defs))
        found = self.memo.get(path, memo_key) if self.memo is not None and not prim.IsInstanceProxy() else None
        if found is not None:
            geo, triangles = found
        else:
            geo = self.geometry(prim, tessellate, st, primvars)
            triangles = _part_triangles(geo, [faces for _, _, faces in subset_defs])
            self.tessellated += 1
            if self.memo is not None and not prim.IsInstanceProxy():
                self.memo.put(path, memo_key, geo, triangles)
        if len(geo.triangles) == 0:
            return None
        parts = []
        rest, subsets = triangles[0], triangles[1:]
        if len(rest):
            parts.append(MeshPart(indices=rest, material=own))
        for (sub_path, mat, _), tris in zip(subset_defs, subsets):
            if len(tris):
                parts.append(MeshPart(indices=tris, material=mat, subset=sub_path))
        t = self.time
        world = self.world(prim)
        skin = None
        skinned = self.skinning.skin(prim, geo.point_indices)
        if skinned is not None:
            skin, world = skinned
        if not drawable_transform(world):
            self.warn(("singular", str(prim.GetPath())), "%s: its world transform is singular (it collapses the mesh to a line or a point: a zero scale?) or not finite; not drawn", prim.GetPath())
            return None
        if geo.uvs is not None:
            self.warn_black_wrap(prim, parts, geo.uvs)
        tangents = None
        if geo.uvs is not None and any("normal" in p.material.textures for p in parts):
            tangents = vertex_tangents(geo.positions, geo.normals, geo.uvs, geo.triangles)
        return Mesh(
                path=str(prim.GetPath()),
                positions=geo.positions,
                normals=geo.normals,
                point_indices=geo.point_indices,
                parts=parts,
                world=world,
                uvs=geo.uvs,
                double_sided=bool(UsdGeom.Gprim(prim).GetDoubleSidedAttr().Get(t)),
                casts_shadow=bool(values.value(prim, "passkit:castsShadow", t, self.warn)),
                terrain=bool(values.value(prim, "passkit:terrain", t, self.warn)),
                skin=skin,
                colors=vertex_colors(geo, streams),
                tangents=tangents,
            )


def drawable_transform(world: np.ndarray) -> bool:
    """A world matrix a mesh can be drawn under: finite, with a 3x3 part of rank 2 or 3 (a surface is left).

    A rank-2 part (a shear or scale flattening the mesh onto a plane) is drawn as Storm draws it, its normals the
    plane's (:func:`passkit.core.scene.transforms.normal_matrices`); rank 1 or 0 leaves a line or a point, nothing to see.
    """
    m = np.asarray(world, np.float64)
    if not np.isfinite(m).all():
        return False
    return bool(np.abs(normal_matrix(m)).max() > 0.0)


def _part_triangles(geo: Triangles, subsets: list[np.ndarray]) -> list[np.ndarray]:
    """The triangles of the mesh's own material, then of each GeomSubset (face indices; the first subset
    naming a face keeps it), as index arrays into the geometry's vertices."""
    face_part = np.full(geo.face_count, -1, np.int64)
    for i, faces in enumerate(subsets):
        faces = faces[faces < geo.face_count]
        free = faces[face_part[faces] < 0]
        face_part[free] = i
    tri_part = face_part[geo.tri_face]
    return [geo.triangles[tri_part < 0], *(geo.triangles[tri_part == i] for i in range(len(subsets)))]


def _outside_unit_square(uvs: np.ndarray, affine) -> bool:
    """Whether texture coordinates (through a UsdTransform2d affine) leave [0, 1] by more than 1%."""
    st = uvs if affine is None else uvs @ np.asarray(affine)[:, :2].T + np.asarray(affine)[:, 2]
    return bool(len(st)) and (float(st.min()) < -0.01 or float(st.max()) > 1.01)


def vertex_colors(geo: Triangles, streams: dict[str, str]) -> np.ndarray | None:
    """(V, 4) per-vertex diffuseColor (rgb) and opacity (a) from the primvars named in ``streams``, or None."""
    color = geo.extra.get(streams.get("diffuseColor", ""))
    opacity = geo.extra.get(streams.get("opacity", ""))
    if color is None and opacity is None:
        return None
    n = len(geo.positions)
    rgb = np.ones((n, 3), np.float32) if color is None else np.broadcast_to(color[:, :3] if color.shape[1] >= 3 else color[:, :1], (n, 3))
    a = np.ones((n, 1), np.float32) if opacity is None else opacity[:, :1]
    return np.ascontiguousarray(np.concatenate([rgb, a], axis=1), np.float32)


def _mesh_geometry(prim: Usd.Prim, time, warn, st: str = "st", primvars: tuple[str, ...] = ()) -> Triangles:
    """A ``UsdGeom.Mesh``'s triangles (subdivision surfaces as their control cage, warned once), with the
    texture coordinates ``st`` and the further ``primvars`` its materials read laid out per vertex."""
    mesh = UsdGeom.Mesh(prim)
    scheme = mesh.GetSubdivisionSchemeAttr().Get(time)
    if scheme and scheme != UsdGeom.Tokens.none:
        warn(("subdiv",), "%s: subdivision surfaces (%s) are rendered as their control cage with computed normals (as Storm at its lowest complexity)", prim.GetPath(), scheme)
    return mesh_geometry(mesh, time, warn, st, primvars)


def _silently_skipped(prim: Usd.Prim) -> bool:
    """Boundables that draw nothing by themselves (containers, skeletons, cameras)."""
    return (
        prim.IsA(UsdGeom.Xform)
        or prim.IsA(UsdGeom.Camera)
        or prim.IsA(UsdSkel.Root)
        or prim.IsA(UsdSkel.Skeleton)
        or not prim.GetTypeName()
    )


def mesh_bounds(meshes: list[Mesh]) -> np.ndarray:
    """World-space (min, max) over every mesh vertex; zeros when there are none."""
    meshes = [m for m in meshes if len(m.positions)]
    if not meshes:
        return np.zeros((2, 3))
    boxes = np.array([m.world_bounds for m in meshes])
    return np.stack([boxes[:, 0].min(axis=0), boxes[:, 1].max(axis=0)])


def extract_scene(
    stage: Usd.Stage,
    time=Usd.TimeCode.Default(),
    camera_path: str | None = None,
    textures: TextureCache | None = None,
    default_light: str = "auto",
    tessellation: str = "fine",
) -> Scene:
    """Extract meshes, materials, lights and the camera of ``stage`` at ``time``.

    ``camera_path`` names a ``UsdGeom.Camera`` (``PasskitError`` if it is not
    one); without it the default camera frames the scene bounds (see
    :mod:`passkit.core.scene.camera`). ``textures`` is the session's texture
    cache (each file read once however many frames are extracted); without it
    this extraction reads its own. ``default_light`` is the ``scene.default_light``
    setting (:mod:`passkit.core.scene.default_light`), ``tessellation`` the
    ``scene.tessellation`` setting (:mod:`passkit.core.scene.gprims`).
    """
    if not isinstance(time, Usd.TimeCode):
        time = Usd.TimeCode(float(time))
    ex = Extractor(stage, time, textures, tessellation=tessellation)
    if camera_path:
        camera = authored_camera(stage, str(camera_path), ex.to_world, ex.mpu, time)
    ex.run()
    ex.finish_environment()
    bounds = mesh_bounds(ex.meshes)
    if not camera_path:
        camera = default_camera(bounds if ex.meshes else None)
    ambient = np.zeros(3, np.float32)
    for light in ex.lights:
        if light.kind == "dome":
            ambient = ambient + light.color
    scene = Scene(
        source=stage.GetRootLayer().identifier,
        time=math.nan if time.IsDefault() else float(time.GetValue()),
        meshes=ex.meshes,
        lights=ex.lights,
        camera=camera,
        ambient=ambient.astype(np.float32),
        bounds=bounds,
        sh=None if ex.sh is None else ex.sh.astype(np.float32),
        glossiness_override=ex.glossiness_override,
    )
    apply_default_light(scene, default_light)
    return scene
