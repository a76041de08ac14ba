"""Several renders at once: separate processes all succeed, the same output path ends as one whole image, and a
session (or the process's GL context) used from a second thread is an error naming both threads, not a crash."""

from __future__ import annotations

import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest
from scenes import tiny_profile

from passkit.core.output.image import read_image
from passkit.core.renderer import Session
from passkit.errors import PasskitError

pytestmark = pytest.mark.gl

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_parallel_processes_writing_one_path_leave_one_whole_image(tmp_path):
    out = tmp_path / "same.png"
    profile = tiny_profile(tmp_path, 48, 32)
    procs = [subprocess.Popen([sys.executable, "-m", "passkit", "render", str(ROOT / "stages" / "basic.usda"), "-o", str(out), "--profile", str(profile)],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for _ in range(3)]
    results = [(p.wait(timeout=300), p.stderr.read()) for p in procs]
    assert all(code == 0 for code, _ in results), results
    assert [p.name for p in tmp_path.iterdir() if p.suffix == ".png"] == ["same.png"]  # no temporary file left
    pixels, _ = read_image(str(out))
    assert pixels.ndim == 3 and pixels.shape[2] >= 3 and np.isfinite(pixels).all()


def _in_thread(fn):
    caught = []

    def run():
        try:
            fn()
        except BaseException as err:  # noqa: BLE001 - handed to the test
            caught.append(err)

    t = threading.Thread(target=run)
    t.start()
    t.join()
    return caught[0] if caught else None


def test_a_session_used_from_another_thread_is_an_error(tmp_path, gl):
    session = Session(str(ROOT / "stages" / "basic.usda"), str(tiny_profile(tmp_path, 48, 32)), "forward")
    try:
        err = _in_thread(lambda: session.scene_at(session.default_time()))
        assert isinstance(err, PasskitError) and "Session.scene_at called from thread" in str(err) and "processes" in str(err)
        session.scene_at(session.default_time())  # its own thread still works
    finally:
        session.close()


def test_the_gl_context_is_refused_to_a_second_thread(tmp_path, gl):
    def other_session():
        s = Session(str(ROOT / "stages" / "basic.usda"), str(tiny_profile(tmp_path, 48, 32)), "forward")
        s.prepare(s.compile())

    err = _in_thread(other_session)
    assert isinstance(err, PasskitError) and "OpenGL context belongs to thread" in str(err), err
