"""Allocating a compiled graph on the device and executing it, with per-pass timing.

Timing modes of :func:`execute`:

``off``
    no synchronisation (normal rendering).
``query``
    GL timer queries around each pass: accurate on real GPUs.
``finish``
    ``glFinish`` before and after each pass and a wall clock in between.
    On llvmpipe timer queries do not cover rasterisation (it happens in
    worker threads at flush time), so this is the only honest per-pass
    number there; the extra synchronisation makes the whole frame slower,
    so it is for benchmarks only. ``auto`` picks ``finish`` on software
    renderers and ``query`` elsewhere.

The frame's *CPU time* (timing ``off``) is the CPU time of the calling thread
while it issues the passes (``time.thread_time``): Python plus the driver's
front end, not rasterisation, which llvmpipe does in its worker threads
(it may also stall the caller when its queue fills, so this is a lower
bound of the submission cost, not a wall time).
"""

from __future__ import annotations

import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any

import moderngl
import numpy as np

from passkit.core.gpu.device import Device, is_software_renderer
from passkit.core.output.image import to_8bit
from passkit.resources import Encoding, format_info
from passkit.drawstate import DEFAULT_STATE, DrawState
from passkit.core.gpu.geometry import SceneGeometry, attach_variants
from passkit.core.graph.compile import CompiledGraph, PassNode
from passkit.core.graph.programs import has_variants, program_source, variant_program_source
from passkit.core.gpu.invalidate import Invalidator  # load/store actions applied around each pass (docs/loadstore.md)
from passkit.model import CameraMatrices, Scene, Texture
from passkit.errors import PasskitError


