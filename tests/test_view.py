"""``passkit view``: the server as a user runs it (a subprocess), its page in Debian's chromium, its messages.

One server per module on ``stages/basic.usda`` (the test plugin visible, for its
MRT pipeline); the tabs of all tests share its one view state, so each test
sets what it needs first. A tab waits for a frame whose ``#frame[data-state]``
equals its ``data-wanted`` (the state it asked for). A screenshot of the page
is kept under the test's tmp_path, and in ``$PASSKIT_ARTIFACTS`` when set.
"""

from __future__ import annotations

import asyncio
import itertools
import base64
import json
import os
import re
import select
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import aiohttp
import numpy as np
import pytest
from conftest import keep_artifact
from marking import renders
from scenes import tiny_profile

from passkit.core.output.image import decode_8bit
from passkit.core.registry import build_registry
from passkit.core.renderer import Session
from passkit.errors import PasskitError
from passkit.view.messages import DEFAULT_AZIMUTH, BadMessage, Choices, Orbit, ViewState, apply_message
from passkit.view.worker import Latest

ROOT = Path(__file__).resolve().parents[1]
BASIC = "stages/basic.usda"
MRT = "testplugin.mrt_demo"
START_S = 300  # a bound for a hang: a cold start on a loaded machine (imports, the stage, shaders, the first frame)
STOP_S = 120  # ... and for the stop after SIGINT


class Server:
    """``python -m passkit view SCENE --port 0`` in the repository root; its URL, its stderr (the log)."""

    def __init__(self, scene: str, env: dict[str, str], tmp: Path, *args: str):
        self.log_path = tmp / f"view-{Path(scene).stem}.log"
        self._log = open(self.log_path, "w")
        self.proc = subprocess.Popen([sys.executable, "-m", "passkit", "view", scene, "--port", "0", *args], cwd=ROOT, env=env,
                                     stdout=subprocess.PIPE, stderr=self._log, text=True)
        ready, _, _ = select.select([self.proc.stdout], [], [], START_S)
        line = self.proc.stdout.readline() if ready else ""
        found = re.search(r"(http://127\.0\.0\.1:(\d+)/)", line)
        if not found:
            self.proc.kill()
            pytest.fail(f"passkit view did not print its URL (got {line!r}); its log:\n{self.log()}")
        self.url, self.port = found.group(1), int(found.group(2))

    def log(self) -> str:
        if not self._log.closed:
            self._log.flush()
        return self.log_path.read_text()

    def stop(self) -> int:
        """Ctrl-C, as a user stops it; the exit status."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout=STOP_S)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                pytest.fail(f"passkit view did not stop within {STOP_S} s of SIGINT")
        self._log.close()
        return self.proc.returncode


@pytest.fixture(scope="module")
def view_env(testplugin_path) -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(testplugin_path), *filter(None, [env.get("PYTHONPATH")])])
    env.pop("PASSKIT_DEBUG", None)
    return env


@pytest.fixture(scope="module")
@renders
def server(view_env, tmp_path_factory):
    running = Server(BASIC, view_env, tmp_path_factory.mktemp("view"))
    yield running
    assert running.stop() == 0, running.log()
    assert "Traceback" not in running.log(), running.log()


class Tab:
    """The viewer's page in a fresh browser context, recording every request and script error."""

    def __init__(self, browser, url: str):
        self.context = browser.new_context(viewport={"width": 1400, "height": 900})
        self.page = self.context.new_page()
        self.requests: list[str] = []
        self.errors: list[str] = []
        self.page.on("request", lambda r: self.requests.append(r.url))
        self.page.on("websocket", lambda ws: self.requests.append(ws.url))
        self.page.on("pageerror", lambda e: self.errors.append(str(e)))
        self.page.goto(url)
        self.settled(0)

    def frames(self) -> int:
        return int(self.page.get_attribute("#frame", "data-frames"))

    def settled(self, after: int) -> None:
        """Wait for a frame (more than ``after`` received) that shows the state this tab asked for."""
        self.page.wait_for_function(
            "n => { const f = document.getElementById('frame');"
            " return Number(f.dataset.frames) > n && f.dataset.state !== undefined && f.dataset.state === f.dataset.wanted; }",
            arg=after,
        )

    def act(self, action) -> None:
        """Do ``action`` (a callable on the page) and wait for the frame of the state it asks for."""
        before = self.frames()
        action(self.page)
        self.settled(before)

    def rendered(self) -> dict:
        return json.loads(self.page.get_attribute("#frame", "data-state"))

    def pixels(self) -> np.ndarray:
        """The canvas's pixels, (H, W, 4) uint8, read back as a PNG."""
        url = self.page.evaluate("document.getElementById('frame').toDataURL('image/png')")
        return decode_8bit(base64.b64decode(url.split(",", 1)[1]), "the viewer's canvas")

    def set_state(self, **values) -> None:
        """Bring the shared state where a test starts: select values by id (profile, pipeline, aov, camera)."""
        for key, value in values.items():
            if self.page.input_value(f"#{key}") != value:
                self.act(lambda page, key=key, value=value: page.select_option(f"#{key}", value))

    def close(self) -> None:
        self.context.close()
        assert self.errors == [], self.errors
        local = re.compile(r"^(http|ws)://127\.0\.0\.1:\d+/")
        assert [url for url in self.requests if not local.match(url)] == []


