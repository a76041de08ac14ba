"""benchmarks/device_run.sh on a machine without an accelerator: its renderer check says so in one line and exits 0.

The measurements themselves need a GPU (the script refuses to time a software
rasteriser); here the check that guards them is what can be tested.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "benchmarks" / "device_run.sh"


def run_script(tmp_path: Path, python: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "OUT": str(tmp_path / "out"), "PYTHON": python}
    return subprocess.run(["bash", str(SCRIPT)], capture_output=True, text=True, env=env, timeout=120)


def test_the_script_parses():
    assert subprocess.run(["bash", "-n", str(SCRIPT)], capture_output=True).returncode == 0


@pytest.mark.gl
def test_on_llvmpipe_the_renderer_check_reports_it_and_exits_0(tmp_path):
    res = run_script(tmp_path, sys.executable)
    renderer = json.loads((tmp_path / "out" / "renderer.json").read_text())["gl_renderer"]
    assert "llvmpipe" in renderer  # this machine has no GPU: Mesa's software rasteriser
    assert res.returncode == 0, res.stderr
    lines = res.stdout.splitlines()
    assert len(lines) == 1 and lines[0].startswith("device_run: no accelerator:") and renderer in lines[0]
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["renderer.json"]  # nothing was measured


def test_without_passkit_it_says_so_and_fails(tmp_path):
    empty = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(empty)], check=True)
    res = run_script(tmp_path, str(empty / "bin" / "python"))
    assert res.returncode == 1
    assert res.stdout.strip().startswith("device_run: passkit cannot be imported")
