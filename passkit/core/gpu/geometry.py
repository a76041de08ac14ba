"""Scene geometry on the GPU: vertex/index buffers and material textures, uploaded once.

Every geometry pass draws through :class:`SceneGeometry`, which binds the
shared vertex layout of ``mesh.vert.glsl`` (the one vertex path all passes
use): ``a_position`` (vec3, object space), ``a_normal`` (vec3, object
space), ``a_uv`` (vec2, the texture coordinates); meshes with primvar colours
or normal-mapped materials add ``a_color`` / ``a_tangent`` (vec4 each) in a
second buffer. Attributes a program does not use are skipped. Per draw it
sets ``u_model`` (object -> world) and ``u_normal_matrix`` (inverse-transpose
of its upper 3x3), and the material of each part: the constants
``u_diffuse``, ``u_specular``, ``u_emissive``, ``u_surface``, ``u_f90``, plus what the
part's material variant binds (:mod:`passkit.core.shader.variants`: textures on units
``MATERIAL_UNIT_BASE`` and up, ``u_mat_params``, ``u_mat_st``).

Variants: a program whose vertex shader is ``mesh.vert.glsl`` gets a variant
factory (:func:`attach_variants`; the graph attaches one to every such
program), and :meth:`SceneGeometry.draw` draws each part with the variant its
mesh and material need: ``SKINNED`` for skinned meshes (``a_joints`` /
``a_weights`` in a further buffer, ``u_palette`` per palette batch,
:func:`palette_joints` joints; a mesh referencing more joints than one palette
holds is split into palette batches, ``docs/skinning.md``), ``INSTANCED`` for
instanced meshes under a profile with ``instancing`` (per-instance matrices in
an instance buffer, one instanced draw; without the capability each instance
is its own draw with its own ``u_model``), and the ``MAT_*`` features. Each
variant first receives every uniform value the pass set on the program.

Parts are drawn by blend mode: the opaque passes draw opaque and masked
materials, :meth:`SceneGeometry.draw_blended` the blended ones, back to front.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import Any, Callable

import moderngl
import numpy as np

from passkit.core.gpu.device import Device
from passkit.core.gpu.glext import set_texture_wrap
from passkit.model import Material, Mesh, Scene, Texture, gl_matrix
from passkit.core.scene.sides import flips_back_normal, mesh_cull
from passkit.core.scene.transforms import normal_matrices
from passkit.core.shader.variants import BASE, MATERIAL_UNIT_BASE, Variant, constant_uniforms, material_variant, palette_joints, variant_defines
from passkit.errors import CapabilityError
from passkit.core.scene.culling import box_corners, outside_frustum

_LAYOUT = (("a_position", 3), ("a_normal", 3), ("a_uv", 2))
_SKIN_LAYOUT = (("a_joints", 4), ("a_weights", 4))
_STREAM_LAYOUT = (("a_tangent", 4), ("a_color", 4))
_INSTANCE_LAYOUT = (("a_inst_m0", 4), ("a_inst_m1", 4), ("a_inst_m2", 4), ("a_inst_m3", 4), ("a_inst_n0", 3), ("a_inst_n1", 3), ("a_inst_n2", 3))

#: the ``program.extra`` key of a program's variant factory
VARIANTS = "passkit.variants"
_NOT_PER_PASS = ("u_palette", "u_model", "u_normal_matrix")
_SAMPLER_TYPES = (0x8B5E, 0x8B5F, 0x8B60, 0x8B62, 0x8DC1)  # sampler2D, 3D, Cube, 2DShadow, 2DArray

log = logging.getLogger("passkit")
_FLIP_BYTES = {False: np.float32(0.0).tobytes(), True: np.float32(1.0).tobytes()}


#: frames a merged caster batch is kept after it was last drawn (the camera or the casters may come back)
MERGED_KEPT_FRAMES = 8


def attach_variants(program: moderngl.Program, factory: Callable[[dict[str, Any]], moderngl.Program], label: str = "") -> None:
    """Give ``program`` its variant factory: ``factory(defines)`` compiles the program with extra defines.

    ``label`` (``"pass 'lpp.material'"``) names the program in warnings.
    """
    extra = program.extra if isinstance(program.extra, dict) else {}
    extra[VARIANTS] = (factory, {}, label)
    program.extra = extra


def instance_rows(worlds: np.ndarray) -> np.ndarray:
    """(N, 25) float32 instance-buffer rows: the model matrix's 4 columns, then the normal matrix's 3."""
    m = np.asarray(worlds, np.float64)
    n = normal_matrices(m)
    return np.concatenate([m.transpose(0, 2, 1).reshape(len(m), 16), n.transpose(0, 2, 1).reshape(len(m), 9)], axis=1).astype(np.float32)


@dataclass
class GpuPart:
    ibo: moderngl.Buffer
    count: int
    material: Material
    variants: dict[tuple, Variant] = field(default_factory=dict)  # (usage, free units) -> variant


class UniformCache:
    """Name -> uniform per program, and packed material bytes per (material, variant), looked up once.

    moderngl's ``name in program`` walks every member, and packing numpy values
    per draw showed up as most of a frame's Python time.
    """

    def __init__(self):
        self._programs: dict[int, tuple[moderngl.Program, dict[str, Any]]] = {}
        self._materials: dict[tuple[int, int], tuple[Material, list[tuple[str, bytes]]]] = {}

    def uniforms(self, program: moderngl.Program) -> dict[str, Any]:
        found = self._programs.get(id(program))
        if found is None or found[0] is not program:
            found = self._programs[id(program)] = (program, {name: program[name] for name in program})
        return found[1]

    def material(self, m: Material, variant: Variant) -> list[tuple[str, bytes]]:
        key = (id(m), id(variant))
        cached = self._materials.get(key)
        if cached is None or cached[0] is not m:
            cached = self._materials[key] = (m, [*constant_uniforms(m, variant), *variant.params])
        return cached[1]


class GpuBatch:
    """One vertex buffer and its parts: a whole mesh, or one palette batch of a split skinned mesh."""

    def __init__(self, device: Device, positions, normals, uvs, parts: list[GpuPart], joints=None, weights=None, palette: bytes | None = None, streams=None):
        interleaved = np.hstack([positions, normals, uvs]).astype(np.float32)
        self.vbo = device.buffer(interleaved.tobytes())
        self.skin_vbo = None
        if joints is not None:
            self.skin_vbo = device.buffer(np.hstack([joints, weights]).astype(np.float32).tobytes())
        self.stream_vbo = None if streams is None else device.buffer(np.ascontiguousarray(streams, np.float32).tobytes())
        self.parts = parts
        self.palette = palette  # u_palette bytes (3 * palette_joints vec4), skinned batches only
        self.joint_list: np.ndarray | None = None  # the skeleton joints of the palette, in palette order (skinned)
        self.source_vertices: np.ndarray | None = None  # the mesh vertices this batch holds (None: all, in order)
        self._device = device
        self._vaos: dict[tuple[int, int, int], moderngl.VertexArray] = {}

    def vao(self, program: moderngl.Program, part: GpuPart, instances: moderngl.Buffer | None = None) -> moderngl.VertexArray:
        key = (program.glo, part.ibo.glo, instances.glo if instances is not None else 0)
        vao = self._vaos.get(key)
        if vao is None:
            content = [_content(self.vbo, _LAYOUT, program)]
            if self.skin_vbo is not None:
                content.append(_content(self.skin_vbo, _SKIN_LAYOUT, program))
            if self.stream_vbo is not None:
                content.append(_content(self.stream_vbo, _STREAM_LAYOUT, program))
            if instances is not None:
                content.append(_content(instances, _INSTANCE_LAYOUT, program, "/i"))
            content = [c for c in content if len(c) > 2]
            vao = self._vaos[key] = self._device.vertex_array(program, content, index_buffer=part.ibo, index_element_size=4)
        return vao

    def forget_instances(self, instances: moderngl.Buffer) -> None:
        """Release the vertex arrays bound to an instance buffer that is about to go."""
        for key in [k for k in self._vaos if k[2] == instances.glo]:
            self._device.release_object(self._vaos.pop(key))

    def release(self) -> None:
        """Free its vertex arrays and buffers, its parts' index buffers included."""
        for vao in self._vaos.values():
            self._device.release_object(vao)
        self._vaos.clear()
        for buf in (self.vbo, self.skin_vbo, self.stream_vbo, *(p.ibo for p in self.parts)):
            if buf is not None:
                self._device.release_object(buf)


