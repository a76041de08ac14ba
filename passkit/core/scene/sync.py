"""Scene sync: a stage's :class:`Scene` kept in step with time, extracted once and updated where it can change.

A sequence of frames must not re-extract the stage every frame (re-triangulate
every mesh, re-read every material, upload everything again). The sync
extracts once, then per time code updates only what can have changed, the
way Hydra's change tracking does:

* **Time-varying** inputs, found once per extraction with
  ``Usd.Attribute.ValueMightBeTimeVarying()`` and
  ``UsdGeom.Xformable.TransformMightBeTimeVarying()`` over a prim and its
  ancestors: a moving rigid mesh gets a new matrix, a skinned mesh a new
  joint palette (its influences are not read again), a mesh whose points,
  normals, primvars, flags or materials are animated is read again (its
  triangles are reused when its geometry did not change), an animated light
  or camera is read again.
* **Edits**, by the stage modifiers in the session layer or by anyone else,
  arrive as ``Usd.Notice.ObjectsChanged``: an edited ``xformOp`` moves the
  prims below it, an edited attribute re-reads its prim, an edited material
  re-reads the meshes bound to it, an edited SkelAnimation re-poses the
  meshes of its skeletons.
* Anything structural (a prim added, removed, activated or deactivated, a
  visibility or purpose change, an animated PointInstancer, a nested
  instancer's or an environment prim's change, a prim the extraction skipped
  becoming relevant) extracts the stage again, reusing the triangles of
  every prim whose geometry did not change (:class:`GeometryMemo`).

Unchanged meshes stay the same :class:`Mesh` objects from frame to frame;
a changed one is a new object that shares the arrays that did not change, so
the GPU side (:class:`passkit.core.gpu.geometry.SceneGeometry`) re-uploads only
what is new. Every frame's :class:`Scene` is what :func:`extract_scene` would
return at that time code (the tests compare them image by image).
"""

from __future__ import annotations

import bisect
import math
import time as _time
from dataclasses import dataclass, replace

import numpy as np
from pxr import Sdf, Tf, Usd, UsdGeom, UsdLux, UsdShade, UsdSkel

from .camera import authored_camera, default_camera
from .default_light import apply_default_light
from .extract import GeometryMemo, Source, Extractor, Warnings, mesh_bounds
from .lights import extract_light
from passkit.model import Camera, Light, Mesh, Scene
from passkit.stage import prim_and_ancestors, transform_might_vary
from passkit.textures import TextureCache

#: property names that move a prim (and everything below it)
_XFORM = "xformOpOrder"
#: properties whose change makes the sync extract the stage again
_STRUCTURAL = ("visibility", "purpose", "proxyPrim")


def _moves(name: str) -> bool:
    return name == _XFORM or name.startswith("xformOp:")




def _attributes_vary(prim: Usd.Prim) -> bool:
    """Any attribute but the transform and visibility might change over time."""
    return any(a.ValueMightBeTimeVarying() for a in prim.GetAttributes() if not _moves(a.GetName()) and a.GetName() not in _STRUCTURAL)


def _subtree_varies(prim: Usd.Prim) -> bool:
    return any(_attributes_vary(p) for p in Usd.PrimRange(prim))


def _visibility_varies(prim: Usd.Prim) -> bool:
    return any(p.IsA(UsdGeom.Imageable) and UsdGeom.Imageable(p).GetVisibilityAttr().ValueMightBeTimeVarying() for p in prim_and_ancestors(prim))


@dataclass(eq=False)
class _Record:
    """One drawn mesh, where it came from and what of it can change over time."""

    source: Source
    mesh: Mesh
    moves: bool = False  # its world matrix (or an instance's) might change
    reshapes: bool = False  # its own attributes might change: read again, tessellated again
    restyles: bool = False  # its materials' (or shadow proxy's) attributes might: read again, triangles reused
    reposes: bool = False  # skinned, and its skeleton's animation might change: a new palette
    rebuilds: bool = False  # a prototype of an animated PointInstancer: the stage is extracted again every frame
    flickers: bool = False  # its visibility might change: checked every frame
    materials: frozenset = frozenset()  # material prim paths its parts read

    @property
    def prims(self) -> list[Usd.Prim]:
        return self.source.members if self.source.kind == "native" else [self.source.instancer or self.source.prim]