@pytest.fixture
def tab(browser, server):
    opened = Tab(browser, server.url)
    yield opened
    opened.close()


# --------------------------------------------------------------------------- the page in chromium


@pytest.mark.slow
def test_the_page_loads_lists_the_passes_and_stays_on_loopback(tab, server, tmp_path):
    tab.set_state(profile="iphone4s", pipeline="lpp", aov="")
    shown = tab.page.eval_on_selector_all("#passes li", "items => items.map(i => [i.dataset.pass, i.querySelector('.ms').textContent])")
    session = Session(str(ROOT / BASIC), "iphone4s", "lpp")
    assert [name for name, _ in shown] == [node.name for node in session.compile().passes]
    assert all(re.fullmatch(r"\d+\.\d\d ms", ms) for _, ms in shown)  # the last frame's timing of each
    assert re.fullmatch(r"\d+\.\d fps|", tab.page.text_content("#fps"))
    width, height = tab.page.eval_on_selector("#frame", "f => [f.width, f.height]")
    assert (width, height) == (480, 320)  # iphone4s's back buffer
    assert tab.page.eval_on_selector("#frame", "f => getComputedStyle(f).imageRendering") == "pixelated"
    assert tab.page.is_hidden("#error")
    tab.page.wait_for_load_state("networkidle")
    assert any(url.startswith("ws://127.0.0.1:") for url in tab.requests)
    shot = tmp_path / "view.png"
    tab.page.screenshot(path=str(shot))
    assert shot.stat().st_size > 0
    keep_artifact(shot)


def test_a_drag_across_the_frame_orbits_the_free_camera(tab):
    tab.set_state(profile="iphone4s", pipeline="lpp", aov="")
    before = tab.pixels()
    azimuth = tab.rendered()["orbit"]["azimuth"]
    box = tab.page.locator("#frame").bounding_box()

    def drag(page):
        page.mouse.move(box["x"] + box["width"] * 0.3, box["y"] + box["height"] * 0.5)
        page.mouse.down()
        page.mouse.move(box["x"] + box["width"] * 0.7, box["y"] + box["height"] * 0.6, steps=12)
        page.mouse.up()

    tab.act(drag)
    after = tab.rendered()
    assert after["camera"] == "" and tab.page.input_value("#camera") == ""  # the free camera
    assert after["orbit"]["azimuth"] != azimuth
    assert np.abs(tab.pixels().astype(int) - before).mean() > 2.0


def test_selecting_iphone4_changes_the_frame(tab):
    tab.set_state(profile="iphone4s", pipeline="lpp", aov="")
    before = tab.pixels()
    tab.act(lambda page: page.select_option("#profile", "iphone4"))
    assert tab.rendered()["profile"] == "iphone4"
    after = tab.pixels()
    assert after.shape == before.shape and not np.array_equal(after, before)  # rgba8 scene target, no half floats