class GraphResources:
    """The GL objects of one compiled graph: aliased targets, framebuffers, programs."""

    def __init__(self, graph: CompiledGraph, device: Device):
        self.graph = graph
        self.device = device
        self.objects: dict[str, Any] = {}
        for names in graph.slots:
            r = graph.resources[names[0]]
            owner = r.decl.creator or "graph"
            obj = device.render_target(owner, r.name, r.decl.format, r.size, sampled=r.sampled)
            for name in names:
                self.objects[name] = obj
        self.framebuffers: dict[tuple[str, str], moderngl.Framebuffer] = {}
        self.programs: dict[tuple[str, str], moderngl.Program] = {}
        self._queries: dict[tuple, moderngl.Query] = {}
        self._samplers: dict[str, moderngl.Sampler] = {}
        self._pbos: dict[str, list] = {}  # resource -> [pixel buffer, pixel buffer, next index]
        self.narrowed: set[moderngl.Framebuffer] = set()  # framebuffers a pass left drawing into part of (PassContext.use)
        language_caps = dict(device.profile.caps)
        for node in graph.passes:
            for fb, (color, depth) in node.framebuffers.items():
                fbo = self.framebuffers[node.name, fb] = device.framebuffer(
                    node.name, fb, [self.objects[c] for c in color], self.objects[depth] if depth else None
                )
                if depth and depth in node.depth_tests and depth not in node.writes:
                    fbo.depth_mask = False  # attached for testing only (depth_writes=False): clears and draws keep it
            for name in node.programs:
                vs, fs = program_source(node, name).translate("glsl_330", language_caps, pass_name=node.name, profile=device.profile.name)
                self.programs[node.name, name] = device.program(node.name, name, vs, fs)
                if has_variants(node, name):  # each variant compiled on first use by SceneGeometry.draw
                    attach_variants(self.programs[node.name, name], lambda defines, node=node, name=name: self.variant_program(node, name, defines), f"pass '{node.name}'")

        self.invalidator = Invalidator(graph, device, self.framebuffers, self.objects)

    def compare_sampler(self, pass_name: str, resource: str) -> moderngl.Sampler:
        """The depth-compare sampler of ``resource`` (created once; the device checks shadow_samplers)."""
        sampler = self._samplers.get(resource)
        if sampler is None:
            sampler = self._samplers[resource] = self.device.compare_sampler(pass_name, resource, self.objects[resource])
        return sampler

    def variant_program(self, node: PassNode, name: str, defines: dict) -> moderngl.Program:
        """Compile a variant of a mesh program (``SceneGeometry`` caches it per set of defines)."""
        caps = dict(self.device.profile.caps)
        vs, fs = variant_program_source(node, name, defines).translate("glsl_330", caps, pass_name=node.name, profile=self.device.profile.name)
        label = " ".join(f"{k}" if v == 1 else f"{k}={v}" for k, v in sorted(defines.items()) if not k.startswith("MAT_") or k == "MAT_TEXTURES")
        return self.device.program(node.name, f"{name} ({label})", vs, fs)

    def query(self, key: tuple, **kind) -> moderngl.Query:
        """A GL query object, created once per key and reused (moderngl cannot release queries)."""
        q = self._queries.get(key)
        if q is None:
            q = self._queries[key] = self.device.gl.query(**kind)
        return q

    def read_later(self, name: str) -> "Readback":
        """Start reading a colour resource into a pixel buffer object; :meth:`Readback.pixels` waits for it.

        On a GPU the copy runs while the next frame is issued (two buffers per
        resource, used in turn: collect a read-back before the next-but-one
        frame's). Depth resources are read at once.
        """
        r = self.graph.resources.get(name)
        if r is None:
            raise PasskitError(f"unknown resource '{name}'")
        f = format_info(r.decl.format)
        if f.depth:
            return Readback(pixels=self.read(name), dtype="f4")
        w, h = r.size
        ring = self._pbos.get(name)
        if ring is None:
            size = w * h * f.components * {"f1": 1, "f2": 2, "f4": 4}[f.dtype]
            ring = self._pbos[name] = [self.device.buffer(bytes(size)), self.device.buffer(bytes(size)), 0]
        buf = ring[ring[2]]
        ring[2] = 1 - ring[2]
        self.objects[name].read_into(buf)
        return Readback(buffer=buf, shape=(h, w, f.components), dtype=f.dtype)

    def read(self, name: str) -> np.ndarray:
        """A resource's pixels as (H, W, C) float32, top row first (image order)."""
        r = self.graph.resources.get(name)
        if r is None:
            raise PasskitError(f"unknown resource '{name}'")
        f = format_info(r.decl.format)
        obj = self.objects[name]
        w, h = r.size
        if f.depth:
            if isinstance(obj, moderngl.Texture):
                raw = obj.read()
            else:
                fbo = self.device.gl.framebuffer(depth_attachment=obj)
                raw = fbo.read(components=1, attachment=-1, dtype="f4")
                fbo.release()
            pixels = np.frombuffer(raw, np.float32).reshape(h, w, 1)
        else:
            pixels = _unpack(obj.read(), (h, w, f.components), f.dtype)
        return np.ascontiguousarray(pixels[::-1])


_DTYPES = {"f1": np.uint8, "f2": np.float16, "f4": np.float32}


def _unpack(raw: bytes, shape: tuple[int, int, int], dtype: str) -> np.ndarray:
    """GL texel bytes -> (H, W, C) float32, bottom row first (``rgba8``: divided by 255)."""
    pixels = np.frombuffer(raw, _DTYPES[dtype]).reshape(shape)
    return pixels.astype(np.float32) / 255.0 if dtype == "f1" else pixels.astype(np.float32)


