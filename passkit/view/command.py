"""``passkit view SCENE``: serve the interactive viewer of one stage until Ctrl-C (``docs/view.md``).

The stage is opened and its first frame rendered before anything listens, so
a stage that fails to open, an unknown profile or pipeline (exit 2) or a
refused capability (exit 3) ends the command with the usual one-line error.
Ctrl-C or SIGTERM stops the server, closes the pages' sockets, frees the GL
objects and exits 0.
"""

from __future__ import annotations

import asyncio
import logging
import signal
import threading
from pathlib import Path

log = logging.getLogger("passkit")
DEFAULT_PORT = 8765


def add_parser(sub) -> None:
    text = "serve an interactive viewer of a stage in the browser (orbit, profiles, pipelines, settings, AOVs, pass timings)"
    v = sub.add_parser("view", help=text, description=text)
    v.add_argument("scene", help="USD stage (.usda, .usdc, .usdz); fixed for the server's lifetime")
    v.add_argument("--profile", help="profile name or path to a TOML file to start with (default as for render)")
    v.add_argument("--pipeline", help="pipeline to start with (default as for render)")
    v.add_argument("--port", type=int, default=DEFAULT_PORT, help=f"TCP port (default {DEFAULT_PORT}; 0: any free port)")
    v.add_argument("--host", default="127.0.0.1", help="address to listen on (default 127.0.0.1: this machine only)")
    v.add_argument("--open", action="store_true", help="open the page in the default web browser")


def command(args) -> int:
    from passkit.errors import PasskitError
    from passkit.view.worker import RenderThread  # aiohttp and the renderer load only for this command

    if not 0 <= args.port <= 65535:
        raise PasskitError(f"view: --port must be within 0..65535, got {args.port}")
    worker = RenderThread(args.scene, args.profile, args.pipeline, deliver=lambda result: None)
    try:
        choices, state, first = worker.start()
    except BaseException:
        worker.stop()
        raise
    try:
        return asyncio.run(_serve(worker, choices, state, first, args))
    finally:
        worker.stop()


async def _serve(worker, choices, state, first, args) -> int:
    from passkit.view.server import LOOPBACK, ViewServer

    server = ViewServer(worker, choices, state, first, Path(args.scene).name, worker.time_codes_per_second)
    url = await server.start(args.host, args.port)
    if args.host not in LOOPBACK:
        log.warning("view: listening on %s: anyone who can reach this address can drive the viewer (there is no login)", args.host)
    stop = asyncio.Event()
    loop = asyncio.get_running_loop()
    handled = []
    if threading.current_thread() is threading.main_thread():  # before the URL is out: whoever sees it can stop us
        for sig in (signal.SIGINT, signal.SIGTERM):
            loop.add_signal_handler(sig, stop.set)
            handled.append(sig)
    print(f"serving {args.scene} at {url} (Ctrl-C stops)", flush=True)
    if args.open:
        import webbrowser

        webbrowser.open(url)
    try:
        await stop.wait()
    finally:
        for sig in handled:
            loop.remove_signal_handler(sig)
        await server.stop()
    log.info("view: stopped")
    return 0
