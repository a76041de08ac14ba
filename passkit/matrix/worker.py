"""Rendering cells in a long-lived process: one GL context, stages and compiled graphs reused.

A worker receives :class:`CellTask` lists (the frames of one scene, profile,
pipeline and variant) and returns one :class:`CellOutput` per task. It keeps
the stages it opened and the last few prepared sessions (compiled graph and
GL allocation), so the cells that share them pay for them once. Everything
a task needs travels in it (the resolved profile, the reference image's
bytes), and everything it produces comes back as bytes, so the same code
serves local worker processes and Dask workers on other machines.

Each cell starts from an empty session layer: the stage modifiers' edits of
earlier cells never leak into a later one, so a cell's image does not depend
on which worker rendered it or in what order.
"""

from __future__ import annotations

import logging
import threading
import time
from collections import OrderedDict
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from pxr import Usd

from passkit.core.output import image
from passkit.resources import BACKBUFFER
from passkit.core.config.profile import Profile
from passkit.errors import CapabilityError, PasskitError
from passkit.matrix import compare, references
from passkit.matrix.spec import Tolerance

#: Prepared sessions (graph + GL allocation) a worker keeps; stages it keeps open.
KEEP_SESSIONS = 3
KEEP_STAGES = 4


@dataclass
class CellTask:
    """Everything needed to render and judge one cell, picklable."""

    id: str
    scene_path: str  # the file the worker opens
    scene_label: str  # the path as the matrix names it (messages, image metadata)
    profile: Profile
    pipeline: str
    settings: dict[str, Any]
    time: float | None
    tolerance: Tolerance
    session_key: tuple
    reference: bytes | None = None
    reference_label: str | None = None  # the reference's path, for messages
    known: dict | None = None  # an agreement record with this reference (references.record_agreement)
    rerun: int = 0


@dataclass
class CellOutput:
    """What a worker found; the runner turns it into a :class:`~passkit.matrix.results.CellResult`."""

    id: str
    outcome: str  # pass, fail, new, refused, error, flaky
    capability: str | None = None
    message: str = ""
    ms: float | None = None
    size: list[int] | None = None
    image: bytes | None = None
    heatmap: bytes | None = None
    diff: bytes | None = None
    flip_mean: float | None = None
    flip_p99: float | None = None
    abs_fraction: float | None = None
    warnings: list[str] = field(default_factory=list)


class _Collect(logging.Handler):
    """The distinct passkit warnings of one cell."""

    def __init__(self):
        super().__init__(logging.WARNING)
        self.messages: list[str] = []

    def emit(self, record):
        message = record.getMessage()
        if message not in self.messages:
            self.messages.append(message)


