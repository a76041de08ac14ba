"""Shared fixtures of passkit's test suite.

* ``testplugin_path``: ``tests/testplugin`` (the ``passkit-testplugin``
  distribution) pip-installed ONCE per session into a temporary ``--target``
  folder. Nothing is installed into the user's environment: a test that wants
  the plugin prepends that folder to ``sys.path`` (``with_testplugin``), a
  CLI subprocess gets it through ``PYTHONPATH`` (``cli_env``). Discovery goes
  through the real ``passkit`` entry-point group of the installed dist-info.
* ``plugin_registry``: ``build_registry()`` with the test plugin visible.
* ``gl``: the process-wide headless GL context.
* ``browser``: a headless Debian ``chromium`` through playwright (module
  scope); ``keep_artifact`` copies a screenshot to ``$PASSKIT_ARTIFACTS``.
* the markers ``gl``, ``browser``, ``slow`` and ``fast``: applied and checked by
  the plugin ``tests/marking.py`` (``docs/testing.md``).
* ``make_stage(tmp_path, ...)``: a small .usda (plane, SphereLight with
  ``treatAsPoint`` and passkit's linear falloff, camera, UsdRender.Settings prim) written into ``tmp_path``.
"""

from __future__ import annotations

import importlib
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest_plugins = ["marking"]

TESTS = Path(__file__).resolve().parent
TESTPLUGIN_SRC = TESTS / "testplugin"
TINY_PROFILE = "testplugin_tiny"


# --------------------------------------------------------------------------- the test plugin


def pip_install(args: list[str], what: str, *, clean: Path | None = None, python: Path | None = None) -> None:
    """``python -m pip install ARGS`` (quiet); offline first, then with build isolation.

    ``--no-build-isolation`` uses the installed setuptools; a setuptools older
    than 70.1 needs the ``wheel`` package for ``bdist_wheel``, so where that is
    missing we let pip build in isolation from its configured (local) indexes.
    ``clean``: a folder removed before each attempt (an install ``--target``);
    ``python``: the environment to install into (pip's ``--python``; default this one).
    """
    into = ["--python", str(python)] if python is not None else []
    base = [sys.executable, "-m", "pip", *into, "install", "--disable-pip-version-check", "--quiet", *args]
    # an unreachable remote index must fail fast, so pip moves on to the local ones
    fast = {**os.environ, "PIP_RETRIES": "0", "PIP_TIMEOUT": "5"}
    attempts = [([*base, "--no-build-isolation", "--no-index"], os.environ), (base, fast)]
    logs = []
    for cmd, env in attempts:
        if clean is not None:
            shutil.rmtree(clean, ignore_errors=True)
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=env)
        if proc.returncode == 0:
            return
        logs.append(f"$ {' '.join(cmd)}\n{proc.stdout}\n{proc.stderr}")
    pytest.fail(f"cannot pip-install {what}:\n" + "\n".join(logs))


@pytest.fixture(scope="session")
def testplugin_path(tmp_path_factory) -> Path:
    """A folder holding the installed ``passkit_testplugin`` package and its ``.dist-info``."""
    work = tmp_path_factory.mktemp("testplugin")
    src = work / "src"
    # build from a copy so setuptools' build/ and *.egg-info never land in the repository
    shutil.copytree(TESTPLUGIN_SRC, src, ignore=shutil.ignore_patterns("build", "*.egg-info", "__pycache__"))
    target = work / "site"
    pip_install(["--no-deps", "--target", str(target), str(src)], "tests/testplugin", clean=target)
    assert (target / "passkit_testplugin" / "__init__.py").is_file()
    assert list(target.glob("passkit_testplugin-*.dist-info/entry_points.txt"))
    return target


@pytest.fixture
def with_testplugin(testplugin_path, monkeypatch) -> Path:
    """Make the installed test plugin discoverable for this test only."""
    monkeypatch.syspath_prepend(str(testplugin_path))
    importlib.invalidate_caches()
    return testplugin_path


