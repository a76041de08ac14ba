"""One frame, as data: stage -> modifiers -> scene -> profile -> graph -> device -> image.

:class:`Session` holds what stays the same over a frame range (registry,
stage, profile, settings, compiled graph, GL allocation); :func:`render`
and :func:`bench` are the two ways to drive it. ``passkit check`` stops
after :meth:`Session.compile`, before any GL work.
"""

from __future__ import annotations

import logging
import math
import re
import threading
import time as _time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Sequence

from pxr import Usd

from passkit.core.output import image

from passkit import display
from passkit.core.gpu.device import Device
from passkit.resources import format_info
from passkit.core.gpu.frame import FrameReport, GraphResources, execute
from passkit.core.gpu.geometry import SceneGeometry
from passkit.core.graph.compile import CompiledGraph, compile_graph
from passkit.resources import BACKBUFFER
from passkit.hdr import LDR_RANGE, SCENE, has_linear_hdr, scene_format
from passkit.core.scene.modifiers import apply_modifiers
from passkit.core.registry import Registry, build_registry
from passkit.core.config.profile import Profile
from passkit.core.scene.camera import stage_cameras
from passkit.model import Camera
from passkit.core.scene.sync import SceneSync
from passkit.textures import TextureCache
from passkit.core.config.settings import Settings, resolve_settings
from passkit.core.scene.stage_file import open_stage, read_render_settings, usd_diagnostics
from passkit.core.output.writer import FrameWriter
from passkit.errors import CapabilityError, Interrupted, PasskitError, Terminated

log = logging.getLogger("passkit")

DEFAULT_PROFILE = "iphone4s"
DEFAULT_PIPELINE = "forward"


@dataclass
class RenderResult:
    outputs: list[str]
    reports: list[FrameReport]
    graph: CompiledGraph

    @property
    def report(self) -> FrameReport:
        return self.reports[-1]