def _content(buffer, layout, program, suffix: str = "") -> tuple:
    fmt, names = [], []
    for name, n in layout:
        if name in program:
            fmt.append(f"{n}f")
            names.append(name)
        else:
            fmt.append(f"{4 * n}x")
    return (buffer, " ".join(fmt) + suffix, *names)


def _streams(mesh: Mesh) -> np.ndarray | None:
    """(V, 8) tangent + colour rows for the stream buffer (defaults where one is missing), or None."""
    if mesh.tangents is None and mesh.colors is None:
        return None
    n = len(mesh.positions)
    tangents = mesh.tangents if mesh.tangents is not None else np.tile(np.float32([1, 0, 0, 1]), (n, 1))
    colors = mesh.colors if mesh.colors is not None else np.ones((n, 4), np.float32)
    return np.hstack([tangents, colors]).astype(np.float32)


class GpuMesh:
    """A mesh's GPU copy: its batches, its transform uniforms and, when instanced, its instance buffer."""

    def __init__(self, device: Device, mesh: Mesh):
        uvs = mesh.uvs if mesh.uvs is not None else np.zeros((len(mesh.positions), 2), np.float32)
        self.skinned = mesh.skin is not None
        streams = _streams(mesh)
        if self.skinned:
            self.batches = _skin_batches(device, mesh, uvs, streams)
        else:
            parts = [_gpu_part(device, p.indices, p.material) for p in mesh.parts if p.indices.size]
            self.batches = [GpuBatch(device, mesh.positions, mesh.normals, uvs, parts, streams=streams)]
        self.parts = [part for batch in self.batches for part in batch.parts]
        self.instance_vbo = None
        self._device = device
        self._scratch: moderngl.Buffer | None = None
        self.uploads = 1  # vertex data uploaded: once, at creation
        self._pose(mesh)

    def _pose(self, mesh: Mesh, copy: tuple[list[tuple[str, bytes]], bool] | None = None) -> None:
        """Take ``mesh``'s matrices (and, instanced, its copies'): the per-frame state of a resident mesh.

        ``copy``: :func:`_copy_uniforms` of ``mesh.world`` when the caller has it (computed for
        several meshes at once). Instanced draws use one buffer of :func:`instance_rows` when the profile has
        ``instancing`` and every copy has the same handedness (one winding per draw);
        else each copy is its own draw.
        """
        self.mesh = mesh
        self.copy = copy if copy is not None else _copy_uniforms(mesh.world)  # the world matrix's uniforms and handedness
        self.transform_uniforms, self.mirrored = self.copy
        self.per_instance: list[tuple[list[tuple[str, bytes]], bool]] = []
        self._scratch_key: bytes | None = None
        if mesh.instances is None:
            self._drop_instances()
            return
        self.instance_corners = box_corners(mesh.instance_bounds)  # per-copy frustum culling
        flips = np.linalg.det(np.asarray(mesh.instances, np.float64)[:, :3, :3]) < 0
        if self._device.profile.caps["instancing"] and (flips.all() or not flips.any()):
            self.instance_data = instance_rows(mesh.instances)
            if self.instance_vbo is not None and self.instance_vbo.size == self.instance_data.nbytes:
                self.instance_vbo.write(self.instance_data.tobytes())
            else:
                self._drop_instances()
                self.instance_vbo = self._device.buffer(self.instance_data.tobytes())
            self.mirrored = bool(flips[0])
        else:
            self._drop_instances()
            self.per_instance = copy_uniforms_of(mesh.instances)

    def _drop_instances(self) -> None:
        for buf in (self.instance_vbo, self._scratch):
            if buf is not None:
                for batch in self.batches:
                    batch.forget_instances(buf)
                self._device.release_object(buf)
        self.instance_vbo = self._scratch = None

    def holds(self, mesh: Mesh) -> bool:
        """Whether this copy's buffers hold ``mesh``'s vertex data (the same arrays, the same skin influences)."""
        old = self.mesh
        same = all(getattr(old, a) is getattr(mesh, a) for a in ("positions", "normals", "uvs", "colors", "tangents"))
        same = same and len(old.parts) == len(mesh.parts) and all(a.indices is b.indices for a, b in zip(old.parts, mesh.parts))
        if (old.skin is None) != (mesh.skin is None) or (old.instances is None) != (mesh.instances is None):
            return False
        if old.skin is not None:
            same = same and old.skin.joint_indices is mesh.skin.joint_indices and old.skin.weights is mesh.skin.weights and np.array_equal(old.skin.geom_bind, mesh.skin.geom_bind)
        return same

    def follow(self, mesh: Mesh, copy: tuple[list[tuple[str, bytes]], bool] | None = None) -> None:
        """Take a new version of the mesh whose vertex data this copy :meth:`holds`: matrices, palette, materials
        (``copy``: as for :meth:`_pose`)."""
        if mesh.skin is not None and mesh.skin.palette is not self.mesh.skin.palette:
            limit = palette_joints(self._device.profile.caps["max_vertex_uniform_vectors"])
            for batch in self.batches:
                batch.palette = palette_rows(mesh.skin.palette[batch.joint_list], limit)
        materials = {id(a.material): b.material for a, b in zip(self.mesh.parts, mesh.parts)}
        for batch in self.batches:
            batch.parts = [p if materials.get(id(p.material), p.material) is p.material else GpuPart(p.ibo, p.count, materials[id(p.material)]) for p in batch.parts]
        self.parts = [part for batch in self.batches for part in batch.parts]
        self._pose(mesh, copy)

    def visible_instances(self, view_proj: np.ndarray | None) -> tuple[moderngl.Buffer, int]:
        """The instance buffer of the copies whose box is in ``view_proj``'s frustum, and their count.

        Every copy visible (or no frustum): the static buffer; else the visible rows,
        written into one scratch buffer (rewritten only when the frustum changes).
        """
        count = len(self.mesh.instances)
        if view_proj is None:
            return self.instance_vbo, count
        key = np.ascontiguousarray(view_proj, np.float64).tobytes()
        if key == self._scratch_key:
            return self._scratch, self._scratch_count
        keep = ~outside_frustum(self.instance_corners, view_proj)
        if keep.all():
            return self.instance_vbo, count
        if self._scratch is None:
            self._scratch = self._device.buffer(bytes(self.instance_data.nbytes))
        visible = np.ascontiguousarray(self.instance_data[keep])
        if len(visible):
            self._scratch.write(visible.tobytes())
        self._scratch_key, self._scratch_count = key, len(visible)
        return self._scratch, len(visible)

    @property
    def instanced(self) -> bool:
        """Drawn with the ``INSTANCED`` variant (one instanced draw per part)."""
        return self.instance_vbo is not None

    def release(self) -> None:
        """Free every GL object of this copy."""
        self._drop_instances()
        for batch in self.batches:
            batch.release()