class Readback:
    """A read-back in flight (:meth:`GraphResources.read_later`), or one already done."""

    def __init__(self, buffer: moderngl.Buffer | None = None, shape=None, dtype: str = "f1", pixels: np.ndarray | None = None):
        self._buffer, self._shape, self._dtype, self._pixels = buffer, shape, dtype, pixels
        self._bytes = b""

    def pixels(self) -> np.ndarray:
        """(H, W, C) float32, top row first; waits for the copy the first time."""
        if self._pixels is None:
            self._pixels = np.ascontiguousarray(_unpack(self._raw(), self._shape, self._dtype)[::-1])
        return self._pixels

    def pixels8(self) -> np.ndarray:
        """(H, W, C) uint8 of an ``rgba8`` target, top row first: the stored bytes, without the float round trip.

        ``to_8bit(pixels())`` gives the same values; a display file written from these skips two conversions.
        """
        if self._dtype != "f1":
            raise ValueError("pixels8: the read-back is not an 8-bit unorm target")
        if self._buffer is None and not self._bytes:  # read at once (Readback(pixels=...))
            return to_8bit(self.pixels())
        return np.frombuffer(self._raw(), np.uint8).reshape(self._shape)[::-1]

    def _raw(self) -> bytes:
        """The texel bytes, bottom row first (the copy waited for, and kept, once)."""
        if self._buffer is not None:
            self._bytes, self._buffer = self._buffer.read(), None
        return self._bytes


