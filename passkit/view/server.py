"""The local server of ``passkit view`` (aiohttp): the page, its two assets and one WebSocket.

Routes: ``GET /`` (the page), ``GET /viewer.js``, ``GET /viewer.css`` (files of
the package's ``static/`` folder named by a fixed table, never a path taken
from a request) and ``GET /ws``; anything else is 404. Bound to loopback, the
server refuses (403) a request whose ``Host`` is not its own address (a DNS
rebinding page), and always a WebSocket whose ``Origin`` is another site's.

Every tab shares one view state. A tab's accepted message changes it, goes to
the other tabs as a ``state`` message and, when the state changed, to the
render thread; every frame goes to every tab. Messages to the page: JSON text
(``hello`` on connecting, ``state``, ``config`` when the settings, AOVs or
passes of the session change, ``error``) and binary frames
(:meth:`passkit.view.worker.Frame.message`). A tab that reads slowly gets the
newest frame only: an unsent frame is replaced by the next one.
"""

from __future__ import annotations

import asyncio
import json
import logging
from collections import deque
from importlib import resources
from typing import Any

from aiohttp import WSMsgType, web

from passkit.errors import PasskitError
from passkit.view.messages import BadMessage, Choices, Orbit, ViewState, apply_message
from passkit.view.worker import Frame, Refusal, RenderThread

log = logging.getLogger("passkit")

#: request path -> (file in passkit/view/static, content type)
STATIC = {"/": ("index.html", "text/html"), "/viewer.js": ("viewer.js", "text/javascript"), "/viewer.css": ("viewer.css", "text/css")}
LOOPBACK = ("127.0.0.1", "localhost", "::1")
MAX_MESSAGE = 64 * 1024  # bytes: a page message is a few hundred
HEADERS = {
    "Content-Security-Policy": "default-src 'none'; script-src 'self'; style-src 'self'; img-src 'self' data:; connect-src 'self'; "
    "base-uri 'none'; form-action 'none'; frame-ancestors 'none'",
    "X-Content-Type-Options": "nosniff",
    "Referrer-Policy": "no-referrer",
    "Cache-Control": "no-store",
}


class _Tab:
    """One connected page: an outbox sent in order, in which an unsent frame is replaced by a newer one."""

    def __init__(self, ws: web.WebSocketResponse, peer: str):
        self.ws, self.peer = ws, peer
        self.outbox: deque[tuple[str, Any]] = deque()
        self.wake = asyncio.Event()

    def post(self, kind: str, payload: Any) -> None:
        if kind == "frame":
            self.outbox = deque(item for item in self.outbox if item[0] != "frame")
        self.outbox.append((kind, payload))
        self.wake.set()

    async def pump(self) -> None:
        while not self.ws.closed:
            await self.wake.wait()
            self.wake.clear()
            while self.outbox and not self.ws.closed:
                kind, payload = self.outbox.popleft()
                try:
                    await (self.ws.send_bytes(payload) if kind == "frame" else self.ws.send_str(payload))
                except (ConnectionError, RuntimeError):  # the tab went away mid-send
                    return