@dataclass
class SyncStats:
    """What the last :meth:`SceneSync.scene_at` did (counts of meshes and lights touched)."""

    full: bool = False  # the stage was extracted (again)
    reread: int = 0  # meshes read again
    retessellated: int = 0  # of those, meshes tessellated again (the others reused their triangles)
    moved: int = 0  # meshes that got new matrices
    reposed: int = 0  # skinned meshes that got a new palette
    lights: int = 0  # lights read again
    ms: float = 0.0


class _Changes:
    """The ``ObjectsChanged`` notices since the last frame: changed property names per prim path."""

    def __init__(self):
        self.props: dict[Sdf.Path, set[str]] = {}
        self.resynced: set[Sdf.Path] = set()
        self.structural = False

    def add(self, notice) -> None:
        for path in notice.GetResyncedPaths():
            if path.IsPropertyPath():  # a property spec added or removed
                self.props.setdefault(path.GetPrimPath(), set()).add(path.name)
            else:  # a prim added, removed, (de)activated or recomposed
                self.resynced.add(path)
                self.structural = True
        for path in notice.GetChangedInfoOnlyPaths():  # a value or time sample set on an existing spec
            if not notice.HasChangedFields(path):
                continue  # an empty ``over`` came or went (a modifier's first edit of a prim): nothing composed changed
            if path.IsPropertyPath():
                self.props.setdefault(path.GetPrimPath(), set()).add(path.name)
            elif path.IsAbsoluteRootPath():
                self.structural = True
            else:
                self.props.setdefault(path, set()).add("")  # prim metadata (a new over, a kind, ...)

    def stale(self) -> set[Sdf.Path]:
        """Roots of the subtrees whose tessellated geometry may be out of date."""
        edited = {path for path, names in self.props.items() if names - {""} and not all(_moves(n) for n in names - {""})}
        return edited | self.resynced


class _PathIndex:
    """Record indices by prim path, queried by subtree: the records at or below a path, or at or above it."""

    def __init__(self):
        self.by_path: dict[str, set[int]] = {}
        self._sorted: list[str] | None = None

    def add(self, path, record: int) -> None:
        self.by_path.setdefault(str(path), set()).add(record)
        self._sorted = None

    def at_or_below(self, path: Sdf.Path) -> set[int]:
        if self._sorted is None:
            self._sorted = sorted(self.by_path)
        key = str(path)
        if key == "/":
            return set().union(*self.by_path.values()) if self.by_path else set()
        out: set[int] = set()
        # prim names are [A-Za-z0-9_]: a path's descendants sort right after it, before any sibling
        for name in self._sorted[bisect.bisect_left(self._sorted, key):]:
            if name != key and not name.startswith(key + "/"):
                break
            out |= self.by_path[name]
        return out

    def at_or_above(self, path: Sdf.Path) -> set[int]:
        out: set[int] = set()
        while path and path != Sdf.Path.absoluteRootPath:
            out |= self.by_path.get(str(path), set())
            path = path.GetParentPath()
        return out


class _RecordIndex:
    """Where each record's prims, materials and shadow proxy are (built once per extraction)."""

    def __init__(self, records: list[_Record]):
        self.owners, self.materials, self.proxies = _PathIndex(), _PathIndex(), _PathIndex()
        self.owned: list[set[Sdf.Path]] = []
        for i, record in enumerate(records):
            owned = {p.GetPath() for p in record.prims}
            self.owned.append(owned)
            for path in owned:
                self.owners.add(path, i)
            for path in record.materials:
                self.materials.add(path, i)
            if record.mesh.shadow_proxy is not None:
                self.proxies.add(record.mesh.shadow_proxy.path, i)


class _Plan:
    """What the notices of one frame ask of each record and light."""

    def __init__(self):
        self.moved: set[int] = set()
        self.reshaped: set[int] = set()
        self.restyled: set[int] = set()
        self.lights: set[int] = set()
        self.repose = False
        self.camera = False