@pytest.fixture
def plugin_registry(with_testplugin):
    """The registry of every installed plugin, the test plugin included."""
    from passkit.core.registry import build_registry

    return build_registry()


@pytest.fixture
def cli_env(testplugin_path) -> dict[str, str]:
    """Environment for ``python -m passkit`` subprocesses that see the test plugin."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(testplugin_path), *filter(None, [env.get("PYTHONPATH")])])
    env.pop("PASSKIT_DEBUG", None)
    return env


# --------------------------------------------------------------------------- the browser

#: how long a launch or any page wait may take before it fails: a bound for a hang, not a speed (a loaded
#: machine once took Chromium past playwright's 30 s default to start)
BROWSER_WAIT_MS = 300_000
#: Debian's chromium, headless, with nothing that reaches the network by itself
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync"]


def chromium_path() -> str:
    for candidate in ("/usr/bin/chromium", shutil.which("chromium")):
        if candidate and Path(candidate).is_file():
            return candidate
    pytest.fail("Chromium not found (/usr/bin/chromium or 'chromium' on PATH): install Debian's chromium package "
                "(apt-get install chromium; .ci/run does); the browser tests need a real browser")


class _Browser:
    """playwright's Browser whose new contexts and pages wait up to ``BROWSER_WAIT_MS`` (a page may set its own)."""

    def __init__(self, browser):
        self._browser = browser

    def new_context(self, **options):
        context = self._browser.new_context(**options)
        context.set_default_timeout(BROWSER_WAIT_MS)
        return context

    def new_page(self, **options):
        page = self._browser.new_page(**options)
        page.set_default_timeout(BROWSER_WAIT_MS)
        return page

    def __getattr__(self, name):
        return getattr(self._browser, name)


@pytest.fixture(scope="module")
def browser():
    """One headless Chromium per module, driven by playwright (its own browser download is never used)."""
    from playwright.sync_api import sync_playwright

    with sync_playwright() as pw:
        chromium = _launch(pw)
        yield _Browser(chromium)
        chromium.close()


def _launch(pw):
    """Chromium, started a second time when the first start fails (a machine short of memory or time); a
    failed start errors every test of the module, so one flaky start would cost 8 or 9 tests."""
    from playwright.sync_api import Error

    try:
        return pw.chromium.launch(executable_path=chromium_path(), args=CHROMIUM_ARGS, timeout=BROWSER_WAIT_MS)
    except Error as first:
        time.sleep(5)
        try:
            return pw.chromium.launch(executable_path=chromium_path(), args=CHROMIUM_ARGS, timeout=BROWSER_WAIT_MS)
        except Error as second:
            pytest.fail(f"Chromium did not start, twice: {first}; then: {second}")


def keep_artifact(path: Path) -> None:
    """Copy a test's artifact (a screenshot) into the folder ``$PASSKIT_ARTIFACTS`` names, when it is set."""
    if os.environ.get("PASSKIT_ARTIFACTS"):
        folder = Path(os.environ["PASSKIT_ARTIFACTS"])
        folder.mkdir(parents=True, exist_ok=True)
        shutil.copy(path, folder / path.name)


# --------------------------------------------------------------------------- GL


@pytest.fixture(scope="session")
def gl():
    from passkit.core.gpu.device import gl_context
    from passkit.errors import PasskitError

    try:
        return gl_context()
    except PasskitError as err:  # pragma: no cover - a machine without EGL
        pytest.skip(str(err))


# --------------------------------------------------------------------------- stages


def _usd_value(value) -> tuple[str, str]:
    if isinstance(value, bool):
        return "bool", "1" if value else "0"
    if isinstance(value, int):
        return "int", str(value)
    if isinstance(value, float):
        return "float", repr(value)
    if isinstance(value, str):
        return "string", '"' + value.replace('"', '\\"') + '"'
    raise TypeError(f"no USD type for {value!r}")