def _copy_uniforms(world: np.ndarray) -> tuple[list[tuple[str, bytes]], bool]:
    """One drawn copy's ``u_model`` / ``u_normal_matrix`` bytes, and whether its matrix mirrors.

    A mirroring world matrix turns counter-clockwise triangles clockwise on screen.
    """
    return copy_uniforms_of([world])[0]


def _same_values(a: np.ndarray, b: np.ndarray) -> bool:
    """The same array contents, byte for byte (so -0.0 differs from 0.0 and a NaN matches itself)."""
    return a is b or (a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes())


def copy_uniforms_of(worlds) -> list[tuple[list[tuple[str, bytes]], bool]]:
    """:func:`_copy_uniforms` of each of ``worlds`` ((N, 4, 4)), computed together: the same bytes as one
    at a time (the normal matrices and determinants are per row), in one numpy call each."""
    worlds = np.asarray(worlds, np.float64).reshape(-1, 4, 4)
    if not len(worlds):
        return []
    normals = normal_matrices(worlds)
    flips = np.linalg.det(worlds[:, :3, :3]) < 0
    return [([("u_model", gl_matrix(w)), ("u_normal_matrix", gl_matrix(n))], bool(f)) for w, n, f in zip(worlds, normals, flips)]


def _gpu_part(device: Device, indices: np.ndarray, material: Material) -> GpuPart:
    return GpuPart(device.buffer(np.ascontiguousarray(indices, dtype=np.uint32).tobytes()), indices.size, material)


def palette_rows(matrices: np.ndarray, joints: int) -> bytes:
    """(N, 4, 4) column-vector matrices -> ``u_palette`` bytes: rows 0..2 of each, zero-padded to ``joints``."""
    rows = np.zeros((joints, 3, 4), np.float32)
    rows[: len(matrices)] = np.asarray(matrices)[:, :3, :]
    return rows.tobytes()


