"""benchmarks/many_mesh_bench.py's stage is what its table says: distinct meshes, none instanced, the rear grid outside the view."""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

import many_mesh_bench  # noqa: E402

from passkit.core.renderer import Session  # noqa: E402


def test_the_stage_holds_distinct_meshes_and_its_rear_grid_lies_outside_the_view(tmp_path):
    stage = tmp_path / "rocks.usdc"
    counts = many_mesh_bench.write_stage(stage, front=(8, 6), behind=(8, 3))
    assert counts["meshes"] == 72 and counts["triangles"] == 72 * 1984 + 2
    session = Session(str(stage), "desktop", None, "/Cam")
    scene = session.scene_at(session.default_time())
    rocks = [m for m in scene.meshes if m.path != "/Ground"]
    assert len(rocks) == 72 and all(m.instances is None for m in rocks)  # nothing folded into instancing
    assert len({m.positions.tobytes() for m in rocks}) == 72  # every rock its own vertex data
    visible, triangles = many_mesh_bench.visible_counts(stage, "desktop")
    assert visible == 8 * 6 + 1  # the front grid and the ground in view, the rear grid (24 rocks, a third) outside
    assert triangles == 48 * 1984 + 2
