"""The suite's markers, applied and kept true (a pytest plugin: ``tests/conftest.py`` loads it; ``docs/testing.md``).

* ``gl``: a test using the fixture ``gl``, ``passkit_render`` or
  ``passkit_assert_matches``, or a fixture decorated ``@renders`` (directly or
  through another fixture), or a matrix cell, gets it here; a module whose
  tests all render says ``pytestmark = pytest.mark.gl``; any other test says
  ``@pytest.mark.gl``. A test without it that asks for the GL context
  (``gl_context()``) or creates one, in this process or in a child process
  started through ``subprocess`` or multiprocessing's spawn
  (``tests/gl_probe/sitecustomize.py``), fails naming where.
* ``browser``: a test using the fixture ``browser`` gets it here.
* ``slow``: said by the test (``@pytest.mark.slow`` or the module's
  ``pytestmark``); the terminal summary lists the unmarked tests whose call
  took more than ``SLOW_S`` seconds (a list, never a failure: speed is
  not asserted).
* ``fast``: given here to every test with none of the three, so
  ``python -m pytest -n 2 -m fast`` is the subset that needs no GL, no browser and
  little time.
"""

from __future__ import annotations

import importlib.util
import json
import os
import tempfile
from pathlib import Path

import pytest

GL_FIXTURES = frozenset({"gl", "passkit_render", "passkit_assert_matches"})
BROWSER_FIXTURES = frozenset({"browser"})
SLOW_S = 5.0
GL_PROBE = Path(__file__).resolve().parent / "gl_probe"
NODEID_VAR, PROBE_VAR = "PASSKIT_TEST_NODEID", "PASSKIT_TEST_GL_PROBE"

_PROBE_FILE = pytest.StashKey[Path]()
_SAVED = pytest.StashKey[tuple]()
_probe: dict[str, str | None] = {"log": None, "test": None}  # the probe file, the running test's node id
_asked: set[str] = set()  # node ids of the tests that called gl_context() in this process
_slow_unmarked: list[tuple[float, str]] = []


def renders(fixture_function):
    """Declare a fixture that renders (a server, a matrix run): every test that uses it is marked ``gl``.

    Put it under ``@pytest.fixture``::

        @pytest.fixture(scope="module")
        @renders
        def server(...): ...
    """
    fixture_function.passkit_renders = True
    return fixture_function


def _uses_a_rendering_fixture(item) -> bool:
    info = getattr(item, "_fixtureinfo", None)
    return info is not None and any(getattr(d.func, "passkit_renders", False) for defs in info.name2fixturedefs.values() for d in defs)


class _NotingLock:
    """Stands in for ``gl_context``'s lock: every call of ``gl_context()`` enters it, under whatever name it was imported."""

    def __init__(self, lock):
        self.lock = lock

    def __enter__(self):
        if _probe["test"]:
            _asked.add(_probe["test"])
        return self.lock.__enter__()

    def __exit__(self, *exc):
        return self.lock.__exit__(*exc)


def probed(env) -> dict[str, str]:
    """``env`` (a child's environment) with the probe's variables and folder, while a test runs."""
    env = dict(env)
    if _probe["log"] and _probe["test"]:
        env[PROBE_VAR], env[NODEID_VAR] = _probe["log"], _probe["test"]
        paths = env.get("PYTHONPATH", "").split(os.pathsep)
        if str(GL_PROBE) not in paths:
            env["PYTHONPATH"] = os.pathsep.join([str(GL_PROBE), *filter(None, paths)])
    return env


def _popen_init(init):
    """``subprocess.Popen.__init__`` whose child gets the probe, also when the test gave an environment of its own."""

    def __init__(self, *args, **kwargs):
        if _probe["test"] and len(args) < 11:  # env is keyword here (args, bufsize, ... cwd come before it)
            kwargs["env"] = probed(os.environ if kwargs.get("env") is None else kwargs["env"])
        init(self, *args, **kwargs)

    return __init__


def _spawnv_passfds(spawn):
    """``multiprocessing``'s spawn (matrix workers): the child inherits ``os.environ``, probed for the call."""

    def spawnv_passfds(*args, **kwargs):
        saved = dict(os.environ)
        os.environ.update(probed(os.environ))
        try:
            return spawn(*args, **kwargs)
        finally:
            for key in set(os.environ) - set(saved):
                del os.environ[key]
            os.environ.update(saved)

    return spawnv_passfds


