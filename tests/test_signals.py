"""SIGTERM and SIGINT during ``render --frames``: the frames already written stay whole, nothing partial or
temporary is left, the exit status is 143 / 130, and one line says how many frames were written."""

from __future__ import annotations

import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from scenes import tiny_profile

from passkit.core.output.image import read_image

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.gl
@pytest.mark.parametrize("sig, status", [(signal.SIGTERM, 143), (signal.SIGINT, 130)], ids=["SIGTERM", "SIGINT"])
def test_a_signal_stops_a_sequence_between_whole_frames(tmp_path, sig, status):
    out = tmp_path / "frames"
    out.mkdir()
    profile = tiny_profile(tmp_path, 48, 32)
    proc = subprocess.Popen([sys.executable, "-m", "passkit", "render", str(ROOT / "stages" / "footik_demo.usda"), "--frames", "1:400",
                             "-o", str(out / "f_####.png"), "--profile", str(profile)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 600  # a bound for a hang: the signal goes once 3 frames are written
    while len(list(out.glob("f_*.png"))) < 3:
        assert proc.poll() is None, "the render ended before the signal"
        assert time.monotonic() < deadline, "no 3 frames written in 600 s"
        time.sleep(0.05)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == status, err
    lines = [ln for ln in err.splitlines() if ln.startswith("passkit: error:")]
    assert len(lines) == 1 and "Traceback" not in err, err
    written = int(re.search(r"stopped after (\d+) of 400 frames written", lines[0]).group(1))
    files = sorted(p.name for p in out.iterdir())
    assert files == [f"f_{i:04d}.png" for i in range(1, written + 1)]  # no temporary file, no gap, no partial frame
    shapes = set()
    for name in files:  # each file decodes whole
        pixels, _ = read_image(str(out / name))
        assert np.isfinite(pixels).all()
        shapes.add(pixels.shape)
    assert len(shapes) == 1
