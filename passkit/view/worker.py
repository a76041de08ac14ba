"""The render thread of ``passkit view``: the one thread that opens the stage and owns the sessions and the GL context.

passkit's sessions and its GL context belong to the thread that made them
(``docs/reliability.md``), so every USD and GL call of the viewer happens on
this thread. The server hands it :class:`ViewState` snapshots with
:meth:`RenderThread.submit`; a :class:`Latest` mailbox keeps only the newest
(a drag sends dozens; those never started are dropped, and counted), and the
thread renders it when it is free, then hands the result to ``deliver``.

A state whose profile, pipeline, AOV, camera choice or settings differ from
the current session's makes a new :class:`~passkit.core.renderer.Session` on
the same stage, which takes over the extracted scene
(:meth:`~passkit.core.renderer.Session.take_scene`) where it can. The free
camera is an explicit :class:`~passkit.model.Camera` (``framing_camera`` about
the bounds of the first frame's scene); nothing is authored on the stage.
"""

from __future__ import annotations

import json
import logging
import struct
import threading
import time as _time
from concurrent.futures import Future
from dataclasses import dataclass, replace
from typing import Any, Callable

import numpy as np
from pxr import Usd

from passkit import display
from passkit.core.graph.compile import declared_resources
from passkit.core.output.image import to_8bit
from passkit.core.registry import CoreSettings, Registry, build_registry
from passkit.core.renderer import Session
from passkit.core.scene.camera import stage_cameras
from passkit.errors import PasskitError
from passkit.resources import BACKBUFFER
from passkit.core.scene.stage_file import open_stage
from passkit.view.messages import Choices, ViewState

log = logging.getLogger("passkit")


class Latest:
    """A one-slot mailbox: :meth:`put` replaces what waits (counted in ``dropped``); :meth:`take` waits for an item,
    None once closed."""

    def __init__(self):
        self._cond = threading.Condition()
        self._item: Any = None
        self._closed = False
        self.dropped = 0

    def put(self, item: Any) -> None:
        with self._cond:
            if self._item is not None:
                self.dropped += 1
            self._item = item
            self._cond.notify()

    def take(self) -> Any:
        with self._cond:
            while self._item is None and not self._closed:
                self._cond.wait()
            if self._closed:
                return None
            item, self._item = self._item, None
            return item

    def close(self) -> None:
        with self._cond:
            self._closed = True
            self._cond.notify()


@dataclass
class Frame:
    """One rendered frame: ``header`` (JSON: size, time, pass timings) and ``pixels`` (RGBA, 8 bits, top row first)."""

    header: dict[str, Any]
    pixels: bytes
    config: dict[str, Any] | None = None  # the session's settings, AOVs and passes, when they changed

    def message(self) -> bytes:
        """The WebSocket binary message: header length (uint32, little-endian), header JSON (UTF-8), pixels."""
        head = json.dumps(self.header).encode()
        return struct.pack("<I", len(head)) + head + self.pixels


@dataclass
class Refusal:
    """A state that could not be rendered: the one-line error the page shows instead of a frame."""

    message: str
    exit_code: int
    capability: str | None = None
    config: dict[str, Any] | None = None
    seq: int = 0

    def as_dict(self) -> dict[str, Any]:
        return {"type": "error", "message": f"passkit: error: {self.message}", "exit_code": self.exit_code, "capability": self.capability, "seq": self.seq}


@dataclass
class _Request:
    state: ViewState
    seq: int


def setting_rows(session: Session) -> list[dict[str, Any]]:
    """The settings panel: every setting passkit's core, the pipeline's passes and the stage modifiers declare
    (``passkit passes`` lists the same declarations), each once under its first owner, with its resolved value."""
    reg = session.registry
    owners = [(CoreSettings.name, CoreSettings)]
    owners += [(name, reg.passes[name]) for name in session.pipeline.passes if name in reg.passes]
    owners += sorted(reg.modifiers.items())
    rows, seen = [], set()
    for owner_name, owner in owners:
        for s in owner.settings:
            if s.key in seen:
                continue
            seen.add(s.key)
            rows.append({
                "key": s.key, "owner": owner_name, "kind": "text" if s.parse is not None else s.kind.__name__,
                "default": _shown(s.default), "value": _shown(session.settings[s.key]), "origin": session.settings.origin(s.key),
                "doc": s.doc, "minimum": s.minimum, "maximum": s.maximum, "choices": None if s.choices is None else [_shown(c) for c in s.choices],
            })
    return rows


