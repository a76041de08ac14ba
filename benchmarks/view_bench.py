"""``passkit view`` while a user orbits, plays and drags: frames per second the viewer delivers (iphone_demo).

    python benchmarks/view_bench.py            # 10 s per measurement (about 1.5 minutes)
    python benchmarks/view_bench.py --quick    # CI: 1 s each, smoke only

One server (``passkit view stages/iphone_demo.usda --port 0``, the stage's profile,
iphone4s, and its pipeline, lpp) in a child process, measured one way after the other:

1. ``orbit (socket)``: a WebSocket client sends an orbit step 60 times a second, as
   a mouse drag does, and counts the frames that come back; the server renders the
   newest request and drops the stale ones (``dropped``).
2. ``orbit (chromium)``: the real page in Debian's chromium, a mouse drag across
   ``#frame`` at 60 steps a second; frames counted by the page (``#frame[data-frames]``).
3. ``play (socket)``: the page's play loop, each frame asking for the next time
   code (the walkers walk: stage modifiers, foot IK and scene sync every frame).

For scale, in the same run: ``passkit bench`` of the same stage and profile (one
time code, no read-back, no per-pass finish), and the cost of the transport choice:
encoding one frame as a fast PNG against sending its raw RGBA bytes.
Numbers are reported, never asserted (llvmpipe drifts 20-40% between runs).
"""

from __future__ import annotations

import asyncio
import json
import re
import select
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import aiohttp
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from report import ROOT, write_results  # noqa: E402

SEED = "stages/iphone_demo.usda"
RATE_HZ = 60  # mouse events a second during a drag
MIN_FRAMES = 2  # a measurement lasts until this many frames came back, however long a loaded machine takes
STALL_S = 300  # ... and gives up (an error naming the wait) after this many seconds; Chromium's launch and waits too
CHROMIUM = "/usr/bin/chromium"


def _server() -> tuple[subprocess.Popen, str]:
    proc = subprocess.Popen([sys.executable, "-m", "passkit", "view", SEED, "--port", "0"], cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.DEVNULL, text=True)
    ready, _, _ = select.select([proc.stdout], [], [], 120)
    line = proc.stdout.readline() if ready else ""
    found = re.search(r"http://\S+/", line)
    if not found:
        proc.kill()
        raise SystemExit(f"passkit view did not start: {line!r}")
    return proc, found.group(0)


def _header(data: bytes) -> dict:
    length = int.from_bytes(data[:4], "little")
    return json.loads(data[4:4 + length])


async def _idle(ws, hello: dict) -> None:
    """Ask for the stage's start time with the default free camera and wait for that frame: requests of an earlier
    measurement still in flight are done, and the measurement starts from the same view."""
    wanted = {"camera": "", "orbit": hello["default_orbit"], "time": hello["time_range"][0]}
    await ws.send_str(json.dumps(wanted))
    while True:
        msg = await ws.receive()
        if msg.type == aiohttp.WSMsgType.BINARY:
            state = _header(msg.data)["state"]
            if state["camera"] == "" and state["orbit"] == wanted["orbit"] and state["time"] == wanted["time"]:
                return
        elif msg.type in (aiohttp.WSMsgType.CLOSED, aiohttp.WSMsgType.ERROR):
            raise SystemExit("passkit view closed the connection")


async def _socket(url: str, seconds: float, mode: str) -> dict:
    """Drive the viewer over its WebSocket for ``seconds`` (longer until ``MIN_FRAMES`` came back): ``orbit`` (a step every 1/RATE_HZ s) or ``play``."""
    async with aiohttp.ClientSession() as http:
        async with http.ws_connect(url.replace("http://", "ws://") + "ws", max_msg_size=0) as ws:
            hello = None
            while hello is None:
                msg = await ws.receive()
                if msg.type == aiohttp.WSMsgType.TEXT and json.loads(msg.data)["type"] == "hello":
                    hello = json.loads(msg.data)
            await _idle(ws, hello)
            headers, last, sent = [], None, 0
            start = time.perf_counter()
            end = start + seconds

            async def receive():
                nonlocal last, sent
                while True:
                    msg = await ws.receive()
                    if msg.type != aiohttp.WSMsgType.BINARY:
                        if msg.type in (aiohttp.WSMsgType.CLOSED, aiohttp.WSMsgType.ERROR):
                            return
                        continue
                    headers.append((time.perf_counter(), _header(msg.data)))
                    last = msg.data
                    if mode == "play":
                        t0, t1 = hello["time_range"]
                        t = t0 + ((time.perf_counter() - start) * hello["time_codes_per_second"]) % (t1 - t0)
                        await ws.send_str(json.dumps({"time": t}))
                        sent += 1

            receiver = asyncio.create_task(receive())
            if mode == "play":
                await ws.send_str(json.dumps({"time": hello["time_range"][0] + 1}))
                sent += 1
            while time.perf_counter() < end or len(headers) < MIN_FRAMES:
                if time.perf_counter() > start + STALL_S:
                    raise SystemExit(f"view_bench: {len(headers)} of {MIN_FRAMES} frames in {STALL_S} s of {mode}; is the server rendering?")
                if mode == "orbit":
                    sent += 1
                    await ws.send_str(json.dumps({"camera": "", "orbit": {"azimuth": (hello["default_orbit"]["azimuth"] + sent) % 360}}))
                await asyncio.sleep(1.0 / RATE_HZ)
            elapsed = time.perf_counter() - start
            receiver.cancel()
    inside = [h for t, h in headers if t <= start + elapsed]
    return {
        "seconds": elapsed, "frames": len(inside), "fps": len(inside) / elapsed, "requests": sent,
        "dropped": inside[-1]["dropped"] - inside[0]["dropped"] if inside else 0,
        "render_ms": statistics.median(h["render_ms"] for h in inside), "frame_ms": statistics.median(h["frame_ms"] for h in inside),
        "size": [inside[-1]["width"], inside[-1]["height"]], "last": last,
    }