@dataclass
class Session:
    """A stage opened for rendering under one profile and pipeline.

    ``profile_ref`` is a profile name, a TOML path or a resolved :class:`Profile`;
    ``stage`` an already opened stage of ``scene_path`` to render (sessions that
    share it share its session layer: the stage modifiers' edits).
    ``camera`` is a camera prim path, or a :class:`passkit.model.Camera` to render
    through instead of any camera of the stage (nothing is authored on the stage or
    its session layer; ``passkit.core.scene.camera.framing_camera`` makes free
    cameras about the scene bounds). A Camera may be replaced between frames.
    """

    scene_path: str
    profile_ref: str | Profile | None = None
    pipeline_name: str | None = None
    camera: str | Camera | None = None
    overrides: dict[str, Any] = field(default_factory=dict)
    registry: Registry | None = None
    stage: Usd.Stage | None = None

    def _pipeline(self):
        """``--pipeline``, else the stage's ``passkit:pipeline``, else the profile's, else forward; an unknown
        name is an error naming where it came from."""
        if self.pipeline_name:
            name, source = self.pipeline_name, None
        elif self.info.pipeline:
            name, source = self.info.pipeline, f"passkit:pipeline on {self.info.prim_path} of {self.scene_path}"
        elif self.profile.pipeline:
            name, source = self.profile.pipeline, f"the pipeline of profile '{self.profile.name}'"
        else:
            name, source = DEFAULT_PIPELINE, None
        try:
            return self.registry.pipeline(name)
        except PasskitError as err:
            raise PasskitError(f"{err} (from {source})" if source else str(err)) from None

    def __post_init__(self):
        self.registry = self.registry or build_registry()
        self.usd_seen: set[str] = set()  # OpenUSD's diagnostics already given as passkit lines (usd_diagnostics)
        if self.stage is None:
            self.stage = open_stage(self.scene_path, self.usd_seen)
        self._thread = threading.get_ident()
        with usd_diagnostics(self.scene_path, self.usd_seen):
            self.info = read_render_settings(self.stage)
        self.profile = self._profile()
        self.pipeline = self._pipeline()
        self.settings = self._settings()
        self._camera_path: str | None = None
        self._camera_chosen = False
        self._resources: GraphResources | None = None
        self._geometry: SceneGeometry | None = None
        self._device: Device | None = None
        self.textures = TextureCache(int(self.profile.caps["max_texture_size"]))  # each file read once per session
        self.sync: SceneSync | None = None  # created at the first frame (it listens to the stage from then on)
        self.modifiers_ms = 0.0  # the last frame's stage modifiers
        self.modifier_ms: dict[str, float] = {}  # and each one's share, by name

    def _profile(self) -> Profile:
        ref = self.profile_ref or self.info.profile or DEFAULT_PROFILE
        profile = ref if isinstance(ref, Profile) else self.registry.profiles.resolve(ref)
        if self.info.resolution:
            bw, bh = profile.backbuffer
            iw, ih = profile.internal
            w, h = self.info.resolution
            profile = profile.with_resolution((w, h), (max(1, round(w * iw / bw)), max(1, round(h * ih / bh))))
        return profile

    def _settings(self) -> Settings:
        layers = [
            (f"pipeline '{self.pipeline.name}'", self.pipeline.settings),
            (f"profile {self.profile.path or self.profile.name}", self.profile.settings),
            (f"{self.scene_path}: {self.info.prim_path}", self.info.settings),
            ("--set", self.overrides),
        ]
        return resolve_settings(self.registry.declared_settings(), layers)

    # -- compile (no GL) ---------------------------------------------------------------
    def compile(self, outputs: Sequence[str] = ()) -> CompiledGraph:
        return compile_graph(self.pipeline, self.registry.passes, self.profile, self.settings, tuple(outputs), self.registry.typed)

    # -- frames ------------------------------------------------------------------------
    def default_time(self) -> Usd.TimeCode:
        """The time rendered when none is asked for: the stage's ``startTimeCode`` (0.0 when none is authored;
        time samples clamp to the first), as usdrecord records it (``UsdAppUtils.framesArgs``). USD's
        ``Usd.TimeCode.Default()`` is only rendered when asked for (``--default-time``, ``render(default_time=True)``)."""
        return Usd.TimeCode(self.stage.GetStartTimeCode())

    def _same_thread(self, what: str) -> None:
        """A session (its stage, sync and GL objects) belongs to the thread that made it: one session per thread."""
        here = threading.get_ident()
        if here != self._thread:
            raise PasskitError(
                f"{self.scene_path}: Session.{what} called from thread {here}; this session belongs to thread {self._thread} "
                "(one session per thread that made it; render in parallel with processes)"
            )

    def prepare(self, graph: CompiledGraph) -> None:
        self._same_thread("prepare")
        self._device = Device(self.profile)
        self._resources = GraphResources(graph, self._device)
        self._geometry = SceneGeometry(
            self._device, cull_back_faces=bool(self.settings["scene.cull_back_faces"]), frustum_culling=bool(self.settings["scene.frustum_culling"]),
        )

    def camera_path(self, time: Usd.TimeCode) -> str | None:
        """The camera rendered through, chosen once (at the first frame's ``time``).

        ``--camera`` (:attr:`camera`), else the render settings' camera, else the stage's
        only camera (:func:`passkit.core.scene.camera.stage_cameras`; one info line names
        it), else None: the default camera framing the scene bounds. An explicit
        :class:`Camera` reads no camera from the stage: None.
        """
        if not self._camera_chosen:
            if isinstance(self.camera, Camera):
                self._camera_path = None
            else:
                self._camera_path = self.camera or self.info.camera or self._only_camera(time)
            self._camera_chosen = True
        return self._camera_path

    def _only_camera(self, time: Usd.TimeCode) -> str | None:
        found = stage_cameras(self.stage, time)
        if len(found) == 1:
            log.info("%s: rendering through %s, the stage's only camera (no --camera, no render settings camera)", self.scene_path, found[0])
            return found[0]
        if found:
            log.info("%s: %d cameras and no --camera or render settings camera: rendering through the default framing camera (name one with --camera)", self.scene_path, len(found))
        return None

    def scene_at(self, time: Usd.TimeCode):
        """The scene at ``time``: the stage modifiers, then the scene sync (extracted once, updated after),
        seen through :attr:`camera` when that is a :class:`Camera`."""
        self._same_thread("scene_at")
        with usd_diagnostics(self.scene_path, self.usd_seen):  # OpenUSD's diagnostics while reading: passkit lines
            start = _time.perf_counter()
            self.modifier_ms = {}
            apply_modifiers(self.stage, self.registry.modifiers.values(), time, self.settings, self.modifier_ms)
            self.modifiers_ms = (_time.perf_counter() - start) * 1e3
            if self.sync is None:
                self.sync = SceneSync(self.stage, self.camera_path(time), self.textures, self.settings["scene.default_light"], self.settings["scene.tessellation"])
            scene = self.sync.scene_at(time)
        return replace(scene, camera=self.camera) if isinstance(self.camera, Camera) else scene

    def take_scene(self, other: "Session") -> bool:
        """Take over ``other``'s extracted scene (its sync and texture cache) when this session would extract the
        same one: the same stage object, camera argument, ``scene.default_light``, ``scene.tessellation`` and texture size limit. True when
        taken (``other`` keeps no sync; close it as usual). A session with other settings or another pipeline then
        starts without extracting the stage again (``passkit view`` does this when a setting changes)."""
        self._same_thread("take_scene")
        same = (
            other.sync is not None and self.sync is None and other.stage is self.stage
            and _camera_key(other.camera) == _camera_key(self.camera)
            and all(other.settings[key] == self.settings[key] for key in ("scene.default_light", "scene.tessellation"))
            and other.profile.caps["max_texture_size"] == self.profile.caps["max_texture_size"]
        )
        if same:
            self.sync, self.textures, other.sync = other.sync, other.textures, None
            self._camera_path, self._camera_chosen = other._camera_path, other._camera_chosen
        return same

    def draw(self, graph: CompiledGraph, scene, timing: str = "off", count: bool = False) -> FrameReport:
        self._same_thread("draw")
        return execute(graph, self._resources, self._geometry, scene, timing, count)

    def read(self, name: str):
        return self._resources.read(name)

    def read_later(self, name: str):
        """A :class:`passkit.core.gpu.frame.Readback` of ``name`` (its pixels when asked; see ``GraphResources.read_later``)."""
        return self._resources.read_later(name)

    def close(self) -> None:
        if self.sync is not None:
            self.sync.close()
            self.sync = None
        if self._device is not None:
            self._device.release()
            self._device = None