def test_an_aov_shows_through_its_view_until_the_pipeline_changes(tab):
    tab.set_state(profile="iphone4s", pipeline="lpp", aov="")
    offered = tab.page.eval_on_selector_all("#aov option", "options => options.map(o => o.value)")
    assert offered[0] == "" and {"depth", "light_buffer", "shadow_atlas", "gbuffer"} <= set(offered)
    beauty = tab.pixels()
    tab.act(lambda page: page.select_option("#aov", "depth"))
    depth = tab.pixels()
    internal = Session(str(ROOT / BASIC), "iphone4s").profile.internal
    assert tab.rendered()["aov"] == "depth" and depth.shape[:2] == (internal[1], internal[0])  # the AOV at its own size
    assert not np.array_equal(depth[..., :3].mean(axis=(0, 1)), beauty[..., :3].mean(axis=(0, 1)))
    assert np.array_equal(depth[..., 0], depth[..., 1]) and depth[..., 0].max() == 255  # grey; where nothing was drawn: white
    tab.act(lambda page: page.select_option("#pipeline", "forward"))
    assert tab.rendered()["aov"] == "" and tab.page.input_value("#aov") == ""
    tab.set_state(pipeline="lpp")


@pytest.mark.slow
def test_a_refused_capability_is_the_one_line_error_not_a_broken_image(tab):
    tab.set_state(profile="iphone4s", pipeline="lpp", aov="")
    tab.page.select_option("#pipeline", MRT)
    tab.page.wait_for_selector("#error:not([hidden])")
    error = tab.page.text_content("#error")
    assert error.startswith("passkit: error: ") and "\n" not in error
    assert "max_draw_buffers" in error and "iphone4s" in error and "testplugin.mrt" in error
    assert tab.page.eval_on_selector("#frame", "f => f.classList.contains('refused')")
    tab.act(lambda page: page.select_option("#pipeline", "lpp"))
    assert tab.page.is_hidden("#error")


def test_raising_post_exposure_brightens_the_frame(tab):
    tab.set_state(profile="iphone4s", pipeline="lpp", aov="")
    exposure = tab.page.locator('[data-setting="post.exposure"]')
    if exposure.input_value() != "0":
        tab.act(lambda page: (exposure.fill("0"), exposure.press("Enter")))
    dark = tab.pixels()[..., :3].mean()
    tab.act(lambda page: (exposure.fill("1.5"), exposure.press("Enter")))
    assert tab.rendered()["settings"] == {"post.exposure": 1.5}
    assert tab.pixels()[..., :3].mean() > dark + 10
    title = tab.page.get_attribute("label[for='setting-post.exposure']", "title")
    assert build_registry().declared_settings()["post.exposure"].doc in title and "default 0" in title
    tab.act(lambda page: page.click("[data-row='post.exposure'] .reset"))  # back to the stage's value
    assert tab.rendered()["settings"] == {}


def test_every_declared_setting_of_the_pipeline_has_one_input_with_its_doc(tab):
    tab.set_state(profile="iphone4s", pipeline="forward", aov="")
    registry = build_registry()
    declared = registry.declared_settings()
    keys = {s.key for name in registry.pipelines["forward"].passes for s in registry.passes[name].settings}
    inputs = tab.page.eval_on_selector_all("[data-setting]", "els => els.map(e => e.dataset.setting)")
    assert len(inputs) == len(set(inputs)) and keys <= set(inputs)
    title = tab.page.get_attribute("label[for='setting-csm.cascades']", "title")
    assert declared["csm.cascades"].doc in title and "range [" in title
    assert tab.page.get_attribute('[data-setting="csm.cascades"]', "type") == "range"
    tab.set_state(pipeline="lpp")


def test_a_second_tab_shares_the_session(browser, server, tab):
    tab.set_state(profile="iphone4s", pipeline="lpp", aov="")
    other = Tab(browser, server.url)
    try:
        assert other.page.input_value("#profile") == "iphone4s"
        tab.act(lambda page: page.select_option("#profile", "desktop"))
        other.page.wait_for_function("() => document.getElementById('profile').value === 'desktop'")
        other.settled(0)
        assert other.rendered()["profile"] == "desktop"
        assert other.page.eval_on_selector("#frame", "f => [f.width, f.height]") == list(Session(str(ROOT / BASIC), "desktop").profile.backbuffer)
    finally:
        other.close()
    tab.set_state(profile="iphone4s")


