"""Timing frames: ``passkit bench`` (one prepared time code) and ``passkit bench --animated`` (the sequence loop).

Timings are for benchmarks, never asserted in tests; compare variants in one
run, as ratios (llvmpipe drifts 20-40% between runs; README, "Timing").
"""

from __future__ import annotations

import json
import statistics
import tempfile
import time as _time
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Sequence

import moderngl
from pxr import Usd

from passkit.core.output import image
from passkit.core.gpu.frame import FrameReport
from passkit.resources import BACKBUFFER
from passkit.core.registry import Registry
from passkit.core.renderer import Session
from passkit.core.output.writer import FrameWriter
from passkit.errors import PasskitError


@contextmanager
def _draws_stubbed():
    """Replace ``VertexArray.render`` with a no-op: what is left of a frame is Python and GL state calls."""
    real = moderngl.VertexArray.render
    moderngl.VertexArray.render = lambda self, *args, **kwargs: None
    try:
        yield
    finally:
        moderngl.VertexArray.render = real


def bench(
    scene_path: str,
    *,
    profile: str | None = None,
    pipeline: str | None = None,
    camera: str | None = None,
    frames: int = 100,
    warmup: int = 5,
    overrides: dict[str, Any] | None = None,
    registry: Registry | None = None,
    trace: str | None = None,
) -> dict[str, Any]:
    """Time ``frames`` frames of one time code.

    Four loops over the same prepared frame (extraction is not part of it):

    * per-pass medians with per-pass ``finish`` timing (``auto``: timer queries on GPUs);
    * unsynchronised frames: median frame ms, p5/p95, fps, and ``cpu_ms``, the
      issuing thread's CPU time (Python plus the driver's front end), also per
      pass (``passes_cpu_ms``), and ``work_ms``, the process's CPU time per frame
      over every thread (on llvmpipe the rasteriser threads too: the frame's work,
      which other load moves far less than its wall time; per pass under finish
      timing, ``passes_work_ms``);
    * the same frames with every draw call stubbed out: ``python_ms``, what the
      frame costs in Python and GL state calls alone;
    * one counting frame: the passes' sample counters (``counters``).

    ``trace``: also write a Chrome trace (trace-event JSON, ``chrome://tracing``
    or Perfetto) of one more frame with ``finish`` timing, one complete
    (``"ph": "X"``) event per executed pass, to that file (atomically).
    """
    session = Session(scene_path, profile, pipeline, camera, dict(overrides or {}), registry)
    graph = session.compile()
    session.prepare(graph)
    try:
        scene = session.scene_at(session.default_time())
        for _ in range(warmup):
            session.draw(graph, scene)
        per_pass: dict[str, list[float]] = {}
        per_pass_work: dict[str, list[float]] = {}
        timing = "finish"
        for _ in range(frames):
            rep = session.draw(graph, scene, timing="auto")
            timing = rep.timing
            for name, ms in rep.passes.items():
                per_pass.setdefault(name, []).append(ms)
            for name, ms in rep.passes_work.items():
                per_pass_work.setdefault(name, []).append(ms)
        frame_ms, cpu_ms, per_pass_cpu = [], [], {}
        work_start = _time.process_time()
        for _ in range(frames):
            rep = session.draw(graph, scene)
            frame_ms.append(rep.frame_ms)
            cpu_ms.append(rep.cpu_ms)
            for name, ms in rep.passes_cpu.items():
                per_pass_cpu.setdefault(name, []).append(ms)
        work_ms = (_time.process_time() - work_start) * 1e3 / frames
        with _draws_stubbed():
            python_ms = [session.draw(graph, scene).cpu_ms for _ in range(frames)]
        counters = session.draw(graph, scene, count=True).counters
        if trace:
            start_us = _time.perf_counter() * 1e6
            image.write_text_atomic(str(trace), json.dumps(chrome_trace(session.draw(graph, scene, timing="finish"), start_us, session, scene_path), indent=1))
    finally:
        session.close()
    med = statistics.median(frame_ms)
    q = statistics.quantiles(frame_ms, n=20) if len(frame_ms) >= 2 else [med, med]
    return {
        **_what(session, scene_path, overrides),
        "frames": frames,
        "triangles": scene.triangle_count,
        "lights": len(scene.lights),
        "timing": timing,
        "passes_ms": {name: statistics.median(v) for name, v in per_pass.items()},
        "passes_cpu_ms": {name: statistics.median(v) for name, v in per_pass_cpu.items()},
        "passes_work_ms": {name: statistics.median(v) for name, v in per_pass_work.items()},
        "frame_ms": med,
        "frame_ms_p5": q[0],
        "frame_ms_p95": q[-1],
        "fps": 1000.0 / med if med > 0 else float("inf"),
        "cpu_ms": statistics.median(cpu_ms),
        "work_ms": work_ms,
        "python_ms": statistics.median(python_ms),
        "counters": counters,
        "render_target_bytes": graph.total_bytes,
        "renderer": session_renderer(),
    }


