"""benchmarks/floor.py floors each pass with what the real pass draws in the same frame.

A geometry pass's floor draws the parts the real pass drew (the opaque pass the visible
opaque parts, the blended pass only the blended ones), and a pass that drew nothing has
a floor of nothing: so real / floor per pass compares like with like. No timing is
asserted; what is checked is which draws the floor recorded and makes.
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

import floor  # noqa: E402

from scenes import tiny_profile  # noqa: E402
from test_frustum_culling import culling_stage  # noqa: E402


@pytest.mark.gl
@pytest.mark.parametrize("pipeline", ["forward", "lpp"])
def test_the_floor_draws_what_each_pass_drew(tmp_path, pipeline):
    profile = tiny_profile(tmp_path, 48, 32, inherits="iphone4s")
    with_glass = floor.run(culling_stage(tmp_path / "glass.usda"), str(profile), pipeline, frames=1, warmup=0, log=lambda *_: None)
    passes = with_glass["passes"]
    assert passes["forward.transparent"]["does"].startswith("the blended parts")
    opaque = "lpp.gbuffer" if pipeline == "lpp" else "forward.shade"
    assert passes[opaque]["does"].startswith("the visible opaque and masked parts")
    assert passes["shlight.dome"]["does"].startswith("nothing") and passes["shlight.dome"]["floor_ms"] < passes[opaque]["floor_ms"]


@pytest.mark.gl
def test_a_pass_that_drew_nothing_has_a_floor_of_nothing(tmp_path):
    stage = tmp_path / "opaque.usda"
    text = culling_stage(tmp_path / "glass.usda").read_text()
    stage.write_text(text.replace("float inputs:opacity = 0.5", "float inputs:opacity = 1"))
    profile = tiny_profile(tmp_path, 48, 32, inherits="iphone4s")
    res = floor.run(stage, str(profile), "lpp", frames=1, warmup=0, log=lambda *_: None)
    assert res["passes"]["forward.transparent"]["does"].startswith("nothing")
    assert res["passes"]["lpp.material"]["does"].startswith("the visible opaque and masked parts")