@pytest.mark.gl
def test_the_sh_demo_shows_its_controls_plays_and_stops_on_ctrl_c(browser, view_env, tmp_path):
    """stages/sh_demo.usda under a profile file (offered by its name): the SH light's settings
    appear by themselves and re-render the frame; the time slider scrubs the turntable; Ctrl-C stops the
    server (exit 0, no traceback)."""
    demo = Server("stages/sh_demo.usda", view_env, tmp_path, "--profile", str(tiny_profile(tmp_path, 96, 64)))
    try:
        page = Tab(browser, demo.url)
        assert page.page.input_value("#profile") == "tiny_desktop"  # its passes and capabilities; the stage's resolution (480x320)
        for key in ("shlight.mode", "shlight.glossiness", "shlight.turntable"):
            assert page.page.locator(f'[data-setting="{key}"]').count() == 1
        assert page.page.get_attribute('[data-setting="shlight.glossiness"]', "type") == "range"
        both = page.pixels()
        page.act(lambda p: p.select_option('[data-setting="shlight.mode"]', label="specular"))
        assert page.rendered()["settings"] == {"shlight.mode": "specular"}
        specular = page.pixels()
        assert np.abs(specular[..., :3].astype(int) - both[..., :3]).mean() > 10  # the dominant light's specular alone: no SH ambient
        assert page.page.is_enabled("#time") and page.page.get_attribute("#time", "max") == "24"
        page.act(lambda p: p.eval_on_selector("#time", "t => { t.value = '12'; t.dispatchEvent(new Event('input')); }"))
        assert page.rendered()["time"] == 12
        assert not np.array_equal(page.pixels(), specular)  # the turntable turned
        page.page.click("#play")  # playing: each frame that arrives asks for the next time code
        page.page.wait_for_function("() => JSON.parse(document.getElementById('frame').dataset.state).time > 12.5")
        page.page.click("#play")
        page.close()
    finally:
        code = demo.stop()
    log = demo.log()
    assert code == 0 and "Traceback" not in log and "passkit: info: view: stopped" in log, log


# --------------------------------------------------------------------------- the server without a browser


_TURNS = itertools.count(1)


def _socket_messages(url: str, messages: list, *, headers=None) -> list:
    """Connect to the viewer's WebSocket, send ``messages`` (str or bytes), then a valid one (a new azimuth); what came
    back, decoded, up to the frame of that valid one."""
    azimuth = DEFAULT_AZIMUTH + next(_TURNS)

    async def talk():
        async with aiohttp.ClientSession() as http:
            async with http.ws_connect(url.replace("http://", "ws://") + "ws", headers=headers or {}) as ws:
                received = []
                for m in messages:
                    await (ws.send_bytes(m) if isinstance(m, bytes) else ws.send_str(m))
                await ws.send_str(json.dumps({"orbit": {"azimuth": azimuth}}))
                deadline = time.monotonic() + 60
                while time.monotonic() < deadline:
                    msg = await ws.receive(timeout=60)
                    if msg.type == aiohttp.WSMsgType.BINARY:
                        length = int.from_bytes(msg.data[:4], "little")
                        header = json.loads(msg.data[4:4 + length])
                        received.append(header)
                        if header["state"]["orbit"]["azimuth"] == azimuth:
                            return received
                    elif msg.type == aiohttp.WSMsgType.TEXT:
                        received.append(json.loads(msg.data))
                    else:
                        break
                return received

    return _in_a_thread(talk)


def _in_a_thread(coroutine):
    """Run ``coroutine()`` on its own event loop in a thread (playwright's sync API keeps one in this thread)."""
    result: dict = {}

    def run():
        try:
            result["value"] = asyncio.run(coroutine())
        except BaseException as err:  # re-raised in the test's thread
            result["error"] = err

    worker = threading.Thread(target=run)
    worker.start()
    worker.join(120)
    if "error" in result:
        raise result["error"]
    return result["value"]


def test_malformed_messages_are_ignored_with_a_log_line(server):
    bad = [
        json.dumps({"profile": "iphone4", "bogus": 1}),
        json.dumps({"orbit": {"azimuth": "left"}}),
        json.dumps({"settings": {"post.exposure": True}}),
        json.dumps({"profile": "../../etc/passwd"}),
        json.dumps([1, 2]),
        "{not json",
        b"\x00\x01binary",
    ]
    received = _socket_messages(server.url, bad)
    assert received[0]["type"] == "hello"
    assert received[-1]["type"] == "frame"  # the valid message after them was rendered: the server went on
    assert received[-1]["state"]["profile"] == received[0]["state"]["profile"]  # the message with a bad field changed nothing
    log = server.log()
    ignored = "passkit: warning: view: ignored a message from 127.0.0.1: "
    for line in ("unknown field 'bogus'", "orbit.azimuth: expected a finite number, got 'left'",
                 "settings: post.exposure: expected a float, got True", "profile: '../../etc/passwd' is not one the viewer offers",
                 "expected a JSON object, got list", "not JSON ("):
        assert ignored + line in log, (line, log)
    assert "passkit: warning: view: ignored a binary message from 127.0.0.1" in log
    assert "Traceback" not in log