def _skin_batches(device: Device, mesh: Mesh, uvs: np.ndarray, streams: np.ndarray | None) -> list[GpuBatch]:
    """A skinned mesh as palette batches of at most :func:`palette_joints` joints each.

    Vertices are uploaded in skeleton bind space (``geom_bind`` applied on the
    CPU, normals by its inverse-transpose), so a palette entry is the joint's
    skinning transform alone. Triangles are taken in order per part, a new
    batch starting when the joints of the next triangle would overflow the
    palette; each batch gets its own vertices with batch-local joint indices.
    """
    skin = mesh.skin
    caps = device.profile.caps
    limit = palette_joints(caps["max_vertex_uniform_vectors"])
    g = skin.geom_bind
    positions = (mesh.positions.astype(np.float64) @ g[:3, :3].T + g[:3, 3]).astype(np.float32)
    normals = skin.bind_normals(mesh.normals).astype(np.float32)
    if streams is not None:  # tangents go to bind space like positions (directions: the 3x3 alone)
        streams = streams.copy()
        streams[:, :3] = streams[:, :3] @ g[:3, :3].T.astype(np.float32)
    joints = np.asarray(skin.joint_indices, np.int64)
    weights = np.asarray(skin.weights, np.float32)
    used = np.where(weights > 0, joints, -1)
    all_used = np.unique(used[used >= 0])
    pieces: list[tuple[np.ndarray, list[tuple[np.ndarray, Material]]]] = []  # (joint list, [(triangles, material)])
    if len(all_used) <= limit:
        pieces.append((all_used, [(p.indices, p.material) for p in mesh.parts if p.indices.size]))
    else:
        for part in mesh.parts:
            tris = np.asarray(part.indices)
            tri_sets = [frozenset(used[t].ravel().tolist()) - {-1} for t in tris]
            start, current = 0, set()
            for i, js in enumerate(tri_sets):
                if len(js) > limit:
                    raise CapabilityError(
                        f"mesh '{mesh.path}': one triangle references {len(js)} joints, more than the {limit} a palette holds "
                        f"with max_vertex_uniform_vectors = {caps['max_vertex_uniform_vectors']} (profile '{device.profile.name}')"
                    )
                if len(current | js) > limit:
                    pieces.append((np.array(sorted(current), np.int64), [(tris[start:i], part.material)]))
                    start, current = i, set()
                current |= js
            if start < len(tris):
                pieces.append((np.array(sorted(current), np.int64), [(tris[start:], part.material)]))
    batches = []
    whole = len(pieces) == 1
    for joint_list, tri_groups in pieces:
        local = np.zeros(max(len(skin.palette), int(joints.max(initial=0)) + 1), np.int64)
        local[joint_list] = np.arange(len(joint_list))
        if whole:
            verts = None
            remapped = [(t, m) for t, m in tri_groups]
        else:
            verts, inverse = np.unique(np.concatenate([t.reshape(-1) for t, _ in tri_groups]), return_inverse=True)
            offsets = np.cumsum([0] + [t.size for t, _ in tri_groups])
            remapped = [(inverse[offsets[k] : offsets[k + 1]].reshape(-1, 3), m) for k, (_, m) in enumerate(tri_groups)]

        def take(a):
            return a if verts is None else a[verts]

        vj = np.where(take(weights) > 0, local[take(joints)], 0).astype(np.float32)
        parts = [_gpu_part(device, t, m) for t, m in remapped if t.size]
        batch = GpuBatch(device, take(positions), take(normals), take(uvs), parts, vj, take(weights), palette_rows(skin.palette[joint_list], limit), None if streams is None else take(streams))
        batch.source_vertices = verts
        batch.joint_list = joint_list
        batches.append(batch)
    return batches