def _shown(value: Any) -> Any:
    """A setting value as the page shows it: JSON scalars as they are, sequences as 'a,b,c' (their --set form)."""
    if isinstance(value, (bool, int, float, str)) or value is None:
        return value
    if isinstance(value, (tuple, list)):
        return ",".join(f"{v:g}" if isinstance(v, float) else str(v) for v in value)
    return str(value)


class RenderThread:
    """The viewer's rendering: :meth:`start` opens the stage and renders the first state on the thread (its error
    re-raised to the caller), :meth:`submit` queues later states, :meth:`stop` ends the thread and frees its GL objects.
    ``deliver`` is called on the render thread with each :class:`Frame` or :class:`Refusal`."""

    def __init__(self, scene_path: str, profile: str | None, pipeline: str | None, deliver: Callable[[Frame | Refusal], None]):
        self.scene_path, self._profile_arg, self._pipeline_arg = scene_path, profile, pipeline
        self.deliver = deliver
        self.mailbox = Latest()
        self.choices: Choices | None = None
        self._thread = threading.Thread(target=self._run, name="passkit-view-render", daemon=True)
        self._seq = 0
        self._session: Session | None = None
        self._graph = None  # the current session's compiled graph
        self._key: tuple | None = None  # the current session's configuration
        self._announced: tuple | None = None  # the configuration the page was last told about
        self._config: dict[str, Any] | None = None  # a configuration message not yet delivered
        self._bounds: np.ndarray | None = None
        self._registry: Registry | None = None
        self._stage: Usd.Stage | None = None
        self.time_codes_per_second = 24.0  # the stage's, once open

    # -- the server's side -------------------------------------------------------------
    def start(self) -> tuple[Choices, ViewState, Frame]:
        ready: Future = Future()
        self._thread.start()
        self.mailbox.put(ready)
        return ready.result()

    def submit(self, state: ViewState) -> int:
        """Queue ``state`` (replacing any not yet started); its request number."""
        self._seq += 1
        self.mailbox.put(_Request(state, self._seq))
        return self._seq

    def stop(self, timeout: float = 10.0) -> None:
        self.mailbox.close()
        if self._thread.is_alive():
            self._thread.join(timeout)

    # -- the render thread ---------------------------------------------------------------
    def _run(self) -> None:
        ready = self.mailbox.take()
        try:
            ready.set_result(self._open())
        except BaseException as err:  # the command reports it (exit 2 or 3) before serving
            self._close()
            ready.set_exception(err)
            return
        try:
            while (request := self.mailbox.take()) is not None:
                self.deliver(self._render_or_refuse(request))
        finally:
            self._close()

    def _open(self) -> tuple[Choices, ViewState, Frame]:
        self._registry = build_registry()
        self._stage = open_stage(self.scene_path)
        first = Session(self.scene_path, self._profile_arg, self._pipeline_arg, registry=self._registry, stage=self._stage)
        start = first.default_time()
        names = self._registry.profiles.names()
        profiles: dict[str, Any] = {name: name for name in names}
        ref = first.profile_ref or first.info.profile
        if ref is not None and ref not in names:  # a TOML file: offered under its name, loaded from the path given
            profiles[first.profile.name] = ref
        has_range = self._stage.HasAuthoredTimeCodeRange()
        self.time_codes_per_second = self._stage.GetTimeCodesPerSecond()
        self.choices = Choices(
            profiles=profiles,
            pipelines=sorted(self._registry.pipelines),
            cameras=stage_cameras(self._stage, start),
            time_range=(self._stage.GetStartTimeCode(), self._stage.GetEndTimeCode()) if has_range else None,
            settings=self._registry.declared_settings(),
        )
        state = ViewState(
            profile=first.profile.name, pipeline=first.pipeline.name, camera=first.camera_path(start) or "",
            time=start.GetValue() if has_range else None,
        )
        first.close()
        return self.choices, state, self._render(_Request(state, 0))

    def _close(self) -> None:
        if self._session is not None:
            self._session.close()
        self._session = self._graph = self._key = None

    def _render_or_refuse(self, request: _Request) -> Frame | Refusal:
        try:
            return self._render(request)
        except PasskitError as err:
            return Refusal(str(err), err.exit_code, getattr(err, "capability", None), self._take_config(), request.seq)
        except Exception as err:  # OpenUSD or a plugin failing: the page shows it, the viewer goes on
            log.warning("view: rendering failed: %s: %s", type(err).__name__, err)
            return Refusal(f"{type(err).__name__}: {err}", 1, None, self._take_config(), request.seq)

    def _take_config(self) -> dict[str, Any] | None:
        config, self._config = self._config, None
        return config

    def _announce(self, key: tuple, session: Session, graph) -> None:
        """Queue the configuration message (settings panel, AOV menu, passes) when the page has not had this one's."""
        if key == self._announced:
            return
        self._announced = key
        aovs = declared_resources(session.pipeline, self._registry.passes, session.profile, session.settings)
        self._config = {
            "settings": setting_rows(session), "aovs": [name for name in aovs if name != BACKBUFFER],
            "passes": [node.name for node in graph.passes] if graph is not None else list(session.pipeline.passes),
            "profile": session.profile.name, "size": list(session.profile.backbuffer),
        }

    def _use(self, state: ViewState) -> Session:
        """The session for ``state``'s configuration: the current one, or a new one on the same stage."""
        key = (state.profile, state.pipeline, state.aov, state.camera, state.settings)
        if key != self._key or self._session is None:
            camera = state.camera or state.orbit.camera(self._bounds)
            session = Session(self.scene_path, self.choices.profiles[state.profile], state.pipeline, camera, state.overrides(), self._registry, self._stage)
            try:
                graph = session.compile([state.aov] if state.aov else [])
            except PasskitError:
                self._announce(key, session, None)
                session.close()
                raise
            if self._session is not None:
                session.take_scene(self._session)
                self._session.close()
            self._session, self._graph, self._key = session, graph, key
            try:
                session.prepare(graph)
            except PasskitError:
                self._close()
                raise
        self._announce(key, self._session, self._graph)
        return self._session

    def _render(self, request: _Request) -> Frame:
        state = request.state
        start = _time.perf_counter()
        session = self._use(state)
        time = Usd.TimeCode(state.time) if state.time is not None else session.default_time()
        if not state.camera:
            session.camera = state.orbit.camera(self._bounds)
        scene = session.scene_at(time)
        if self._bounds is None:  # the free camera orbits the first frame's bounds from then on
            self._bounds = np.array(scene.bounds, np.float64)
            if not state.camera:
                session.camera = state.orbit.camera(self._bounds)
                scene = replace(scene, camera=session.camera)
        report = session.draw(self._graph, scene, timing="auto")
        if state.aov:
            decl = self._graph.resources[state.aov].decl
            info = display.ViewInfo.of(decl.format, session.profile, scene)
            rgb = to_8bit(display.apply(decl.view, session.read(state.aov), info, pass_name=decl.creator or "graph", resource=state.aov))
            pixels = np.dstack([rgb, np.full(rgb.shape[:2], 255, np.uint8)])
        else:
            pixels = np.array(session.read_later(BACKBUFFER).pixels8())
            pixels[..., 3] = 255
        h, w = pixels.shape[:2]
        header = {
            "type": "frame", "seq": request.seq, "state": state.as_dict(), "width": w, "height": h, "aov": state.aov,
            "time": None if time.IsDefault() else time.GetValue(), "timing": report.timing,
            "passes": [[name, ms] for name, ms in report.passes.items()], "frame_ms": report.frame_ms,
            "render_ms": (_time.perf_counter() - start) * 1e3, "dropped": self.mailbox.dropped,
        }
        return Frame(header, np.ascontiguousarray(pixels).tobytes(), self._take_config())