def test_a_refused_setting_value_is_an_error_for_that_page_only(server):
    received = _socket_messages(server.url, [json.dumps({"settings": {"post.photofilter.density": 7}})])
    errors = [m for m in received if m.get("type") == "error"]
    assert errors and errors[0]["message"].startswith("passkit: error: the page: setting 'post.photofilter.density' must be within [0.0, 1.0]")


def test_only_the_page_and_its_socket_are_served(server):
    import urllib.error
    import urllib.request

    def get(path: str, **headers):
        request = urllib.request.Request(server.url.rstrip("/") + path, headers=headers)
        try:
            with urllib.request.urlopen(request, timeout=30) as response:
                return response.status, response.read(), response.headers
        except urllib.error.HTTPError as err:
            return err.code, b"", err.headers

    status, body, headers = get("/")
    assert status == 200 and b'id="frame"' in body and "script-src 'self'" in headers["Content-Security-Policy"]
    assert b"://" not in body  # nothing loaded from elsewhere
    for path in ("/viewer.js", "/viewer.css"):
        assert get(path)[0] == 200
    for path in ("/static/index.html", "/..%2f..%2fpyproject.toml", "/stages/basic.usda", "/etc/passwd", "/favicon.ico"):
        assert get(path)[0] == 404, path
    assert get("/", Host="attacker.example:80")[0] == 403  # DNS rebinding
    with pytest.raises(aiohttp.WSServerHandshakeError) as refused:
        _socket_messages(server.url, [], headers={"Origin": "http://attacker.example"})
    assert refused.value.status == 403


def _listening(port: int) -> list[str]:
    """Local addresses of the LISTEN sockets on ``port`` (Linux /proc/net/tcp and tcp6), as hex."""
    found = []
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        if not Path(table).exists():
            continue
        for line in Path(table).read_text().splitlines()[1:]:
            fields = line.split()
            address, hex_port = fields[1].split(":")
            if int(hex_port, 16) == port and fields[3] == "0A":  # 0A: TCP_LISTEN
                found.append(address)
    return found


@pytest.mark.skipif(not Path("/proc/net/tcp").exists(), reason="reads Linux's socket table")
def test_without_host_it_listens_on_loopback_only(server):
    assert _listening(server.port) == ["0100007F"]  # 127.0.0.1, little-endian hex; no 0.0.0.0, no ::
    outward = [a for a in socket.gethostbyname_ex(socket.gethostname())[2] if not a.startswith("127.")]
    for address in outward:  # and a non-loopback address of this machine is refused
        with pytest.raises(OSError):
            socket.create_connection((address, server.port), timeout=5).close()


def test_a_scene_that_fails_to_open_exits_2_before_serving(tmp_path, view_env):
    broken = tmp_path / "broken.usda"
    broken.write_text("#usda 1.0\ndef Xform \"A\" {\n")
    for scene, needle in ((str(tmp_path / "missing.usda"), "missing.usda"), (str(broken), "broken.usda")):
        proc = subprocess.run([sys.executable, "-m", "passkit", "view", scene, "--port", "0"], cwd=ROOT, env=view_env,
                              capture_output=True, text=True, timeout=120)
        assert proc.returncode == 2 and proc.stdout == "", (proc.stdout, proc.stderr)
        lines = proc.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("passkit: error: ") and needle in lines[0], proc.stderr