class SceneGeometry:
    """GPU copies of a scene's meshes and textures, resident across frames.

    A mesh's copy is kept under its prim path (and its rank among the meshes of
    that path): the next frame's version of the mesh takes the same buffers when
    it shares their vertex data (:meth:`GpuMesh.holds`: a moved rigid mesh gets
    new matrices, a skinned one a new palette, new materials new bindings),
    else it is uploaded again and the old copy released at once; a copy whose
    mesh left the scene is released. :meth:`frame` does this once per frame;
    ``uploads`` counts the meshes uploaded since.
    """

    def __init__(self, device: Device, cull_back_faces: bool = False, frustum_culling: bool = True):
        self.device = device
        self.cull_back_faces = cull_back_faces  # scene.cull_back_faces (passkit.core.scene.sides)
        self.frustum_culling = frustum_culling  # scene.frustum_culling (passkit.core.scene.culling)
        self._resident: dict[tuple[str, int], GpuMesh] = {}
        self._by_id: dict[int, GpuMesh] = {}  # the frame's meshes (by object) -> their copies
        self._transient: dict[int, GpuMesh] = {}  # meshes drawn this frame that are not in the frame's scene
        self._frame_scene: Scene | None = None
        self._meshes_scene: Scene | None = None
        self._meshes_list: list[GpuMesh] = []
        self.uploads = 0
        self._textures: dict[tuple, tuple[Texture, moderngl.Texture]] = {}
        self._triangle = device.buffer(np.array([-1, -1, 3, -1, -1, 3], np.float32).tobytes())
        self._fullscreen: dict[int, moderngl.VertexArray] = {}
        self._shapes: dict[str, InstancedShape] = {}
        self.cache = UniformCache()
        self._merged: dict[tuple[str, ...], MergedBatch] = {}
        self._merged_used: dict[tuple[str, ...], int] = {}  # key -> the frame it was last drawn in
        self._frame_count = 0
        self._order: list[GpuMesh] = []
        self._order_scene: Scene | None = None
        self._corners_scene: Scene | None = None
        self._corners = np.zeros((0, 8, 4))
        self._warned_variant: set = set()

    def shape(self, key: str, positions: np.ndarray, indices: np.ndarray, instance_names: tuple[str, ...]) -> "InstancedShape":
        """An :class:`InstancedShape`, uploaded on first request under ``key`` and reused after."""
        shape = self._shapes.get(key)
        if shape is None:
            shape = self._shapes[key] = InstancedShape(self.device, positions, indices, instance_names, self.cache)
        return shape

    def fullscreen(self, program: moderngl.Program) -> None:
        """Draw one triangle covering the viewport with ``program`` (``fullscreen.vert.glsl``)."""
        vao = self._fullscreen.get(program.glo)
        if vao is None:
            vao = self._fullscreen[program.glo] = self.device.vertex_array(program, [(self._triangle, "2f", "a_position")])
        vao.render(moderngl.TRIANGLES, vertices=3)

    def frame(self, scene: Scene) -> None:
        """Make ``scene`` (the frame's whole scene) resident: its meshes and their shadow proxies (see the class doc).

        ``execute`` calls it once per frame, before the passes draw the scene or parts of it.
        """
        if scene is self._frame_scene and not self._transient:
            return
        live: dict[tuple[str, int], GpuMesh] = {}
        by_id: dict[int, GpuMesh] = {}
        rank: dict[str, int] = {}
        self.uploads = 0
        proxies = [m.shadow_proxy for m in scene.meshes if m.shadow_proxy is not None]
        follows: list[tuple[GpuMesh, Mesh]] = []  # resident copies taking a new version of their mesh
        for mesh in [*scene.meshes, *proxies]:
            n = rank[mesh.path] = rank.get(mesh.path, -1) + 1
            key = (mesh.path, n)
            gpu = self._resident.get(key)
            if gpu is None or gpu.mesh is not mesh:
                if gpu is not None and gpu.holds(mesh):
                    follows.append((gpu, mesh))
                else:
                    if gpu is not None:
                        gpu.release()
                    gpu = GpuMesh(self.device, mesh)
                    self.uploads += 1
            live[key] = gpu
            by_id[id(mesh)] = gpu
        # the moved ones' matrices in one go; a copy whose world matrix holds the same values keeps its uniforms
        moved = [(gpu, mesh) for gpu, mesh in follows if not _same_values(gpu.mesh.world, mesh.world)]
        copies = {id(gpu): copy for (gpu, _), copy in zip(moved, copy_uniforms_of([mesh.world for _, mesh in moved]))}
        for gpu, mesh in follows:
            gpu.follow(mesh, copies.get(id(gpu), gpu.copy))
        for key, gpu in self._resident.items():
            if key not in live:
                gpu.release()
        for gpu in self._transient.values():
            gpu.release()
        self._frame_count += 1
        for key in [k for k, used in self._merged_used.items() if used < self._frame_count - MERGED_KEPT_FRAMES]:
            self._merged.pop(key).release()  # a caster set not drawn for a while (the camera or the casters moved on)
            del self._merged_used[key]
        self._resident, self._by_id, self._transient = live, by_id, {}
        self._frame_scene = scene
        self._meshes_scene = self._order_scene = self._corners_scene = self._surfaces_scene = None  # their lists hold the old copies

    def meshes(self, scene: Scene) -> list[GpuMesh]:
        """The GPU copies of ``scene.meshes`` (the frame's, or a subset of them), in order.

        A mesh that is not part of the frame's scene is uploaded for this frame only.
        """
        if scene is self._meshes_scene:
            return self._meshes_list
        out = []
        for mesh in scene.meshes:
            gpu = self._by_id.get(id(mesh))
            if gpu is None or gpu.mesh is not mesh:
                gpu = self._transient.get(id(mesh))
                if gpu is None or gpu.mesh is not mesh:
                    gpu = self._transient[id(mesh)] = GpuMesh(self.device, mesh)
                    self.uploads += 1
            out.append(gpu)
        self._meshes_scene, self._meshes_list = scene, out
        return out

    def by_material(self, scene: Scene) -> list[GpuMesh]:
        """The scene's meshes ordered by their first part's material, so consecutive draws share bindings."""
        if self._order_scene is not scene:
            order = {}
            meshes = self.meshes(scene)
            for gpu in meshes:
                order.setdefault(id(gpu.parts[0].material) if gpu.parts else 0, []).append(gpu)
            self._order = [gpu for group in order.values() for gpu in group]
            self._order_scene = scene
        return self._order

    def merged(self, meshes: list[Mesh]) -> "MergedBatch":
        """Unskinned meshes merged into one world-space position buffer, cached per list of prim paths.

        For depth-only passes (shadow casters): one draw instead of one per
        mesh, which on llvmpipe costs about 0.1 ms each. Draw it with a
        ``mesh.vert`` program whose ``u_model`` is the identity. When the same
        meshes come back with new world matrices only (rigid bodies a modifier
        moves), the positions are rewritten into the same buffer; new geometry
        builds the batch again. A batch not drawn for :data:`MERGED_KEPT_FRAMES`
        frames is released.
        """
        key = tuple(m.path for m in meshes)
        batch = self._merged.get(key)
        if batch is None or not batch.holds(meshes):
            if batch is not None:
                batch.release()
            batch = self._merged[key] = MergedBatch(self.device, meshes)
        elif any(a is not b for a, b in zip(batch.meshes, meshes)):
            batch.move(meshes)
        self._merged_used[key] = self._frame_count
        return batch

    def texture(self, tex: Texture, wrap: tuple[str, str] = ("repeat", "repeat")) -> moderngl.Texture:
        """The GL texture of a material :class:`Texture` under a (wrapS, wrapT), uploaded once per pair.

        ``black`` is drawn as clamp-to-edge with the shader zeroing what lies
        outside [0, 1] (``mat_texel``): GL ES 2.0 has no clamp-to-border.
        """
        key = (id(tex), wrap)
        found = self._textures.get(key)
        if found is None or found[0] is not tex:
            gl_tex = self.device.sampled_texture(tex.pixels)
            set_texture_wrap(gl_tex, *("clamp" if w == "black" else w for w in wrap))
            found = self._textures[key] = (tex, gl_tex)
        return found[1]

    def visible(self, scene: Scene, view_proj: np.ndarray) -> list[GpuMesh]:
        """The scene's meshes (in material order) whose world box is not entirely outside the frustum.

        Boxes are taken once per scene: static meshes from their vertices, skinned
        ones from their skinned points at the scene's time code, instanced ones as
        the union of their copies.
        """
        meshes = self.by_material(scene)
        if self._corners_scene is not scene:
            boxes = np.array([gpu.mesh.world_bounds for gpu in meshes]).reshape(-1, 2, 3)
            self._corners = box_corners(boxes)
            self._corners_scene = scene
        outside = outside_frustum(self._corners, view_proj)
        return [gpu for gpu, out in zip(meshes, outside) if not out]

    def free_units(self, program: moderngl.Program) -> int:
        """Texture units a material may use in ``program``: the profile's, less the pass's own samplers."""
        own = sum(u.array_length for name, u in self.cache.uniforms(program).items()
                  if isinstance(u, moderngl.Uniform) and u.gl_type in _SAMPLER_TYPES and name != "u_mat_tex")
        return int(self.device.profile.caps["max_texture_units"]) - own

    def draw(self, program: moderngl.Program, scene: Scene, *, materials: bool = True, view_proj: np.ndarray | None = None) -> int:
        """Draw every opaque and masked part of every mesh with ``program``; returns the draw-call count.

        ``materials=False`` (depth-only passes) binds only what cut-outs need to
        discard their fragments. With ``view_proj`` (world -> clip), meshes whose
        world box lies wholly outside the view frustum are skipped (and, on the
        per-draw instancing path, each copy whose box does).

        Both faces of every mesh are drawn, as usdrecord draws them; with
        ``scene.cull_back_faces`` the back faces of single-sided meshes are culled
        (:mod:`passkit.core.scene.sides`). Front faces are counter-clockwise, after the
        extraction fixed ``leftHanded`` winding; clockwise for copies whose world
        matrix mirrors, so the front stays the front and ``gl_FrontFacing`` stays
        true there, as in Hydra. ``u_flip_back`` tells the shader whether a back
        face's normal turns toward the viewer (double-sided meshes only).
        """
        if not self.frustum_culling:
            view_proj = None
        meshes = self.by_material(scene) if view_proj is None else self.visible(scene, view_proj)
        return self._draw(program, [(gpu, None) for gpu in meshes], "surface" if materials else "clip", False, view_proj)

    def draw_blended(self, program: moderngl.Program, scene: Scene, view: np.ndarray, view_proj: np.ndarray, before=None) -> int:
        """Draw the blended parts, every copy back to front by the view depth of its box centre (``view``: world -> view).

        ``before(mesh, copy)`` runs ahead of each copy's draws (per-object uniforms
        such as the nearest lights); each copy is its own draw, whatever the
        profile, so the order holds. Within one copy triangles are not sorted.
        """
        items = []
        culled = self.visible(scene, view_proj) if self.frustum_culling else self.by_material(scene)
        for gpu in culled:
            if not any(p.material.blended for p in gpu.parts):
                continue
            boxes = gpu.mesh.instance_bounds
            keep = ~outside_frustum(box_corners(boxes), view_proj) if self.frustum_culling else np.ones(len(boxes), bool)
            depths = -(boxes.mean(axis=1) @ np.asarray(view)[2, :3] + view[2, 3])
            for copy in np.flatnonzero(keep):
                items.append((float(depths[copy]), gpu, int(copy)))
        items.sort(key=lambda item: -item[0])
        calls = 0
        for _, gpu, copy in items:
            if before is not None:
                before(gpu.mesh, copy)
            calls += self._draw(program, [(gpu, copy)], "surface", True, None)
        return calls

    def _draw(self, program, items: list[tuple[GpuMesh, int | None]], usage: str, blended: bool, view_proj) -> int:
        """Draw ``items`` ((mesh, copy or None for all copies)), the parts whose blend mode is ``blended``."""
        calls = 0
        gl = self.device.gl
        base_uniforms = self.cache.uniforms(program)
        units = self.free_units(program)
        programs: dict[tuple, tuple[moderngl.Program, dict]] = {}
        state = self.device.state
        bound: tuple | None = None
        current = None
        mirrored = False
        for gpu, copy in items:
            state.cull_for_mesh(mesh_cull(gpu.mesh.double_sided, self.cull_back_faces))
            flip_back = _FLIP_BYTES[flips_back_normal(gpu.mesh.double_sided)]
            instanced = gpu.instanced and copy is None
            copies = [(gpu.transform_uniforms, gpu.mirrored)]
            if gpu.mesh.instances is not None and copy is not None:  # one copy (sorted blended draws)
                copies = [_copy_uniforms(gpu.mesh.instances[copy])]
            elif gpu.mesh.instances is not None and not instanced:  # the per-draw path: each visible copy
                picked = range(len(gpu.per_instance))
                if view_proj is not None:
                    picked = np.flatnonzero(~outside_frustum(gpu.instance_corners, view_proj))
                copies = [gpu.per_instance[i] for i in picked]
            if instanced:
                instance_buffer, instance_count = gpu.visible_instances(view_proj)
                if not instance_count:
                    continue
            for batch in gpu.batches:
                for part in batch.parts:
                    if part.material.blended is not blended:
                        continue
                    variant = self.variant(part, gpu.mesh, usage, units, program)
                    key = (gpu.skinned, instanced, variant.defines)
                    found = programs.get(key)
                    if found is None:
                        found = programs[key] = self._variant(program, base_uniforms, key)
                    prog, uniforms = found
                    if prog is not current:
                        current, bound = prog, None
                    if bound != (id(part.material), id(variant)):
                        self.bind_material(prog, part.material, variant, uniforms)
                        bound = (id(part.material), id(variant))
                    if "u_flip_back" in uniforms:
                        uniforms["u_flip_back"].write(flip_back)
                    if batch.palette is not None and "u_palette" in uniforms:
                        uniforms["u_palette"].write(batch.palette)
                    if instanced:
                        if gpu.mirrored is not mirrored:
                            mirrored = gpu.mirrored
                            gl.front_face = "cw" if mirrored else "ccw"
                        batch.vao(prog, part, instance_buffer).render(moderngl.TRIANGLES, vertices=part.count, instances=instance_count)
                        calls += 1
                        continue
                    vao = batch.vao(prog, part)
                    for transform, flips in copies:
                        if flips is not mirrored:
                            mirrored = flips
                            gl.front_face = "cw" if mirrored else "ccw"
                        for name, data in transform:
                            if name in uniforms:
                                uniforms[name].write(data)
                        vao.render(moderngl.TRIANGLES, vertices=part.count)
                        calls += 1
        state.restore_cull()
        gl.front_face = "ccw"
        return calls

    def variant(self, part: GpuPart, mesh: Mesh, usage: str, units: int, program: moderngl.Program) -> Variant:
        """The material variant of ``part`` for ``usage`` with ``units`` free texture units (cached per part)."""
        found = part.variants.get((usage, units))
        if found is None:
            found = part.variants[(usage, units)] = material_variant(part.material, mesh, usage, units)
            if found.dropped:
                extra = program.extra if isinstance(program.extra, dict) else {}
                label = extra.get(VARIANTS, (None, None, "a pass"))[2]
                warn_key = (part.material.path, label)
                if warn_key not in self._warned_variant:
                    self._warned_variant.add(warn_key)
                    log.warning(
                        "material %s: its textures need more texture units than %s has left under profile '%s' (max_texture_units %d); "
                        "drawing %s as their mean values",
                        part.material.path or mesh.path, label, self.device.profile.name, self.device.profile.caps["max_texture_units"], ", ".join(found.dropped),
                    )
        return found

    def _variant(self, program: moderngl.Program, base_uniforms: dict, key: tuple) -> tuple[moderngl.Program, dict]:
        """The program variant for (skinned, instanced, material defines), with the pass's uniform values copied in."""
        skinned, instanced, material_defines = key
        defines = variant_defines(skinned, instanced, material_defines, self.device.profile.caps["max_vertex_uniform_vectors"])
        if not defines:
            return program, base_uniforms
        extra = program.extra if isinstance(program.extra, dict) else {}
        found = extra.get(VARIANTS)
        if found is None:
            warn_key = ("no-variants", program.glo)
            if warn_key not in self._warned_variant:
                self._warned_variant.add(warn_key)
                log.warning("a program whose vertex shader is not mesh.vert.glsl has no variants: skinned meshes draw in their bind pose, materials without their textures")
            return program, base_uniforms
        factory, compiled, _label = found
        variant_key = tuple(sorted(defines.items()))
        variant = compiled.get(variant_key)
        if variant is None:
            variant = compiled[variant_key] = factory(defines)
        uniforms = self.cache.uniforms(variant)
        for name, uniform in uniforms.items():
            src = base_uniforms.get(name)
            if (
                isinstance(src, moderngl.Uniform)
                and isinstance(uniform, moderngl.Uniform)
                and name not in _NOT_PER_PASS
                and (src.array_length, src.element_size) == (uniform.array_length, uniform.element_size)
            ):
                uniform.write(src.read())
        return variant, uniforms

    def bind_material(self, program: moderngl.Program, m: Material, variant: Variant = BASE, uniforms: dict | None = None) -> None:
        """Write ``m``'s constants and bind what ``variant`` samples (textures, transforms, parameters)."""
        uniforms = self.cache.uniforms(program) if uniforms is None else uniforms
        for name, data in self.cache.material(m, variant):
            if name in uniforms:
                uniforms[name].write(data)
        if variant.textures:
            units = [MATERIAL_UNIT_BASE + i for i in range(len(variant.textures))]
            for unit, tex in zip(units, variant.textures):
                self.texture(tex.texture, tex.wrap).use(unit)
            sampler = uniforms.get("u_mat_tex")
            if sampler is not None:  # the compiler may trim the array to the slots this program samples
                used = units[: sampler.array_length]
                sampler.value = tuple(used) if sampler.array_length > 1 else used[0]
        if variant.st_rows and "u_mat_st" in uniforms:
            uniforms["u_mat_st"].write(variant.st_rows)


