"""The same render twice, in two processes, gives identical pixels (PNG and EXR), for every sample stage."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scenes import tiny_profile

from passkit.core.image import read_image

ROOT = Path(__file__).resolve().parents[1]
STAGES = sorted(p.name for p in (ROOT / "stages").glob("*.usda"))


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