def make_stage(
    tmp_path: Path,
    name: str = "scene.usda",
    *,
    settings: dict | None = None,
    profile: str | None = None,
    resolution: tuple[int, int] | None = None,
    render_settings: bool = True,
    extra_settings_lines: tuple[str, ...] = (),
) -> Path:
    """Write a small lit stage and return its path.

    A 4x4 m ground plane at y = 0, a SphereLight 1.5 m above it (``treatAsPoint`` and a
    ``passkit:falloffExponent``: passkit's classic point light of colour ``intensity``), a camera at
    (0, 3, 5) looking down 30 degrees, and (``render_settings``) a
    ``/Render/Settings`` RenderSettings prim whose camera is that camera.
    ``settings`` become ``passkit:<ns>:<name>`` attributes (``{"post.exposure": 1.0}``),
    ``profile`` ``passkit:profile``, ``resolution`` the UsdRender resolution.
    """
    lines = []
    for key, value in (settings or {}).items():
        usd_type, text = _usd_value(value)
        lines.append(f"        {usd_type} passkit:{key.replace('.', ':')} = {text}")
    if profile is not None:
        lines.append(f'        string passkit:profile = "{profile}"')
    if resolution is not None:
        lines.append(f"        uniform int2 resolution = ({resolution[0]}, {resolution[1]})")
    lines.extend(f"        {ln}" for ln in extra_settings_lines)
    rs_block = ""
    meta = ""
    if render_settings:
        meta = '    renderSettingsPrimPath = "/Render/Settings"\n'
        body = "\n".join(["        rel camera = </World/Cam>", *lines])
        rs_block = f'\ndef Scope "Render"\n{{\n    def RenderSettings "Settings"\n    {{\n{body}\n    }}\n}}\n'
    text = f"""#usda 1.0
(
    defaultPrim = "World"
    metersPerUnit = 1
    upAxis = "Y"
{meta})

def Xform "World"
{{
    def Mesh "Plane"
    {{
        uniform bool doubleSided = 1
        uniform token subdivisionScheme = "none"
        int[] faceVertexCounts = [4]
        int[] faceVertexIndices = [0, 1, 2, 3]
        point3f[] points = [(-2, 0, 2), (2, 0, 2), (2, 0, -2), (-2, 0, -2)]
        normal3f[] normals = [(0, 1, 0), (0, 1, 0), (0, 1, 0), (0, 1, 0)] (
            interpolation = "vertex"
        )
        color3f[] primvars:displayColor = [(0.8, 0.8, 0.8)]
    }}

    def SphereLight "Light" (
        prepend apiSchemas = ["PasskitLightAPI"]
    )
    {{
        bool treatAsPoint = 1
        float passkit:falloffExponent = 1
        float inputs:intensity = 5
        float inputs:radius = 0.1
        double3 xformOp:translate = (0, 1.5, 0)
        uniform token[] xformOpOrder = ["xformOp:translate"]
    }}

    def Camera "Cam"
    {{
        float focalLength = 24
        float horizontalAperture = 36
        float verticalAperture = 24
        double3 xformOp:translate = (0, 3, 5)
        float3 xformOp:rotateXYZ = (-30, 0, 0)
        uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateXYZ"]
    }}
}}
{rs_block}"""
    path = Path(tmp_path) / name
    path.write_text(text)
    return path


@pytest.fixture
def stage_path(tmp_path) -> Path:
    """A default :func:`make_stage` stage."""
    return make_stage(tmp_path)


@pytest.fixture
def tiny_profile_toml(tmp_path) -> Path:
    """A self-contained tiny desktop-like profile file (no plugin needed)."""
    path = tmp_path / "tiny.toml"
    path.write_text('name = "tiny"\ninherits = "desktop"\n\n[resolution]\nbackbuffer = [40, 30]\ninternal = [40, 30]\n')
    return path