def _world_positions(meshes: list[Mesh]) -> np.ndarray:
    return np.concatenate([m.positions.astype(np.float64) @ m.world[:3, :3].T + m.world[:3, 3] for m in meshes]).astype(np.float32)


def _mirrored(m: Mesh) -> bool:
    return bool(np.linalg.det(m.world[:3, :3]) < 0)


class MergedBatch:
    """World-space positions of several meshes in one vertex and index buffer (see ``SceneGeometry.merged``)."""

    def __init__(self, device: Device, meshes: list[Mesh]):
        self.meshes = list(meshes)
        self._mirrored = [_mirrored(m) for m in meshes]
        indices, base = [], 0
        for m, mirrored in zip(meshes, self._mirrored):
            winding = [0, 2, 1] if mirrored else [0, 1, 2]  # mirrored: keep fronts counter-clockwise
            indices.extend(part.indices[:, winding].astype(np.uint32) + base for part in m.parts if part.indices.size)
            base += len(m.positions)
        self.count = int(sum(i.size for i in indices))
        self._device = device
        self._vbo = device.buffer(_world_positions(meshes).tobytes()) if self.count else None
        self._ibo = device.buffer(np.concatenate(indices).tobytes()) if self.count else None
        self._vaos: dict[int, moderngl.VertexArray] = {}

    def holds(self, meshes: list[Mesh]) -> bool:
        """Whether ``meshes`` are this batch's geometry (the same arrays, the same handedness) whatever their matrices."""
        return len(meshes) == len(self.meshes) and all(
            a is b  # the same mesh (a static caster, every frame): nothing to compare
            or (a.positions is b.positions and len(a.parts) == len(b.parts) and all(p.indices is q.indices for p, q in zip(a.parts, b.parts))
                and mirrored == _mirrored(b))  # a moved caster: its handedness against the batch's, kept from when it was built
            for a, b, mirrored in zip(self.meshes, meshes, self._mirrored)
        )

    def move(self, meshes: list[Mesh]) -> None:
        """The same geometry under new world matrices: the positions rewritten in place."""
        self.meshes = list(meshes)
        if self.count:
            self._vbo.write(_world_positions(meshes).tobytes())

    def draw(self, program: moderngl.Program) -> int:
        if not self.count:
            return 0
        vao = self._vaos.get(program.glo)
        if vao is None:
            vao = self._vaos[program.glo] = self._device.vertex_array(program, [(self._vbo, "3f", "a_position")], index_buffer=self._ibo, index_element_size=4)
        vao.render(moderngl.TRIANGLES, vertices=self.count)
        return 1

    def release(self) -> None:
        for vao in self._vaos.values():
            self._device.release_object(vao)
        self._vaos.clear()
        for buf in (self._vbo, self._ibo):
            if buf is not None:
                self._device.release_object(buf)