def _camera_key(camera: str | Camera | None) -> str | None:
    """What a session's camera argument means for extraction: a prim path read from the stage, or none read."""
    return None if isinstance(camera, Camera) else camera or ""


def output_paths(output: str, times: Sequence[float | None]) -> list[str]:
    """Expand ``#`` (zero-padded to 4) or a printf ``%0Nd`` pattern with each frame number."""
    has_hash, has_printf = "#" in output, "%" in output
    if len(times) > 1 and not (has_hash or has_printf):
        raise PasskitError(f"output '{output}': a frame range needs '#' or '%04d' in the file name")
    out = []
    for t in times:
        frame = 0 if t is None or math.isnan(t) else int(round(t))
        if has_printf:
            try:
                name = output % frame
            except (TypeError, ValueError):
                raise PasskitError(f"output '{output}': bad frame pattern (use %04d or #)") from None
        elif has_hash:
            name = re.sub(r"#+", lambda m: f"{frame:0{len(m.group()) if len(m.group()) > 1 else 4}d}", output, count=1)
        else:
            name = output
        out.append(name)
    return out


def _check_output(path: str, profile: Profile) -> str:
    kind = image.kind_of(path)
    if kind == "exr" and not has_linear_hdr(profile):
        raise CapabilityError.refuse(
            profile=profile.name, pass_name="output", resource=SCENE, capability="color_half_float",
            detail=f"a linear .exr needs a float scene target; this profile's is rgba8 range-encoded to {LDR_RANGE:g} (write .png)",
        )
    return kind


def render(
    scene_path: str,
    output: str | None = None,
    *,
    profile: str | None = None,
    pipeline: str | None = None,
    camera: str | Camera | None = None,
    times: Sequence[float] | None = None,
    aovs: Sequence[str] = (),
    overrides: dict[str, Any] | None = None,
    progress=None,
    registry: Registry | None = None,
    save_modified: str | None = None,
    default_time: bool = False,
) -> RenderResult:
    """Render ``scene_path`` to ``output`` (default: ``<stem>.png`` in the current folder).

    ``times`` are USD time codes (None: the stage's ``startTimeCode``, 0.0 when
    none is authored, as usdrecord does); ``default_time``: render USD's
    ``Usd.TimeCode.Default()`` instead (usdrecord's ``--defaultTime``; not with ``times``). ``camera``: a camera prim path, or a
    :class:`passkit.model.Camera` to render through (:class:`Session`). Returns the written paths and each
    frame's :class:`FrameReport`. Files appear atomically or not at all.

    ``save_modified``: after the last frame, the composed stage including the
    session layer (the stage modifiers' edits at every rendered time code) is
    exported, flattened, to that file (atomically; never the input file).
    """
    _check_save_modified(scene_path, save_modified)
    if default_time and times:
        raise PasskitError(f"{scene_path}: default_time renders USD's default time code alone; leave out times")
    session = Session(scene_path, profile, pipeline, camera, dict(overrides or {}), registry)
    output = output or str(Path(scene_path).with_suffix(".png").name)
    kind = _check_output(output, session.profile)
    outputs = [*aovs, *([SCENE] if kind == "exr" else [])]
    graph = session.compile(list(dict.fromkeys(outputs)))
    if default_time:
        time_codes = [Usd.TimeCode.Default()]
    else:
        time_codes = [Usd.TimeCode(t) for t in times] if times else [session.default_time()]
    paths = output_paths(output, [None if tc.IsDefault() else tc.GetValue() for tc in time_codes])
    session.prepare(graph)
    reports = []
    writer = FrameWriter()
    try:
        try:
            with writer:
                pending = None  # the previous frame: its back buffer still being read back
                for index, (tc, path) in enumerate(zip(time_codes, paths)):
                    scene = session.scene_at(tc)
                    reports.append(session.draw(graph, scene))
                    meta = {
                        "passkit:profile": session.profile.name,
                        "passkit:pipeline": session.pipeline.name,
                        "passkit:scene": str(scene_path),
                        "passkit:time": "default" if tc.IsDefault() else f"{tc.GetValue():g}",
                    }
                    frame = _FrameFiles(session, graph, scene, path, kind, list(aovs), meta, fast=len(time_codes) > 1)
                    if pending is not None:  # frame N is written while frame N + 1 is on its way
                        writer.put(pending.collect())
                        if progress:
                            progress(index, len(time_codes))
                    pending = frame
                writer.put(pending.collect())
            if progress:
                progress(len(time_codes), len(time_codes))
        except (KeyboardInterrupt, Terminated) as stop:  # the writer finished what it had queued: every file is whole
            name, code = ("SIGTERM", 143) if isinstance(stop, Terminated) else ("SIGINT", 130)
            raise Interrupted(f"{name}: stopped after {writer.written} of {len(time_codes)} frames written", exit_code=code, frames_written=writer.written) from None
        if save_modified:
            export_modified(session.stage, save_modified)
    finally:
        session.close()
    if save_modified:
        paths = [*paths, str(save_modified)]
    return RenderResult(paths, reports, graph)


