"""benchmarks/soak.py: the sampled rows and the slope it reports (the long run itself is a benchmark)."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
import soak  # noqa: E402


def test_slope_per_100_frames_leaves_the_warm_up_out():
    rows = [{"frame": 100, "v": 1000.0}, {"frame": 200, "v": 10.0}, {"frame": 300, "v": 12.0}, {"frame": 400, "v": 14.0}]
    assert soak.slope_per_100(rows, "v") == pytest.approx(2.0)


def test_a_short_soak_samples_every_block(gl):
    rows = soak.soak(frames=6, every=3)
    assert [r["frame"] for r in rows] == [3, 6]
    assert all(r["rss_kb"] > 10_000 and r["gl_objects"] > 0 and r["frame_ms"] > 0 for r in rows)
    assert rows[0]["gl_objects"] == rows[1]["gl_objects"]  # the sync reuses what it uploaded