class PassContext:
    """What ``Pass.execute`` receives: its allocated GL objects, settings, camera and geometry."""

    def __init__(self, node: PassNode, resources: GraphResources, geometry: SceneGeometry, scene: Scene, counters: dict | None = None, frame_data: dict | None = None):
        self.node = node
        self._frame_data = frame_data if frame_data is not None else {}
        self._counters = counters
        self._compare_units: set[int] = set()
        self._res = resources
        self.geometry = geometry
        self.scene = scene
        self.device = resources.device
        self.gl: moderngl.Context = resources.device.gl
        self.profile = resources.device.profile
        self.settings = resources.graph.settings
        self.stencil = resources.device.stencil

    @property
    def pass_name(self) -> str:
        return self.node.name

    @property
    def software_rasterizer(self) -> bool:
        """Whether the frame is drawn by a CPU rasteriser (llvmpipe), not a GPU: for a pass choosing
        between methods that draw the same pixels at different costs (``lpp.stencil = auto``)."""
        return self.device.software

    @contextmanager
    def count(self, name: str):
        """Count the samples the draws in this block write (an occlusion query), when counting.

        Counting frames (``execute(..., count=True)``, used by benchmarks) add the
        total to ``FrameReport.counters[pass][name]``; other frames pay nothing.
        """
        if self._counters is None:
            yield
            return
        query = self._res.query(("samples", self.node.name, name), samples=True)
        with query:
            yield
        bucket = self._counters.setdefault(self.node.name, {})
        bucket[name] = bucket.get(name, 0) + query.samples

    def publish(self, name: str, value) -> None:
        """Set this frame's value of ``name`` (declared with ``builder.publish`` in ``setup``)."""
        if name not in self.node.publishes:
            raise PasskitError(f"pass '{self.node.name}' publishes frame data '{name}' without declaring it in setup")
        self._frame_data[name] = value

    def consume(self, name: str):
        """This frame's value of ``name`` (declared with ``builder.consume``); ``None`` when an optional one is absent."""
        if name not in self.node.consumes:
            raise PasskitError(f"pass '{self.node.name}' consumes frame data '{name}' without declaring it in setup")
        return self._frame_data.get(name)

    def texture(self, name: str):
        if name not in self.node.touches():
            raise PasskitError(f"pass '{self.node.name}' uses resource '{name}' without declaring it in setup")
        return self._res.objects[name]

    def framebuffer(self, name: str) -> moderngl.Framebuffer:
        return self._res.framebuffers[self.node.name, name]

    def program(self, name: str) -> moderngl.Program:
        return self._res.programs[self.node.name, name]

    def size(self, name: str) -> tuple[int, int]:
        return self._res.graph.resources[name].size

    def state(self, state: DrawState | None = None, **fields) -> None:
        """Declare the draw state of the pass's next draws: ``state`` (default: :data:`~passkit.drawstate.DEFAULT_STATE`)
        with ``fields`` replaced (``ctx.state(depth_test="<=", blend=("one", "one"))``). Lasts until the next
        call or the end of the pass."""
        tracker = self._res.device.state
        declared = state or DEFAULT_STATE
        tracker.declare(tracker.with_fields(declared, fields) if fields else declared)

    def encoding(self, name: str) -> Encoding:
        """How resource ``name`` stores its values (its creator's declaration): multiply by ``.decode``."""
        if name not in self.node.touches():
            raise PasskitError(f"pass '{self.node.name}' uses resource '{name}' without declaring it in setup")
        return self._res.graph.resources[name].decl.encoding

    def set(self, program: moderngl.Program, name: str, value) -> None:
        """Write ``value`` (a number, sequence or array, as float32) to uniform ``name``, if the program uses it.

        GLSL compilers drop unused uniforms, so a pass can set what its variants may not read.
        """
        uniform = self.geometry.cache.uniforms(program).get(name)
        if uniform is not None:
            uniform.write(np.asarray(value, np.float32).tobytes())

    def bind(self, program: moderngl.Program, sampler: str, resource: str, unit: int, *, filter: str = "linear") -> None:
        """Bind resource ``resource`` to texture ``unit`` and point ``sampler`` at it.

        ``filter="nearest"`` for 1:1 reads (G-buffer, light buffer at the same size):
        exact texels, and on llvmpipe a half-float nearest tap costs about 1/2.5 of a bilinear one.
        A program that declares ``float <sampler>_decode`` gets the resource's decode factor
        (:meth:`encoding`) there.
        """
        _sample(program, sampler, self.texture(resource), unit, filter)
        decode = sampler + "_decode"
        if decode in program:
            program[decode].value = self.encoding(resource).decode

    def bind_compare(self, program: moderngl.Program, sampler: str, resource: str, unit: int) -> None:
        """Bind a depth resource through a depth-compare sampler (GL_LINEAR: 2x2 PCF) on ``unit``."""
        self._res.compare_sampler(self.node.name, resource).use(unit)
        self._compare_units.add(unit)
        if sampler in program:
            program[sampler].value = unit

    def view_projection(self, aspect: float) -> tuple[np.ndarray, np.ndarray]:
        cam = self.scene.camera
        return cam.view, cam.projection(aspect)

    # -- plugin API 1.2: GL reached only through the context ---------------------------------
    def camera(self) -> CameraMatrices:
        """The frame camera's matrices for the back buffer's aspect (the one every pass draws with)."""
        w, h = self.profile.backbuffer
        view, proj = self.view_projection(w / h)
        return CameraMatrices(view, proj)

    def _fbo(self, name: str) -> moderngl.Framebuffer:
        fbo = self._res.framebuffers.get((self.node.name, name))
        if fbo is None:
            raise PasskitError(f"pass '{self.node.name}' uses framebuffer '{name}' without declaring it in setup")
        return fbo

    def use(self, framebuffer: str, viewport: tuple[int, int, int, int] | None = None) -> None:
        """Draw into a declared framebuffer from now on, in ``viewport`` (x, y, width, height pixels; default: all of it)."""
        self._use(self._fbo(framebuffer), viewport)

    def _use(self, fbo: moderngl.Framebuffer, viewport) -> None:
        narrowed = self._res.narrowed  # framebuffers left with a viewport smaller than themselves
        if viewport is not None:
            fbo.viewport = tuple(viewport)
            narrowed.add(fbo)
        elif fbo in narrowed:
            fbo.viewport = (0, 0, *fbo.size)
            narrowed.discard(fbo)
        fbo.use()

    def clear(self, framebuffer: str, *, color: tuple[float, float, float, float] | None = None, depth: float | None = None, stencil: int | None = None) -> None:
        """Draw into ``framebuffer`` (all of it, as :meth:`use`) and clear what is named.

        ``color``: (r, g, b, a) every colour attachment is set to; ``depth``: the depth attachment's value
        (when the framebuffer writes depth: one declared ``depth_writes=False`` keeps its contents);
        ``stencil``: the stencil bits' value. What is not named keeps its contents.
        """
        fbo = self._fbo(framebuffer)
        self._use(fbo, None)
        if color is not None or depth is not None:
            # moderngl clears what the framebuffer's masks let through: mask what is not named, for the clear only
            kept_colors = fbo.color_mask if color is None and fbo.color_attachments else None
            kept_depth = depth is None and fbo.depth_mask
            if kept_colors is not None:
                fbo.color_mask = (False,) * 4 if len(fbo.color_attachments) == 1 else tuple((False,) * 4 for _ in fbo.color_attachments)
            if kept_depth:
                fbo.depth_mask = False
            r, g, b, a = color if color is not None else (0.0, 0.0, 0.0, 0.0)
            fbo.clear(r, g, b, a, depth=1.0 if depth is None else depth)
            if kept_colors is not None:
                fbo.color_mask = kept_colors
            if kept_depth:
                fbo.depth_mask = True
        if stencil is not None:
            self.stencil.clear(fbo, stencil)

    def set_matrix(self, program: moderngl.Program, name: str, matrix: np.ndarray) -> None:
        """Write a ``mat4`` (a (4, 4) column-vector matrix) or a ``mat4[N]`` ((N, 4, 4)) uniform, if the program uses it."""
        uniform = self.geometry.cache.uniforms(program).get(name)
        if uniform is not None:
            m = np.asarray(matrix, np.float32)
            uniform.write((m.T if m.ndim == 2 else np.swapaxes(m, -1, -2)).tobytes())  # tobytes: C order, so column-major

    def uniforms(self, program: moderngl.Program, **values: Any) -> None:
        """:meth:`set` for each keyword: ``ctx.uniforms(prog, u_bias=2.0, u_tint=(1, 0.5, 0))``."""
        uniforms = self.geometry.cache.uniforms(program)
        for name, value in values.items():
            uniform = uniforms.get(name)
            if uniform is not None:
                uniform.write(np.asarray(value, np.float32).tobytes())

    def bind_texture(self, program: moderngl.Program, sampler: str, texture: Texture, unit: int, *, wrap: tuple[str, str] = ("repeat", "repeat"), filter: str = "linear") -> None:
        """Bind an image the pass loaded (a :class:`passkit.model.Texture`; uploaded once per ``wrap``) to ``sampler`` on ``unit``."""
        _sample(program, sampler, self.geometry.texture(texture, wrap), unit, filter)

    def draw_fullscreen(self, program: moderngl.Program, rect: tuple[int, int, int, int] | None = None) -> None:
        """One full-screen triangle with ``program`` (``fullscreen.vert``) into the framebuffer in use.

        ``rect`` (x, y, width, height pixels from the bottom left): only the pixels inside it are
        drawn (a scissor, so ``v_uv`` is what the whole triangle gives there); the rest keeps its contents.
        """
        if rect is None:
            self.geometry.fullscreen(program)
            return
        if rect[2] <= 0 or rect[3] <= 0:
            return
        fbo = self.device.gl.fbo
        fbo.scissor = tuple(rect)
        try:
            self.geometry.fullscreen(program)
        finally:
            fbo.scissor = None