def _what(session: Session, scene_path: str, overrides: dict[str, Any] | None) -> dict[str, Any]:
    """What a benchmark measured: stage, profile, pipeline and the settings it overrode."""
    return {"scene": str(scene_path), "profile": session.profile.name, "pipeline": session.pipeline.name, "settings": dict(overrides or {})}


def chrome_trace(report: FrameReport, start_us: float, session: Session, scene_path: str) -> dict[str, Any]:
    """One frame's passes as Chrome trace events (``ts``/``dur`` in microseconds).

    ``execute`` reports each pass's duration, not its start: the passes are laid
    out back to back in execution order from ``start_us`` (the gaps between them
    are the ``glFinish`` of an idle queue, microseconds).
    """
    events: list[dict[str, Any]] = [
        {"name": "process_name", "ph": "M", "pid": 1, "tid": 1, "args": {"name": f"passkit {session.pipeline.name} / {session.profile.name}"}},
        {"name": "thread_name", "ph": "M", "pid": 1, "tid": 1, "args": {"name": f"{report.timing} timing, {session_renderer()}"}},
    ]
    ts = start_us
    for index, (name, ms) in enumerate(report.passes.items()):
        dur = ms * 1e3
        events.append({"name": name, "cat": "pass", "ph": "X", "ts": ts, "dur": dur, "pid": 1, "tid": 1, "args": {"index": index, "ms": ms}})
        ts += dur
    return {
        "traceEvents": events,
        "displayTimeUnit": "ms",
        "otherData": {"scene": str(scene_path), "pipeline": session.pipeline.name, "profile": session.profile.name, "timing": report.timing, "frame_ms": report.frame_ms},
    }


def session_renderer() -> str:
    from passkit.core.gpu.device import gl_context

    return gl_context().info.get("GL_RENDERER", "?")