class SceneSync:
    """One stage's scene over time: :meth:`scene_at` per time code; :meth:`close` when done.

    ``camera_path``, ``textures``, ``default_light`` and ``tessellation`` as for
    :func:`passkit.core.scene.extract.extract_scene`. The sync listens to the
    stage's ``ObjectsChanged`` notices from its creation on; the stage
    modifiers run before each :meth:`scene_at`, so their edits are seen.
    """

    def __init__(self, stage: Usd.Stage, camera_path: str | None = None, textures: TextureCache | None = None, default_light: str = "auto", tessellation: str = "fine"):
        self.stage = stage
        self.tessellation = tessellation
        self.camera_path = str(camera_path) if camera_path else None
        self.textures = textures if textures is not None else TextureCache()
        self.default_light = default_light
        self.stats = SyncStats()
        self._warn = Warnings()
        self._memo = GeometryMemo()
        self._changes = _Changes()
        self._listener = Tf.Notice.Register(Usd.Notice.ObjectsChanged, self._notice, stage)
        self._ex: Extractor | None = None
        self._records: list[_Record] = []
        self._record_index: _RecordIndex | None = None
        self._lights: list[tuple[Usd.Prim, Light]] = []
        self._light_index = _PathIndex()  # light indices by prim path (built with each extraction)
        self._light_varies: list[bool] = []
        self._watched: list[Usd.Prim] = []  # hidden subtrees and lights whose visibility might change
        self._camera: Camera | None = None
        self._camera_varies = False
        self._environment_varies = False

    def close(self) -> None:
        """Stop listening to the stage."""
        if self._listener is not None:
            self._listener.Revoke()
            self._listener = None

    def _notice(self, notice, sender) -> None:
        self._changes.add(notice)

    # -- frames --------------------------------------------------------------------------
    def scene_at(self, time) -> Scene:
        """The scene at ``time`` (a ``Usd.TimeCode`` or a number)."""
        if not isinstance(time, Usd.TimeCode):
            time = Usd.TimeCode(float(time))
        start = _time.perf_counter()
        changes, self._changes = self._changes, _Changes()
        self.stats = SyncStats()
        tessellated = self._ex.tessellated if self._ex is not None else 0
        plan = self._plan(changes) if self._ex is not None else None
        if plan is None or not self._update(time, plan):
            self._extract(time, changes)
            tessellated = 0
        self.stats.retessellated = self._ex.tessellated - tessellated
        scene = self._scene(time)
        self.stats.ms = (_time.perf_counter() - start) * 1e3
        return scene

    # -- full extraction -------------------------------------------------------------------
    def _extract(self, time, changes: _Changes) -> None:
        """Extract the stage, reusing the triangles of prims whose geometry did not change."""
        self._memo.drop_under(changes.stale())
        for record in self._records:
            if record.reshapes:
                self._memo.drop(str(record.source.prim.GetPath()))
        self.stats.full = True
        ex = self._ex = Extractor(self.stage, time, self.textures, self._warn, self._memo, self.tessellation)
        if self.camera_path:
            self._camera = authored_camera(self.stage, self.camera_path, ex.to_world, ex.mpu, time)
        ex.run()
        ex.finish_environment()
        self._records = [self._record(mesh, source) for mesh, source in zip(ex.meshes, ex.sources)]
        self._record_index = None
        self._lights = list(zip(ex.light_prims, ex.lights))
        self._light_index = _PathIndex()
        for i, prim in enumerate(ex.light_prims):
            self._light_index.add(prim.GetPath(), i)
        self._light_varies = [transform_might_vary(p) or _attributes_vary(p) for p in ex.light_prims]
        self._watched = [p for p in [*ex.hidden, *ex.light_prims] if _visibility_varies(p)]
        self._camera_varies = bool(self.camera_path) and self._camera_prim_varies()
        self._environment_varies = any(_attributes_vary(p) for p in ex.environment)

    def _record(self, mesh: Mesh, source: Source) -> _Record:
        materials = frozenset(p.material.path for p in mesh.parts if p.material.path)
        record = _Record(source, mesh, materials=materials)
        if source.kind == "native":
            record.moves = any(transform_might_vary(m) for m in source.members)
            record.reshapes = any(_attributes_vary(m) for m in source.members)
        elif source.kind == "proto":  # an animated PointInstancer is extracted again (see the module doc)
            record.rebuilds = transform_might_vary(source.instancer) or _attributes_vary(source.instancer)
            record.reshapes = _attributes_vary(source.prim)
        else:
            record.moves = transform_might_vary(source.prim)
            record.reshapes = _attributes_vary(source.prim)
            if mesh.skin is not None:
                skel = self.stage.GetPrimAtPath(mesh.skin.skeleton)
                anim = UsdSkel.BindingAPI(skel).GetAnimationSource()
                record.reposes = bool(skel) and (_attributes_vary(skel) or transform_might_vary(skel) or bool(anim) and _attributes_vary(anim))
            proxy = mesh.shadow_proxy
            record.restyles = proxy is not None and _attributes_vary(self.stage.GetPrimAtPath(proxy.path))
        record.restyles = record.restyles or any(_subtree_varies(p) for p in map(self.stage.GetPrimAtPath, materials) if p)
        record.flickers = any(_visibility_varies(p) for p in record.prims)
        record.mesh = self._flag(record, mesh)
        return record

    @staticmethod
    def _flag(record: _Record, mesh: Mesh) -> Mesh:
        """Mark a mesh that can change as animated (caster merging leaves it out)."""
        if (record.moves or record.reshapes or record.reposes or record.rebuilds) and not mesh.animated:
            mesh = replace(mesh, animated=True)
        return mesh

    def _camera_prim_varies(self) -> bool:
        prim = self.stage.GetPrimAtPath(self.camera_path)
        return bool(prim) and (transform_might_vary(prim) or _attributes_vary(prim))

    # -- incremental update ---------------------------------------------------------------
    def _plan(self, changes: _Changes) -> _Plan | None:
        """What this frame's notices ask of the records; None when only a full extraction will do."""
        if changes.structural:
            return None
        plan = _Plan()
        camera = Sdf.Path(self.camera_path) if self.camera_path else None
        for path, names in changes.props.items():
            prim = self.stage.GetPrimAtPath(path)
            if not prim or "" in names or names & set(_STRUCTURAL):
                return None
            if prim.IsA(UsdSkel.Animation) or prim.IsA(UsdSkel.Skeleton):
                plan.repose = True
                if prim.IsA(UsdSkel.Animation):
                    continue
            moves = all(_moves(n) for n in names)
            known = False
            if camera is not None and camera.HasPrefix(path):
                plan.camera = known = True
            index = self._index()
            owners = index.owners.at_or_below(path)
            for i in owners:
                known = True
                if moves:
                    plan.moved.add(i)
                elif path in index.owned[i]:
                    plan.reshaped.add(i)
                else:
                    return None  # an ancestor's other attribute (an inherited primvar, a binding): extract again
            styled = (index.materials.at_or_below(path) | index.materials.at_or_above(path) | index.proxies.at_or_below(path)) - owners
            if styled:
                plan.restyled |= styled
                known = True
            lit = self._light_index.at_or_below(path)  # the lights at or below the edited prim
            if lit:
                plan.lights |= lit
                known = True
            if not known and self._matters(prim):
                return None
        return plan

    def _index(self) -> "_RecordIndex":
        if self._record_index is None:
            self._record_index = _RecordIndex(self._records)
        return self._record_index

    @staticmethod
    def _matters(prim: Usd.Prim) -> bool:
        """Whether an edited prim the records do not know could change the image (then: extract again)."""
        return (
            prim.IsA(UsdGeom.Gprim) or prim.IsA(UsdGeom.PointInstancer) or prim.HasAPI(UsdLux.LightAPI)
            or prim.IsA(UsdShade.Material) or prim.IsA(UsdShade.Shader) or prim.IsA(UsdGeom.Camera)
            or prim.HasAttribute("passkit:sh:ambient") or prim.HasAttribute("passkit:glossinessOverride")
        )

    def _update(self, time, plan: _Plan) -> bool:
        """Bring the records to ``time``; False when only a full extraction can (see the module doc)."""
        if self._environment_varies:
            return False
        for i, record in enumerate(self._records):
            if record.source.kind != "mesh" and (record.reshapes or i in plan.reshaped or i in plan.restyled):
                return False  # instancers and native-instance groups with new content
            if record.source.kind == "proto" and (record.rebuilds or i in plan.moved):
                return False
        ex = self._ex
        ex.set_time(time)
        if any(UsdGeom.Imageable(p).ComputeVisibility(time) != UsdGeom.Tokens.invisible for p in self._watched if not p.HasAPI(UsdLux.LightAPI)):
            return False  # a hidden subtree appears
        if any(UsdGeom.Imageable(p).ComputeVisibility(time) == UsdGeom.Tokens.invisible for p in self._watched if p.HasAPI(UsdLux.LightAPI)):
            return False  # a light disappears
        for i, record in enumerate(self._records):
            if record.flickers and any(UsdGeom.Imageable(p).ComputeVisibility(time) == UsdGeom.Tokens.invisible for p in record.prims):
                return False  # a drawn mesh disappears
            reshape = record.reshapes or i in plan.reshaped
            if reshape or record.restyles or i in plan.restyled:
                if not self._reread(record, reshape):
                    return False
            elif record.mesh.skin is not None and (record.reposes or plan.repose or i in plan.moved):
                self._repose(record)
            elif record.moves or i in plan.moved:
                if not record.moves:  # moved by an edit (a modifier): animated from now on, out of the static caster merge
                    record.moves = True
                self._move(record)
                record.mesh = self._flag(record, record.mesh)
        for i, (prim, _) in enumerate(self._lights):
            if self._light_varies[i] or i in plan.lights:
                fresh = extract_light(prim, ex.world(prim), ex.mpu, time, ex.light_warn)
                if fresh is None:
                    return False
                self._lights[i] = (prim, fresh)
                self.stats.lights += 1
        if self.camera_path and (self._camera_varies or plan.camera):
            self._camera = authored_camera(self.stage, self.camera_path, ex.to_world, ex.mpu, time)
        return True

    def _reread(self, record: _Record, reshape: bool) -> bool:
        """Read a mesh again: a new Mesh, its triangles reused unless ``reshape`` (its own attributes changed).

        Arrays that come out equal to the previous version's (a held time sample) are
        the previous version's, so the GPU copy keeps its buffers.
        """
        prim = record.source.prim
        if reshape:
            self._memo.drop(str(prim.GetPath()))
        fresh = self._ex.drawn_mesh(prim, record.source.tessellate)
        if fresh is None:
            return False  # it no longer draws anything: the scene changes shape
        record.mesh = self._flag(record, _keep_arrays(record.mesh, fresh))
        self._record_index = None  # its materials or shadow proxy may be others now
        self.stats.reread += 1
        return True

    def _repose(self, record: _Record) -> None:
        mesh = record.mesh
        posed = self._ex.skinning.repose(str(record.source.prim.GetPath()), mesh.skin)
        if posed is None:
            return
        palette, world = posed
        if np.array_equal(palette, mesh.skin.palette) and np.array_equal(world, mesh.world):
            return
        record.mesh = replace(mesh, skin=replace(mesh.skin, palette=palette), world=world)
        self.stats.reposed += 1

    def _move(self, record: _Record) -> None:
        mesh, ex = record.mesh, self._ex
        if record.source.kind == "native":
            instances = np.array([ex.world(m) for m in record.source.members])
            if not np.array_equal(instances, mesh.instances):
                record.mesh = replace(mesh, instances=instances)
                self.stats.moved += 1
            return
        world = ex.world(record.source.prim)
        proxy = mesh.shadow_proxy
        if proxy is not None:
            proxy_world = ex.world(self.stage.GetPrimAtPath(proxy.path))
            proxy = proxy if np.array_equal(proxy_world, proxy.world) else replace(proxy, world=proxy_world)
        if not np.array_equal(world, mesh.world) or proxy is not mesh.shadow_proxy:
            record.mesh = replace(mesh, world=world, shadow_proxy=proxy)
            self.stats.moved += 1

    # -- the frame's scene ---------------------------------------------------------------
    def _scene(self, time) -> Scene:
        ex = self._ex
        meshes = [r.mesh for r in self._records]
        lights = [light for _, light in self._lights]
        bounds = mesh_bounds(meshes)
        camera = self._camera if self.camera_path else default_camera(bounds if meshes else None)
        ambient = np.zeros(3, np.float32)
        for light in lights:
            if light.kind == "dome":
                ambient = ambient + light.color
        scene = Scene(
            source=self.stage.GetRootLayer().identifier,
            time=math.nan if time.IsDefault() else float(time.GetValue()),
            meshes=meshes,
            lights=lights,
            camera=camera,
            ambient=ambient.astype(np.float32),
            bounds=bounds,
            sh=None if ex.sh is None else ex.sh.astype(np.float32),
            glossiness_override=ex.glossiness_override,
        )
        apply_default_light(scene, self.default_light)
        return scene


def _keep_arrays(old: Mesh, new: Mesh) -> Mesh:
    """``new`` with ``old``'s arrays wherever they hold the same values (vertex data and part triangles)."""
    same = {}
    for name in ("positions", "normals", "uvs", "colors", "tangents", "point_indices"):
        a, b = getattr(old, name), getattr(new, name)
        if a is not None and b is not None and a.shape == b.shape and np.array_equal(a, b):
            same[name] = a
    if len(same) < sum(getattr(new, n) is not None for n in ("positions", "normals", "uvs", "colors", "tangents", "point_indices")):
        return new  # the vertex data changed: a new upload whatever the triangles
    parts = new.parts
    if len(old.parts) == len(new.parts) and all(a.indices.shape == b.indices.shape and np.array_equal(a.indices, b.indices) for a, b in zip(old.parts, new.parts)):
        parts = [replace(b, indices=a.indices) for a, b in zip(old.parts, new.parts)]
    return replace(new, parts=parts, **same)