@pytest.mark.gl  # the viewer makes its context before it listens
def test_a_busy_port_is_the_one_line_error(view_env):
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        proc = subprocess.run([sys.executable, "-m", "passkit", "view", BASIC, "--port", str(port)], cwd=ROOT, env=view_env,
                              capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and proc.stdout == ""
    assert proc.stderr.strip().splitlines()[-1].startswith(f"passkit: error: view: cannot listen on 127.0.0.1:{port}: ")


# --------------------------------------------------------------------------- in process, no GL


@pytest.fixture(scope="module")
def choices() -> Choices:
    registry = build_registry()
    return Choices(profiles={n: n for n in registry.profiles.names()}, pipelines=sorted(registry.pipelines), cameras=["/World/Camera"],
                   time_range=(1.0, 48.0), settings=registry.declared_settings(), aovs=["depth", "normals"])


def test_messages_change_the_state_field_by_field(choices):
    state = ViewState("iphone4s", "lpp", time=1.0)
    moved = apply_message(state, {"orbit": {"azimuth": -30, "elevation": 120, "distance": 0.0, "pan": [1, -100]}, "time": 99}, choices)
    assert moved.orbit == Orbit(azimuth=330.0, elevation=89.0, distance=0.02, pan=(1.0, -20.0)) and moved.time == 48.0
    assert apply_message(moved, {"orbit": {"distance": 2}}, choices).orbit.azimuth == 330.0  # one field at a time
    tuned = apply_message(state, {"settings": {"post.exposure": 2, "shlight.mode": "diffuse"}}, choices)
    assert tuned.overrides() == {"post.exposure": 2, "shlight.mode": "diffuse"}
    assert apply_message(tuned, {"settings": {"post.exposure": None}}, choices).overrides() == {"shlight.mode": "diffuse"}
    aov = apply_message(state, {"aov": "depth"}, choices)
    assert apply_message(aov, {"pipeline": "forward"}, choices).aov == ""  # another pipeline may not have it
    assert apply_message(aov, {"camera": "/World/Camera"}, choices).camera == "/World/Camera"


@pytest.mark.parametrize("message, reason", [
    ({"profile": "iphone4s", "extra": 1}, "unknown field 'extra'"),
    ({"orbit": {"yaw": 3}}, "orbit: unknown field 'yaw'"),
    ({"orbit": {"azimuth": True}}, "orbit.azimuth: expected a finite number"),
    ({"orbit": {"pan": [1]}}, "orbit.pan: expected [right, up]"),
    ({"time": "12"}, "time: expected a finite number"),
    ({"profile": 4}, "profile: expected a string"),
    ({"pipeline": "nope"}, "pipeline: 'nope' is not one the viewer offers"),
    ({"aov": "/etc/passwd"}, "aov: '/etc/passwd' is not one the viewer offers"),
    ({"camera": "/Elsewhere"}, "camera: '/Elsewhere' is not one the viewer offers"),
    ({"settings": {"no.such": 1}}, "settings: unknown setting 'no.such'"),
    ({"settings": {"csm.cascades": 2.0}}, "settings: csm.cascades: expected a int"),
    ({"settings": {"csm.enable": 1}}, "settings: csm.enable: expected a bool"),
    ({"settings": {"post.photofilter.color": [1, 0, 0]}}, "expected a str"),
    ({"settings": []}, "settings: expected an object"),
    ("profile", "expected a JSON object, got str"),
])
def test_malformed_messages_are_refused_whole(choices, message, reason):
    state = ViewState("iphone4s", "lpp", time=1.0)
    with pytest.raises(BadMessage, match=re.escape(reason)):
        apply_message(state, message, choices)


def test_a_value_its_setting_refuses_is_a_passkit_error(choices):
    with pytest.raises(PasskitError, match=re.escape("the page: setting 'shlight.glossiness' must be within [0.0, 2048.0]")):
        apply_message(ViewState("iphone4s", "lpp"), {"settings": {"shlight.glossiness": 5000}}, choices)


def test_the_mailbox_keeps_only_the_latest_request():
    box = Latest()
    taken = []
    gate = threading.Event()

    def consumer():
        while (item := box.take()) is not None:
            taken.append(item)
            gate.wait(60)  # a slow render, until the test lets it finish (the bound only ends a failed test)

    def wait_for(count: int) -> None:
        deadline = time.monotonic() + 60
        while len(taken) < count:
            assert time.monotonic() < deadline, f"the consumer took {taken}, not {count} items, in 60 s"
            time.sleep(0.01)

    worker = threading.Thread(target=consumer)
    worker.start()
    box.put(1)
    wait_for(1)
    for n in range(2, 12):  # a drag's requests while 1 renders
        box.put(n)
    assert box.dropped == 9
    gate.set()
    wait_for(2)
    box.close()
    worker.join(60)
    assert taken == [1, 11] and not worker.is_alive()