def _sample(program: moderngl.Program, sampler: str, texture: moderngl.Texture, unit: int, filter: str) -> None:
    """``texture`` on ``unit`` with ``filter`` (``nearest``, else linear), and ``sampler`` pointed at it when the program uses it."""
    mode = moderngl.NEAREST if filter == "nearest" else moderngl.LINEAR
    texture.filter = (mode, mode)
    texture.use(unit)
    if sampler in program:
        program[sampler].value = unit


@dataclass
class FrameReport:
    """Per-pass milliseconds, frame milliseconds and CPU milliseconds of one frame.

    ``passes``: each pass's wall time under ``finish`` or ``query`` timing.
    ``passes_cpu``: with timing ``off``, each pass's CPU time on the issuing thread
    (Python plus the driver's front end: on llvmpipe vertex shading and binning
    too), the part of the frame the rasteriser threads may wait for.
    ``passes_work``: with timing ``finish``, each pass's CPU time summed over every
    thread of the process (on llvmpipe the rasteriser threads too): the pass's work
    on a CPU rasteriser, which other load on the machine moves far less than its
    wall time.
    """

    timing: str
    passes: dict[str, float] = field(default_factory=dict)
    passes_cpu: dict[str, float] = field(default_factory=dict)
    passes_work: dict[str, float] = field(default_factory=dict)
    frame_ms: float = 0.0
    cpu_ms: float = 0.0
    counters: dict[str, dict[str, int]] = field(default_factory=dict)

    def as_dict(self) -> dict[str, Any]:
        return {"timing": self.timing, "passes_ms": self.passes, "passes_cpu_ms": self.passes_cpu, "passes_work_ms": self.passes_work, "frame_ms": self.frame_ms, "cpu_ms": self.cpu_ms, "counters": self.counters}