class ViewServer:
    """Serves one scene's viewer. ``worker`` has been started: ``choices``, ``state`` and ``first`` are what it returned."""

    def __init__(self, worker: RenderThread, choices: Choices, state: ViewState, first: Frame, scene: str, time_codes_per_second: float):
        self.worker, self.choices, self.state, self.scene = worker, choices, state, scene
        self.time_codes_per_second = time_codes_per_second
        self.tabs: set[_Tab] = set()
        self.last: Frame | Refusal = first
        self.config = first.config or {}
        self.choices.aovs = self.config.get("aovs", [])
        self.rendered = state  # the state of the last request sent to the render thread
        self.host = ""
        self._loop: asyncio.AbstractEventLoop | None = None
        self._runner: web.AppRunner | None = None
        self._pages = {path: (resources.files("passkit.view").joinpath("static", name).read_bytes(), kind) for path, (name, kind) in STATIC.items()}

    # -- lifetime ------------------------------------------------------------------------
    async def start(self, host: str, port: int) -> str:
        """Bind ``host:port`` (0: any free port) and serve; the page's URL."""
        self._loop = asyncio.get_running_loop()
        self.worker.deliver = self.deliver
        app = web.Application(middlewares=[self._guard], client_max_size=MAX_MESSAGE)
        for path in STATIC:
            app.router.add_get(path, self._page)
        app.router.add_get("/ws", self._socket)
        app.on_shutdown.append(self._close_tabs)
        self._runner = web.AppRunner(app, access_log=None, handle_signals=False, shutdown_timeout=2.0)
        await self._runner.setup()
        site = web.TCPSite(self._runner, host, port)
        try:
            await site.start()
        except OSError as err:
            await self._runner.cleanup()
            raise PasskitError(f"view: cannot listen on {host}:{port}: {err.strerror or err} (another port: --port N, or --port 0 for any free one)") from None
        self.host = host
        bound = self._runner.addresses[0]
        shown = f"[{bound[0]}]" if ":" in bound[0] else bound[0]
        return f"http://{shown}:{bound[1]}/"

    @property
    def addresses(self) -> list[tuple]:
        """The bound sockets' addresses (``getsockname()``)."""
        return list(self._runner.addresses) if self._runner else []

    async def stop(self) -> None:
        if self._runner is not None:
            await self._runner.cleanup()
            self._runner = None

    async def _close_tabs(self, app) -> None:
        for tab in list(self.tabs):
            await tab.ws.close(code=1001, message=b"passkit view stopped")

    # -- HTTP --------------------------------------------------------------------------------
    @web.middleware
    async def _guard(self, request: web.Request, handler):
        if self.host in LOOPBACK and request.host.rsplit(":", 1)[0].strip("[]") not in LOOPBACK:
            log.warning("view: refused a request for host %r (this viewer answers to its loopback address only)", request.host)
            raise web.HTTPForbidden(text="passkit view: wrong Host")
        response = await handler(request)
        response.headers.update(HEADERS)
        return response

    async def _page(self, request: web.Request) -> web.Response:
        body, kind = self._pages[request.path]
        return web.Response(body=body, content_type=kind, charset="utf-8")

    async def _socket(self, request: web.Request) -> web.WebSocketResponse:
        origin = request.headers.get("Origin")
        if origin is not None and origin != f"http://{request.host}":
            log.warning("view: refused a WebSocket from origin %r (only the viewer's own page may connect)", origin)
            raise web.HTTPForbidden(text="passkit view: foreign Origin")
        # no permessage-deflate: frames are raw pixels on loopback, where zlib costs milliseconds a frame and
        # buys nothing, and a compressed send runs as a task of its own that outlives a closing socket
        ws = web.WebSocketResponse(max_msg_size=MAX_MESSAGE, compress=False)
        await ws.prepare(request)
        tab = _Tab(ws, f"{request.remote}")
        self.tabs.add(tab)
        pump = asyncio.create_task(tab.pump())
        tab.post("text", json.dumps(self._hello()))
        if isinstance(self.last, Frame):
            tab.post("frame", self.last.message())
        else:
            tab.post("text", json.dumps(self.last.as_dict()))
        try:
            async for msg in ws:
                if msg.type == WSMsgType.TEXT:
                    self._receive(tab, msg.data)
                elif msg.type == WSMsgType.BINARY:
                    log.warning("view: ignored a binary message from %s (the page sends JSON text)", tab.peer)
        finally:
            self.tabs.discard(tab)
            pump.cancel()
        return ws

    def _hello(self) -> dict[str, Any]:
        c = self.choices
        return {
            "type": "hello", "scene": self.scene, "profiles": list(c.profiles), "pipelines": c.pipelines, "cameras": c.cameras,
            "time_range": list(c.time_range) if c.time_range else None, "time_codes_per_second": self.time_codes_per_second,
            "state": self.state.as_dict(), "default_orbit": Orbit().as_dict(), "config": self.config,
        }

    # -- messages -------------------------------------------------------------------------------
    def _receive(self, tab: _Tab, text: str) -> None:
        try:
            message = json.loads(text)
            state = apply_message(self.state, message, self.choices)
        except (BadMessage, ValueError) as err:  # json.JSONDecodeError is a ValueError
            reason = err if isinstance(err, BadMessage) else f"not JSON ({err})"
            log.warning("view: ignored a message from %s: %s", tab.peer, reason)
            tab.post("text", json.dumps({"type": "state", "state": self.state.as_dict()}))  # the tab's controls follow the real state
            return
        except PasskitError as err:  # a setting value its setting refuses: shown on that page
            tab.post("text", json.dumps({"type": "error", "message": f"passkit: error: {err}", "exit_code": err.exit_code, "capability": None, "seq": -1}))
            tab.post("text", json.dumps({"type": "state", "state": self.state.as_dict()}))
            return
        self.state = state
        for other in self.tabs:
            if other is not tab:
                other.post("text", json.dumps({"type": "state", "state": state.as_dict()}))
        if state != self.rendered:
            self.rendered = state
            self.worker.submit(state)

    def deliver(self, result: Frame | Refusal) -> None:
        """Called on the render thread: hand ``result`` to the event loop."""
        loop = self._loop
        if loop is not None and not loop.is_closed():
            loop.call_soon_threadsafe(self._deliver, result)

    def _deliver(self, result: Frame | Refusal) -> None:
        self.last = result
        if result.config is not None:
            self.config = result.config
            self.choices.aovs = result.config["aovs"]
            text = json.dumps({"type": "config", **result.config})
            for tab in self.tabs:
                tab.post("text", text)
        if isinstance(result, Frame):
            data = result.message()
            for tab in self.tabs:
                tab.post("frame", data)
        else:
            text = json.dumps(result.as_dict())
            for tab in self.tabs:
                tab.post("text", text)
