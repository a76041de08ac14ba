"""tests/marking.py keeps the markers true: a test that uses GL without ``gl`` fails, wherever the context is made;
fixtures mark by themselves; ``-m fast`` is what is left. Run on a small suite of its own in a child pytest."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

pytest_plugins = ["pytester"]
pytestmark = pytest.mark.gl  # the inner suite's tests make contexts, in its process and in children of it

TESTS = Path(__file__).resolve().parent

SUITE = '''
import subprocess
import sys

import pytest

from passkit.core.gpu.device import gl_context

CHILD = "import moderngl; moderngl.create_standalone_context(backend='egl', require=330)"


def test_asks_unmarked():
    gl_context()


@pytest.mark.gl
def test_asks_marked():
    gl_context()


def test_child_unmarked():
    subprocess.run([sys.executable, "-c", CHILD], check=True)


def test_child_of_its_own_environment_unmarked():
    subprocess.run([sys.executable, "-c", CHILD], check=True, env={"PATH": "/usr/bin:/bin", "PYTHONPATH": ""})


def test_by_fixture(gl):
    assert gl is gl_context()


def test_no_gl():
    assert 1 + 1 == 2


@pytest.mark.slow
def test_said_slow():
    pass
'''


@pytest.fixture
def inner(pytester, monkeypatch):
    """A child pytest over SUITE with the four markers, the plugin and a ``gl`` fixture."""
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(TESTS), *filter(None, [os.environ.get("PYTHONPATH")])]))
    pytester.makeini("[pytest]\naddopts = --strict-markers -p no:cacheprovider\nmarkers =\n    gl: x\n    browser: x\n    slow: x\n    fast: x\n")
    pytester.makeconftest("pytest_plugins = ['marking']\n\nimport pytest\n\n\n@pytest.fixture(scope='session')\ndef gl():\n"
                          "    from passkit.core.gpu.device import gl_context\n\n    return gl_context()\n")
    pytester.makepyfile(test_suite=SUITE)
    return lambda *args: pytester.runpytest_subprocess("-p", "no:xdist", *args)


def test_unmarked_gl_fails_naming_where(inner):
    result = inner("-q", "-rf")
    result.assert_outcomes(passed=4, failed=3)
    out = result.stdout.str()
    assert "test_suite.py::test_asks_unmarked used a GL context (this process) but is not marked gl" in out
    python = os.path.basename(sys.executable)  # the child's argv[0] as the message names it (python, python3, ...)
    assert f"test_suite.py::test_child_of_its_own_environment_unmarked used a GL context (child {python} -c" in out
    assert f"test_suite.py::test_child_unmarked used a GL context (child {python} -c import moderngl; moderngl.create_standalone_contex...) but is not marked gl" in out


def test_fast_is_what_is_not_marked(inner):
    result = inner("-q", "-m", "fast")
    result.assert_outcomes(passed=1, failed=3, deselected=3)  # the unmarked GL tests run, and fail, in the fast subset
    result = inner("-q", "-m", "gl")
    result.assert_outcomes(passed=2, deselected=5)  # test_asks_marked, test_by_fixture (marked by its fixture)