class InstancedShape:
    """A small shape (a light volume, a quad) drawn many times with per-instance ``vec4`` data.

    With the profile's ``instancing`` the instance data go into a buffer with
    divisor 1 and one instanced draw is issued. Without it (every iOS
    profile) the shader's ``INSTANCE_ATTRIBUTE`` declarations are uniforms,
    and :meth:`draw` issues one draw per instance, writing those uniforms
    before each: the per-draw path ES 2.0 devices take.
    """

    def __init__(self, device: Device, positions: np.ndarray, indices: np.ndarray, instance_names: tuple[str, ...], cache: UniformCache | None = None):
        self.device = device
        self.cache = cache or UniformCache()
        self.instancing = bool(device.profile.caps["instancing"])
        self.names = instance_names
        self._vbo = device.buffer(np.ascontiguousarray(positions, np.float32).tobytes())
        self._ibo = device.buffer(np.ascontiguousarray(indices, np.uint32).tobytes())
        self._count = int(np.asarray(indices).size)
        self._capacity = 0
        self._inst: moderngl.Buffer | None = None
        self._vaos: dict[int, moderngl.VertexArray] = {}

    def draw(self, program: moderngl.Program, data: np.ndarray) -> int:
        """Draw one instance per row of ``data`` ((N, 4 * len(names)) float32); returns the draw calls issued."""
        data = np.ascontiguousarray(data, np.float32).reshape(len(data), 4 * len(self.names))
        if not len(data):
            return 0
        if self.instancing:
            self._upload(data)
            self._vao(program).render(moderngl.TRIANGLES, vertices=self._count, instances=len(data))
            return 1
        return self.draw_each(program, data)

    def draw_each(self, program: moderngl.Program, data: np.ndarray, before=None) -> int:
        """One draw per row of ``data``, calling ``before(i)`` ahead of draw ``i`` (per-draw state, e.g. a stencil bit).

        Used for the per-draw path, and by passes that change state between
        instances (a stencil mask per light), whatever the profile.
        """
        data = np.ascontiguousarray(data, np.float32).reshape(len(data), 4 * len(self.names))
        if self.instancing:  # instance data are attributes: one single-instance draw per row
            for i in range(len(data)):
                if before is not None:
                    before(i)
                self._upload(data[i : i + 1])
                self._vao(program).render(moderngl.TRIANGLES, vertices=self._count, instances=1)
            return len(data)
        vao = self._vao(program)
        uniforms = self.cache.uniforms(program)
        used = [(16 * j, uniforms[name]) for j, name in enumerate(self.names) if name in uniforms]
        raw = data.tobytes()
        stride = 16 * len(self.names)
        for i in range(len(data)):
            if before is not None:
                before(i)
            base = i * stride
            for offset, uniform in used:
                uniform.write(raw[base + offset : base + offset + 16])
            vao.render(moderngl.TRIANGLES, vertices=self._count)
        return len(data)

    def _upload(self, data: np.ndarray) -> None:
        if data.nbytes > self._capacity:
            for vao in self._vaos.values():
                self.device.release_object(vao)
            self._vaos.clear()
            if self._inst is not None:
                self.device.release_object(self._inst)
            self._capacity = max(data.nbytes, 2 * self._capacity)
            self._inst = self.device.buffer(bytes(self._capacity))
        self._inst.write(data.tobytes())

    def _vao(self, program: moderngl.Program) -> moderngl.VertexArray:
        vao = self._vaos.get(program.glo)
        if vao is None:
            content = [(self._vbo, "3f", "a_position")]
            if self.instancing:
                if self._inst is None:
                    self._upload(np.zeros((1, 4 * len(self.names)), np.float32))
                fmt = " ".join("4f" if name in program else "16x" for name in self.names)
                content.append((self._inst, fmt + "/i", *(n for n in self.names if n in program)))
            vao = self._vaos[program.glo] = self.device.vertex_array(program, content, index_buffer=self._ibo, index_element_size=4)
        return vao