class CellRenderer:
    """Renders :class:`CellTask` s in this process (its GL context), reusing stages and sessions."""

    def __init__(self, registry=None):
        from passkit.core.registry import build_registry

        self.registry = registry or build_registry()
        self._stages: OrderedDict[str, Usd.Stage] = OrderedDict()
        self._sessions: OrderedDict[tuple, Any] = OrderedDict()

    # -- caches ------------------------------------------------------------------------
    def _stage(self, path: str) -> Usd.Stage:
        from passkit.core.scene.stage_file import open_stage

        stage = self._stages.pop(path, None) or open_stage(path)
        self._stages[path] = stage
        while len(self._stages) > KEEP_STAGES:
            self._stages.popitem(last=False)
        return stage

    def _session(self, task: CellTask):
        from passkit.core.renderer import Session

        entry = self._sessions.pop(task.session_key, None)
        if entry is None:
            session = Session(task.scene_path, task.profile, task.pipeline, None, dict(task.settings), self.registry, stage=self._stage(task.scene_path))
            graph = session.compile()
            session.prepare(graph)
            entry = (session, graph)
        self._sessions[task.session_key] = entry
        while len(self._sessions) > KEEP_SESSIONS:
            old, _ = self._sessions.popitem(last=False)[1]
            old.close()
        return entry

    def close(self) -> None:
        for session, _ in self._sessions.values():
            session.close()
        self._sessions.clear()
        self._stages.clear()

    # -- cells -------------------------------------------------------------------------
    def _draw(self, task: CellTask) -> np.ndarray:
        """The cell's 8-bit display image (H, W, 3)."""
        session, graph = self._session(task)
        session.stage.GetSessionLayer().Clear()
        when = Usd.TimeCode(task.time) if task.time is not None else session.default_time()
        scene = session.scene_at(when)
        session.draw(graph, scene)
        return image.to_8bit(session.read(BACKBUFFER)[..., :3])

    def run(self, task: CellTask) -> CellOutput:
        """Render and judge ``task``; its passkit warnings go into the output, not to this process's handlers."""
        logger = logging.getLogger("passkit")
        collect = _Collect()
        saved = logger.handlers, logger.propagate, logger.level
        logger.handlers, logger.propagate = [collect], False
        logger.setLevel(min(logger.level or logging.WARNING, logging.WARNING))
        try:
            out = self._run(task)
        finally:
            logger.handlers, logger.propagate = saved[0], saved[1]
            logger.setLevel(saved[2])
        out.warnings = collect.messages
        return out

    def _run(self, task: CellTask) -> CellOutput:
        start = time.perf_counter()
        try:
            pixels = self._draw(task)
        except CapabilityError as err:
            return CellOutput(task.id, "refused", capability=err.capability or None, message=str(err), ms=_ms(start))
        except PasskitError as err:
            return CellOutput(task.id, "error", message=str(err), ms=_ms(start))
        except Exception as err:  # a bug in passkit or a plugin: the cell says so, the run goes on
            return CellOutput(task.id, "error", message=f"internal error: {type(err).__name__}: {err}", ms=_ms(start))
        ms = _ms(start)
        h, w = pixels.shape[:2]
        meta = {"passkit:profile": task.profile.name, "passkit:pipeline": task.pipeline, "passkit:scene": task.scene_label, "passkit:cell": task.id}
        out = CellOutput(task.id, "new", ms=ms, size=[w, h], image=image.encode_display(pixels, meta, fast=True))
        flaky = self._rerun(task, pixels)
        if task.reference is not None:
            self._judge(task, pixels, out)
        if flaky:
            out.outcome, out.message = "flaky", flaky
        return out

    def _rerun(self, task: CellTask, first: np.ndarray) -> str:
        """Render ``task.rerun`` more times; a message when any differs from the first render."""
        for index in range(task.rerun):
            try:
                again = self._draw(task)
            except PasskitError as err:
                return f"render {index + 2} of {task.rerun + 1} failed where the first did not: {err}"
            if again.shape != first.shape or not np.array_equal(again, first):
                changed = np.abs(again.astype(np.int16) - first.astype(np.int16)).max(axis=2) if again.shape == first.shape else None
                detail = f"{int((changed > 0).sum())} pixels, up to {int(changed.max())}/255" if changed is not None else "a different size"
                return f"render {index + 2} of {task.rerun + 1} differs from the first: {detail}"
        return ""

    def _judge(self, task: CellTask, pixels: np.ndarray, out: CellOutput) -> None:
        if self._known(task, pixels, out):
            return
        try:
            reference = image.decode_8bit(task.reference, task.reference_label or "reference")
            cmp = compare.compare(pixels, reference, task.tolerance, what=task.id)
        except PasskitError as err:
            out.outcome, out.message = "error", str(err)
            return
        out.flip_mean, out.flip_p99, out.abs_fraction = cmp.flip_mean, cmp.flip_p99, cmp.abs_fraction
        verdict = cmp.verdict(task.tolerance)
        if not verdict:
            out.outcome = "pass"
            return
        out.outcome, out.message = "fail", f"differs from {task.reference_label}: {verdict}"
        out.heatmap = image.encode_display(compare.heatmap(cmp), {"passkit:cell": task.id, "passkit:image": "FLIP error, magma"}, fast=True)
        out.diff = image.encode_display(compare.difference(cmp), {"passkit:cell": task.id, "passkit:image": f"|result - reference| x {compare.DIFF_GAIN:g}"}, fast=True)


    @staticmethod
    def _known(task: CellTask, pixels: np.ndarray, out: CellOutput) -> bool:
        """Pass on an agreement record made with these very pixels against this very reference file: no FLIP."""
        known = task.known
        if not known or known["abs_threshold"] != task.tolerance.abs_threshold or known["image_sha256"] != references.pixel_digest(pixels):
            return False
        stats = compare.Comparison(known["flip_mean"], known["flip_p99"], known["abs_fraction"], False, None, None)
        if stats.verdict(task.tolerance):
            return False  # a tighter tolerance than at accept time: compare afresh, with heatmaps
        out.outcome = "pass"
        out.flip_mean, out.flip_p99, out.abs_fraction = stats.flip_mean, stats.flip_p99, stats.abs_fraction
        return True


def _ms(start: float) -> float:
    return (time.perf_counter() - start) * 1e3


# ----------------------------------------------------------------------------- process entry points

_renderer: CellRenderer | None = None
_lock = threading.Lock()  # one GL context per process: a worker with several threads renders one cell at a time


def warm_up() -> None:
    """Create this process's renderer (plugins, GL context) before the first cell arrives."""
    global _renderer
    from passkit.core.gpu.device import gl_context

    with _lock:
        if _renderer is None:
            _renderer = CellRenderer()
        gl_context()


def run_group(tasks: list[CellTask]) -> list[CellOutput]:
    """Render ``tasks`` with this process's :class:`CellRenderer` (created on first use)."""
    global _renderer
    with _lock:
        if _renderer is None:
            _renderer = CellRenderer()
        return [_renderer.run(task) for task in tasks]
