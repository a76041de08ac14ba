"""The same render twice, in two processes, gives identical pixels (PNG and EXR), for every sample stage; and a matrix
run on worker processes gives the same images twice."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from matrices import SAMPLE_STAGES
from scenes import tiny_profile

from passkit.core.output.image import read_image

pytestmark = [pytest.mark.gl, pytest.mark.slow]

ROOT = Path(__file__).resolve().parents[1]
STAGES = [p.name for p in SAMPLE_STAGES]


def _render(stage: str, out: Path, profile: Path) -> np.ndarray:
    proc = subprocess.run([sys.executable, "-m", "passkit", "render", str(ROOT / "stages" / stage), "-o", str(out), "--profile", str(profile)],
                          capture_output=True, text=True, timeout=600, check=False)
    assert proc.returncode == 0, proc.stderr
    return read_image(str(out))[0]


@pytest.mark.parametrize("stage", STAGES)
def test_two_processes_render_identical_pixels(tmp_path, stage):
    profile = tiny_profile(tmp_path, 64, 48, inherits="iphone4s")
    for suffix in (".png", ".exr"):
        a = _render(stage, tmp_path / f"a{suffix}", profile)
        b = _render(stage, tmp_path / f"b{suffix}", profile)
        assert a.shape == b.shape and np.array_equal(a, b), f"{stage} {suffix}: {np.abs(a.astype(float) - b).max()}"


def test_a_matrix_run_with_workers_gives_identical_images_twice(tmp_path, cli_env):
    """Every sample stage under two profiles and both pipelines, on two worker processes, twice: the same pixels."""
    from matrices import write_matrix

    matrix = write_matrix(tmp_path / "m", stages=SAMPLE_STAGES, profiles=("iphone4s", "desktop"),
                          pipelines=("lpp", "forward"), extra="")
    images = {}
    for run in ("a", "b"):
        out = tmp_path / run
        proc = subprocess.run([sys.executable, "-m", "passkit", "matrix", "run", str(matrix), "--out", str(out), "--workers", "2"],
                              env=cli_env, capture_output=True, text=True, timeout=900, check=False)
        assert proc.returncode in (0, 1), proc.stderr  # 1: no references yet, every cell "new"
        images[run] = {p.relative_to(out).as_posix(): read_image(str(p))[0] for p in sorted((out / "images").rglob("*.png"))}
    assert len(images["a"]) >= len(STAGES) * 4 and images["a"].keys() == images["b"].keys()
    differ = [name for name in images["a"] if not np.array_equal(images["a"][name], images["b"][name])]
    assert not differ, differ