def bench_animated(
    scene_path: str,
    *,
    times: Sequence[float] | None = None,
    profile: str | None = None,
    pipeline: str | None = None,
    camera: str | None = None,
    write: bool = False,
    overrides: dict[str, Any] | None = None,
    registry: Registry | None = None,
) -> dict[str, Any]:
    """Time the sequence loop over ``times`` (default: the stage's time range), as ``passkit render --frames`` runs it.

    Per frame: the stage modifiers (``modifiers_ms``; each one's in
    ``modifier_ms``, the ``physics`` modifier's also as ``physics_ms``, 0
    when it does not run), the scene sync
    (``sync_ms``), the frame's passes until the GPU is done (``draw_ms``),
    and collecting the back buffer (``readback_ms``: the pixel-buffer copy
    started after the frame, collected after the next one is issued); with
    ``write``, PNGs on the writer thread into a temporary folder. The first
    frame (the one full extraction, shader compilation) is reported apart
    (``first_frame_ms``); medians and ``fps`` are over the others (wall
    clock of the whole loop); ``frame_ms_median`` is the median of the
    frames' own wall times (the static ``bench``'s ``frame_ms`` is a median
    too: compare those two on a machine whose load varies). ``gl_objects`` is the device's live GL object
    count after the first and after the last frame.
    """
    session = Session(scene_path, profile, pipeline, camera, dict(overrides or {}), registry)
    graph = session.compile()
    session.prepare(graph)
    codes = [Usd.TimeCode(t) for t in times] if times else _time_range(session)
    if len(codes) < 2:
        session.close()
        raise PasskitError(f"{scene_path}: an animated bench needs at least 2 time codes (the stage has no time range: give --frames A:B)")
    rows: list[dict[str, float]] = []
    counts: list[int] = []
    full = 0
    folder = tempfile.TemporaryDirectory(prefix="passkit-bench-") if write else None
    try:
        with FrameWriter() as writer:
            pending = None
            start = first_end = 0.0
            for index, code in enumerate(codes):
                t0 = _time.perf_counter()
                if index == 0:
                    start = t0
                scene = session.scene_at(code)
                t1 = _time.perf_counter()
                session.draw(graph, scene)
                t2 = _time.perf_counter()
                readback = session.read_later(BACKBUFFER)
                collect = 0.0
                if pending is not None:
                    c0 = _time.perf_counter()
                    pixels = pending.pixels()
                    collect = (_time.perf_counter() - c0) * 1e3
                    if folder is not None:
                        target = str(Path(folder.name) / f"f{index:05d}.png")
                        writer.put(lambda target=target, pixels=pixels: image.write_display(target, pixels[..., :3], {}, fast=True))
                pending = readback
                full += bool(session.sync.stats.full)
                rows.append({
                    "modifiers_ms": session.modifiers_ms, "sync_ms": session.sync.stats.ms, "draw_ms": (t2 - t1) * 1e3, "readback_ms": collect,
                    "wall_ms": (_time.perf_counter() - t0) * 1e3,
                    "uploads": session._geometry.uploads, "each": dict(session.modifier_ms),
                })
                if index == 0:
                    first_end = _time.perf_counter()
                    counts.append(sum(session._device.live_objects().values()))
            pending.pixels()
        end = _time.perf_counter()
        counts.append(sum(session._device.live_objects().values()))
    finally:
        session.close()
        if folder is not None:
            folder.cleanup()
    steady = rows[1:]
    med = {key: statistics.median(r[key] for r in steady) for key in ("modifiers_ms", "sync_ms", "draw_ms", "readback_ms")}
    names = sorted({name for r in steady for name in r["each"]})
    each = {name: statistics.median(r["each"].get(name, 0.0) for r in steady) for name in names}
    frames = len(codes) - 1
    loop_s = end - first_end
    return {
        **_what(session, scene_path, overrides),
        "frames": frames,
        "time_codes": [codes[0].GetValue(), codes[-1].GetValue()],
        "write": write,
        "first_frame_ms": (first_end - start) * 1e3,
        **med,
        "modifier_ms": each,
        "physics_ms": each.get("physics", 0.0),
        "frame_ms": loop_s * 1e3 / frames,
        "frame_ms_median": statistics.median(r["wall_ms"] for r in steady),
        "fps": frames / loop_s if loop_s > 0 else float("inf"),
        "full_extractions": full,
        "uploads_per_frame": statistics.mean(r["uploads"] for r in steady),
        "gl_objects": {"first": counts[0], "last": counts[-1]},
        "renderer": session_renderer(),
    }


def _time_range(session: Session) -> list[Usd.TimeCode]:
    stage = session.stage
    if not stage.HasAuthoredTimeCodeRange():
        return []
    start, end = stage.GetStartTimeCode(), stage.GetEndTimeCode()
    return [Usd.TimeCode(start + i) for i in range(int(end - start) + 1)]