def resolve_timing(mode: str, gl: moderngl.Context) -> str:
    if mode == "auto":
        return "finish" if is_software_renderer(gl) else "query"
    if mode not in ("off", "finish", "query"):
        raise PasskitError(f"unknown timing mode '{mode}' (off, finish, query, auto)")
    return mode


def execute(graph: CompiledGraph, resources: GraphResources, geometry: SceneGeometry, scene: Scene, timing: str = "off", count: bool = False) -> FrameReport:
    """Run every pass of ``graph`` once; the back buffer holds the image afterwards.

    ``count`` turns on the passes' sample counters (:meth:`PassContext.count`).
    """
    gl = resources.device.gl
    timing = resolve_timing(timing, gl)
    report = FrameReport(timing)
    counters = report.counters if count else None
    queries: list[tuple[str, moderngl.Query]] = []
    frame_data: dict = {}  # the per-frame blackboard: ctx.publish / ctx.consume, empty each frame
    gl.finish()
    start = time.perf_counter()
    cpu_start = time.thread_time()
    geometry.frame(scene)
    state = resources.device.state
    state.sync()
    for node in graph.passes:
        state.begin_pass()
        ctx = PassContext(node, resources, geometry, scene, counters, frame_data)
        if timing == "finish":
            gl.finish()
            t0, w0 = time.perf_counter(), time.process_time()
            _run(node, ctx)
            gl.finish()
            report.passes[node.name] = (time.perf_counter() - t0) * 1e3
            report.passes_work[node.name] = (time.process_time() - w0) * 1e3
        elif timing == "query":
            query = resources.query(("time", node.name), time=True)
            with query:
                _run(node, ctx)
            queries.append((node.name, query))
        else:
            t0 = time.thread_time()
            _run(node, ctx)
            report.passes_cpu[node.name] = (time.thread_time() - t0) * 1e3
    state.begin_pass()  # the frame leaves the default state behind
    cpu = time.thread_time() - cpu_start
    gl.finish()
    end = time.perf_counter()
    for name, query in queries:
        report.passes[name] = query.elapsed / 1e6
    report.frame_ms = (end - start) * 1e3
    report.cpu_ms = cpu * 1e3 if timing == "off" else float("nan")
    return report


def _run(node: PassNode, ctx: PassContext) -> None:
    try:
        ctx._res.invalidator.begin(node.name)
        node.execute(ctx)
        for unit in ctx._compare_units:  # a sampler object left bound would turn later plain reads into compares
            ctx.gl.clear_samplers(unit, unit + 1)
        ctx._res.invalidator.end(node.name)
    except PasskitError:
        raise
    except moderngl.Error as err:
        raise PasskitError(f"pass '{node.name}' failed: {err}") from err