def _check_save_modified(scene_path: str, target: str | None) -> None:
    if not target:
        return
    if not str(target).lower().endswith((".usd", ".usda", ".usdc")):
        raise PasskitError(f"--save-modified {target}: expected a .usd, .usda or .usdc file name")
    src, dst = Path(scene_path).resolve(), Path(target).resolve()
    if src == dst or (dst.exists() and src.exists() and dst.samefile(src)):
        raise PasskitError(f"--save-modified {target}: that is the input stage; input files are never edited")


def export_modified(stage: Usd.Stage, target: str) -> None:
    """Export ``stage`` flattened, session layer included, to ``target`` (temporary name, then rename)."""
    used = {Path(layer.realPath).resolve() for layer in stage.GetUsedLayers() if layer.realPath}
    if Path(target).resolve() in used:
        raise PasskitError(f"--save-modified {target}: that is one of the stage's input layers; input files are never edited")
    with image.atomic_path(str(target)) as tmp:
        if not stage.Export(tmp, addSourceFileComment=False):
            raise PasskitError(f"--save-modified {target}: USD could not export the stage")


class _FrameFiles:
    """One frame's files: what the next frame would overwrite is read at once (on the render thread),
    the back buffer through a pixel buffer; :meth:`collect` (render thread) returns the write job (writer thread).

    An EXR gets the raw AOV layers; a display image gets the back buffer and each AOV through its view
    (``fast``: frame sequences' PNGs encoded for speed, :data:`passkit.core.output.image.FAST_PNG`).
    """

    def __init__(self, session: Session, graph: CompiledGraph, scene, path: str, kind: str, aovs: list[str], meta: dict[str, str], fast: bool = False):
        self.path, self.kind, self.meta, self.fast = path, kind, meta, fast
        self.size = session.profile.backbuffer
        if kind == "exr":
            radiance = session.read(SCENE)[..., :3] / scene_format(session.profile)[1]
            self.layers = {"": radiance, **{name: session.read(name) for name in aovs}}
            self.full = tuple(name for name in aovs if format_info(graph.resources[name].decl.format).dtype == "f4")
            return
        self.back = session.read_later(BACKBUFFER)
        self.views = []
        for name in aovs:
            decl = graph.resources[name].decl
            info = display.ViewInfo.of(decl.format, session.profile, scene)
            self.views.append((image.sibling(path, name), display.apply(decl.view, session.read(name), info, pass_name=decl.creator or "graph", resource=name)))

    def collect(self):
        """Wait for the back buffer's pixels; the job that writes the files."""
        if self.kind == "exr":
            return lambda: image.write_exr(self.path, self.layers, self.size, self.meta, full_float=self.full)
        rgb = self.back.pixels8()[..., :3]

        def write() -> None:
            image.write_display(self.path, rgb, self.meta, fast=self.fast)
            for target, pixels in self.views:
                image.write_display(target, pixels, self.meta, fast=self.fast)

        return write