def pytest_configure(config):
    """Watch GL here (``gl_context()`` calls, context creation) and in child processes (a probe file, ``tests/gl_probe``)."""
    import multiprocessing.util
    import subprocess

    import moderngl

    from passkit.core.gpu import device

    spec = importlib.util.spec_from_file_location("passkit_gl_probe", GL_PROBE / "sitecustomize.py")
    probe = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(probe)
    probe.wrap(moderngl)
    if not isinstance(device._context_lock, _NotingLock):
        assert hasattr(device._context_lock, "acquire"), "tests/marking.py: gl_context() has no _context_lock to watch"
        device._context_lock = _NotingLock(device._context_lock)
    fd, log = tempfile.mkstemp(prefix="passkit-gl-probe-", suffix=".jsonl")
    os.close(fd)
    config.stash[_PROBE_FILE] = Path(log)
    _probe["log"] = os.environ[PROBE_VAR] = log
    config.stash[_SAVED] = (subprocess.Popen.__init__, multiprocessing.util.spawnv_passfds)
    subprocess.Popen.__init__ = _popen_init(subprocess.Popen.__init__)
    multiprocessing.util.spawnv_passfds = _spawnv_passfds(multiprocessing.util.spawnv_passfds)


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(config, items):
    """Mark by fixture, and ``fast`` where no kind is marked, before ``-m`` deselects."""
    for item in items:
        names = set(getattr(item, "fixturenames", ()))
        if names & GL_FIXTURES or item.get_closest_marker("passkit_cell") or _uses_a_rendering_fixture(item):
            item.add_marker(pytest.mark.gl)
        if names & BROWSER_FIXTURES:
            item.add_marker(pytest.mark.browser)
        if not any(item.get_closest_marker(kind) for kind in ("gl", "browser", "slow")):
            item.add_marker(pytest.mark.fast)


def gl_uses(item) -> list[str]:
    """Where ``item`` used GL so far: ``"this process"``, and ``"child <argv>"`` per child process that made a context."""
    uses = {"this process"} if item.nodeid in _asked else set()
    log = item.config.stash.get(_PROBE_FILE, None)
    if log is not None and log.is_file():
        for line in log.read_text(encoding="utf-8").splitlines():
            record = json.loads(line)
            if record["test"] == item.nodeid:
                uses.add("this process" if record["pid"] == os.getpid() else "child " + _command(record["argv"]))
    return sorted(uses)


def _command(argv: list[str]) -> str:
    """A child's command line, short: ``python -m passkit render ...``."""
    words = [os.path.basename(argv[0]), *(word if len(word) <= 50 else word[:50] + "..." for word in argv[1:4])]
    return " ".join(words) + (" ..." if len(argv) > 4 else "")


@pytest.hookimpl(wrapper=True)
def pytest_runtest_setup(item):
    _probe["test"] = os.environ[NODEID_VAR] = item.nodeid
    return (yield)


@pytest.hookimpl(wrapper=True)
def pytest_runtest_call(item):
    result = yield
    if item.get_closest_marker("gl") is None:
        uses = gl_uses(item)
        if uses:
            pytest.fail(f"{item.nodeid} used a GL context ({'; '.join(uses)}) but is not marked gl: give it the gl fixture, "
                        "@pytest.mark.gl, or `pytestmark = pytest.mark.gl` for a whole module (docs/testing.md)", pytrace=False)
    return result


@pytest.hookimpl(wrapper=True)
def pytest_runtest_teardown(item, nextitem):
    try:
        return (yield)
    finally:
        _probe["test"] = None
        os.environ.pop(NODEID_VAR, None)


def pytest_runtest_logreport(report):
    """Time the calls of tests not marked slow (here, or as an xdist worker reports them); setup is left out, where
    a session fixture's one-off cost (the test plugin's install) lands on whichever test comes first."""
    if report.when == "call" and "slow" not in report.keywords and report.duration > SLOW_S:
        _slow_unmarked.append((report.duration, report.nodeid))


def pytest_terminal_summary(terminalreporter):
    if _slow_unmarked:
        terminalreporter.section(f"over {SLOW_S:g} s without the slow marker (docs/testing.md)")
        for seconds, nodeid in sorted(_slow_unmarked, reverse=True):
            terminalreporter.write_line(f"{seconds:7.1f} s  {nodeid}")