def _chromium(url: str, seconds: float) -> dict:
    from playwright.sync_api import sync_playwright

    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=CHROMIUM, args=["--headless", "--no-sandbox", "--disable-gpu"], timeout=STALL_S * 1000)
        page = browser.new_page(viewport={"width": 1400, "height": 900})
        page.set_default_timeout(STALL_S * 1000)  # a loaded machine takes Chromium past playwright's 30 s default
        page.goto(url)
        page.wait_for_function("() => Number(document.getElementById('frame').dataset.frames) > 0")
        box = page.locator("#frame").bounding_box()
        x, y = box["x"] + 20, box["y"] + box["height"] / 2
        page.mouse.move(x, y)
        page.mouse.down()
        before = int(page.get_attribute("#frame", "data-frames"))
        start = time.perf_counter()
        steps = 0
        while time.perf_counter() - start < seconds:
            steps += 1
            page.mouse.move(x + (steps * 2) % (box["width"] - 40), y)
            time.sleep(max(0.0, start + steps / RATE_HZ - time.perf_counter()))
        elapsed = time.perf_counter() - start
        frames = int(page.get_attribute("#frame", "data-frames")) - before
        page.mouse.up()
        shown = page.text_content("#fps")
        browser.close()
    return {"seconds": elapsed, "frames": frames, "fps": frames / elapsed, "requests": steps, "page_fps": shown}


def _bench(frames: int) -> dict:
    with tempfile.TemporaryDirectory(prefix="passkit-view-bench-") as folder:
        target = Path(folder) / "bench.json"
        subprocess.run([sys.executable, "-m", "passkit", "bench", SEED, "--frames", str(frames), "--json", str(target)], cwd=ROOT,
                       capture_output=True, check=True, timeout=600)
        data = json.loads(target.read_text())
    return {"fps": data["fps"], "frame_ms": data["frame_ms"], "frames": data["frames"], "profile": data["profile"], "pipeline": data["pipeline"]}


def _transport(frame: bytes) -> dict:
    from passkit.core.output.image import encode_display

    header = _header(frame)
    w, h = header["width"], header["height"]
    pixels = np.frombuffer(frame[len(frame) - w * h * 4:], np.uint8).reshape(h, w, 4)
    times = []
    for _ in range(10):
        t0 = time.perf_counter()
        png = encode_display(pixels[..., :3], {}, fast=True)
        times.append((time.perf_counter() - t0) * 1e3)
    return {"raw_bytes": w * h * 4, "png_bytes": len(png), "png_encode_ms": statistics.median(times)}


def run(quick: bool) -> dict:
    seconds = 1.0 if quick else 10.0
    proc, url = _server()
    try:
        orbit = asyncio.run(_socket(url, seconds, "orbit"))
        browser = _chromium(url, seconds)
        play = asyncio.run(_socket(url, seconds, "play"))
    finally:
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=60)
    transport = _transport(orbit.pop("last"))
    play.pop("last")
    bench = _bench(5 if quick else 20)
    return {"scene": SEED, "rate_hz": RATE_HZ, "orbit_socket": orbit, "orbit_chromium": browser, "play_socket": play,
            "bench": bench, "transport": transport, "viewer_vs_bench": orbit["fps"] / bench["fps"]}


def markdown(res: dict) -> str:
    o, c, p, b, t = res["orbit_socket"], res["orbit_chromium"], res["play_socket"], res["bench"], res["transport"]
    return "\n".join([
        f"# passkit view: {res['scene']} under {b['profile']} / {b['pipeline']}, {o['size'][0]}x{o['size'][1]}",
        "",
        "| measurement | fps | frames | requests | dropped | render ms (median) | GPU frame ms (median) |",
        "|---|---:|---:|---:|---:|---:|---:|",
        f"| orbit, WebSocket client at {res['rate_hz']} Hz | {o['fps']:.1f} | {o['frames']} | {o['requests']} | {o['dropped']} | {o['render_ms']:.1f} | {o['frame_ms']:.1f} |",
        f"| orbit, mouse drag in chromium at {res['rate_hz']} Hz | {c['fps']:.1f} | {c['frames']} | {c['requests']} | | | |",
        f"| play (walkers, foot IK) | {p['fps']:.1f} | {p['frames']} | {p['requests']} | {p['dropped']} | {p['render_ms']:.1f} | {p['frame_ms']:.1f} |",
        f"| `passkit bench` (one time code, no read-back) | {b['fps']:.1f} | {b['frames']} | | | | {b['frame_ms']:.1f} |",
        "",
        f"Viewer orbit fps / bench fps: {res['viewer_vs_bench']:.2f}. The page showed \"{c['page_fps']}\" at the end of the drag.",
        "",
        f"Transport: a raw RGBA frame is {t['raw_bytes'] / 1024:.0f} KiB; a fast PNG of it {t['png_bytes'] / 1024:.0f} KiB and "
        f"{t['png_encode_ms']:.1f} ms to encode on the render machine (median of 10).",
        "",
    ])


if __name__ == "__main__":
    out = ROOT / "benchmarks" / "results"
    if "--out" in sys.argv:
        out = Path(sys.argv[sys.argv.index("--out") + 1])
    write_results(out, "view_bench", run("--quick" in sys.argv), markdown)
