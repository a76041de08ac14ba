"""The benchmark scripts run end to end in a short mode and write valid JSON and Markdown (timings are not asserted)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def run_quick(script: str, out: Path, *args: str, timeout: int = 300) -> subprocess.CompletedProcess:
    """``benchmarks/<script>.py --quick --out OUT ARGS``; asserts it exits 0 (stderr shown on failure)."""
    proc = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / f"{script}.py"), "--quick", "--out", str(out), *args],
        capture_output=True, text=True, timeout=timeout,
    )
    assert proc.returncode == 0, proc.stderr[-4000:]
    return proc


def test_lpp_comparisons_quick(tmp_path):
    run_quick("lpp_comparisons", tmp_path)
    data = json.loads((tmp_path / "lpp_comparisons.json").read_text())
    assert {"layout=depth", "layout=packed", "stencil=off", "stencil=full", "stencil=simple", "falloff=inverse-quadratic"} <= set(data["variants"])
    assert [row["lights"] for row in data["scaling"]] == [3, 30, 100, 300]
    for res in data["variants"].values():
        assert res["frame_ms"] > 0 and res["python_ms"] >= 0
    inverse = data["variants"]["falloff=inverse-quadratic"]["counters"]["lpp.lights"]["shaded_pixels"]
    linear = data["variants"]["falloff=linear"]["counters"]["lpp.lights"]["shaded_pixels"]
    assert inverse > linear  # the post's observation, as a pixel count (deterministic, not a timing)
    table = (tmp_path / "lpp_comparisons.md").read_text()
    assert table.count("|---|") >= 3 and "lpp / forward" in table


def test_skinning_bench_quick(tmp_path):
    run_quick("skinning_bench", tmp_path, "--copies", "1")
    data = json.loads((tmp_path / "skinning_bench.json").read_text())
    assert [(c["pipeline"], c["profile"]) for c in data["cases"]] == [("lpp", "iphone4s"), ("forward", "iphone4s"), ("lpp", "desktop")]
    for case in data["cases"]:
        for kind in ("skinned", "baked"):
            assert case[kind]["frame_ms"] > 0 and case[kind]["passes_ms"]
    table = (tmp_path / "skinning_bench.md").read_text()
    assert "| skinning ms |" in table and "lpp.gbuffer" in table


def test_footik_bench_quick(tmp_path):
    run_quick("footik_bench", tmp_path)
    data = json.loads((tmp_path / "footik_bench.json").read_text())
    assert [r["characters"] for r in data["stages"].values()] == [1, 4]
    for r in data["stages"].values():
        assert r["per_character_ms"] > 0
    assert all(r["us_per_leg"] > 0 for r in data["solver"])
    table = (tmp_path / "footik_bench.md").read_text()
    assert table.count("|---|") >= 2 and "ms per character per frame" in table


def test_triangulate_bench_quick(tmp_path):
    run_quick("triangulate_bench", tmp_path)  # exits non-zero if the seed scene's triangles changed
    data = json.loads((tmp_path / "triangulate_bench.json").read_text())
    assert data["extraction"]["triangles"] == 41720
    for clock in ("cpu", "wall"):
        assert data["extraction"][clock]["before_ms"] > 0 and data["extraction"][clock]["after_ms"] > 0
    assert set(data["per_face"]) == {"convex hexagon", "L hexagon", "24-corner comb"}
    assert all(r["us_per_face"] > 0 for r in data["per_face"].values())
    table = (tmp_path / "triangulate_bench.md").read_text()
    assert "|---|" in table and "seed_scene extraction" in table


def test_post_comparison_quick(tmp_path):
    run_quick("post_comparison", tmp_path)
    data = json.loads((tmp_path / "post_comparison.json").read_text())
    variants = data["variants"]
    assert {"basic combined=true", "basic combined=false", "lights_30 combined=true", "lights_30 combined=false"} <= set(variants)
    for res in variants.values():
        assert res["frame_ms"] > 0 and 0 < res["post_share"] < 1 and res["post_ms"] > 0
    separate = set(variants["basic combined=false"]["passes_ms"])
    assert {"post.bloom_add", "post.tonemap", "post.photofilter", "post.present"} <= separate
    assert not {"post.bloom_add", "post.tonemap", "post.photofilter"} & set(variants["basic combined=true"]["passes_ms"])
    table = (tmp_path / "post_comparison.md").read_text()
    assert table.count("|---|") >= 2 and "separate / combined" in table


def _strict_json(path: Path):
    """Parse ``path`` as strict JSON: NaN / Infinity (Python's extension) are rejected."""

    def reject(token):
        raise ValueError(f"{path.name}: non-standard JSON constant {token}")

    return json.loads(path.read_text(), parse_constant=reject)


def test_run_quick(tmp_path):
    """``benchmarks/run.py --quick``: the one benchmark command, end to end, in its CI mode."""
    run_quick("run", tmp_path, timeout=420)
    data = _strict_json(tmp_path / "summary.json")
    assert data["quick"] is True
    m = data["machine"]
    assert m["renderer"] and m["nproc"] >= 1 and "LP_NUM_THREADS" in m
    seed = data["seed_scene"]
    assert seed["frame_ms"] > 0 and seed["frame_ms_p5"] <= seed["frame_ms"] <= seed["frame_ms_p95"]
    assert seed["render_target_bytes"] > 0 and seed["cpu_ms"] > 0 and seed["python_ms"] >= 0
    assert {"lpp.gbuffer", "lpp.lights", "lpp.material", "post.present"} <= set(seed["passes_ms"])
    internal = data["internal_resolution"]
    assert internal["480x320"]["render_target_bytes"] > internal["360x300"]["render_target_bytes"]
    assert [row["lights"] for row in data["lpp"]["scaling"]] == [3, 30, 100, 300]
    assert {"4 cascades, blur", "basic, no blur", "4 cascades, shader compare"} <= set(data["csm"]["variants"])
    assert {"basic combined=true", "basic combined=false"} <= set(data["post"]["variants"])
    fl = data["floor"]
    assert set(fl["passes"]) == set(seed["passes_ms"]) and fl["floor_frame_ms"] > 0
    assert all(p["floor_ms"] > 0 and p["kind"] in ("fullscreen", "geometry", "casters") for p in fl["passes"].values())
    peer = data["peer"]
    if peer["ok"]:
        assert peer["variants"]["no shadows"]["fps"] > 0
        assert peer["light_cap"]["raised_to"] >= peer["lights"]["point"] and peer["light_cap"]["default_per_type"] == 4
    else:
        assert peer["error"]  # the exact reason is recorded and the suite still completes
    comparisons = {(r["comparison"], r["b"]) for r in data["ratios"]}
    assert {("G-buffer layout", "packed"), ("normals", "16-bit"), ("stencil", "off"), ("stencil", "full"), ("falloff", "inverse-quadratic"),
            ("shadows, blur", "basic"), ("shadows, no blur", "basic"), ("shadow compare", "shader"),
            ("internal resolution (seed_scene)", "480x320"), ("post (basic)", "separate")} <= comparisons
    assert [t["goal"] for t in data["targets"]] == [">= 30", ">= 30", ">= 10", "<= 2"]
    moving = data["seed_scene_animated"]
    assert moving["frames"] == 11 and moving["fps"] > 0 and moving["full_extractions"] == 1
    assert moving["gl_objects"]["first"] == moving["gl_objects"]["last"]
    for t in data["targets"]:
        assert t["met"] in (True, False, None)
    md = (tmp_path / "summary.md").read_text()
    for heading in ("## Targets", "## seed_scene under iphone4s", "## seed_scene animated (the sequence loop)", "## The post's comparisons, as ratios", "## Internal resolution",
                    "## Floor", "## Peer: pyrender", "## Light scaling", "## Shadows", "## HDR post"):
        assert heading in md
    assert "LP_NUM_THREADS" in md and "nproc" in md and md.count("|---|") >= 10
    for name in ("lpp_comparisons", "csm_comparisons", "post_comparison", "floor", "peer_pyrender"):
        _strict_json(tmp_path / f"{name}.json")


def _check_trace(path: Path, passes: list[str]) -> None:
    trace = _strict_json(path)
    events = [e for e in trace["traceEvents"] if e["ph"] == "X"]
    assert [e["name"] for e in events] == passes  # one complete event per executed pass, in execution order
    for e in events:
        assert {"name", "ph", "ts", "dur", "pid", "tid", "args"} <= set(e)
        assert e["dur"] > 0 and e["ts"] >= 0
    assert all(a["ts"] + a["dur"] <= b["ts"] + 1e-6 for a, b in zip(events, events[1:]))  # no overlap


def test_bench_trace(tmp_path):
    from passkit.core.bench import bench

    out = tmp_path / "frame.trace.json"
    res = bench(str(ROOT / "stages" / "basic.usda"), frames=2, warmup=1, trace=str(out))
    _check_trace(out, list(res["passes_ms"]))


def test_cli_bench_trace(tmp_path, capsys):
    from passkit.cli import main

    out = tmp_path / "cli.trace.json"
    assert main(["bench", str(ROOT / "stages" / "basic.usda"), "--pipeline", "forward", "--frames", "2", "--trace", str(out), "--json", str(tmp_path / "b.json")]) == 0
    res = json.loads((tmp_path / "b.json").read_text())
    _check_trace(out, list(res["passes_ms"]))
    assert "trace of one frame" in capsys.readouterr().out
    assert main(["bench", str(ROOT / "stages" / "basic.usda"), "--frames", "2", "--trace", str(tmp_path / "missing" / "t.json")]) == 2


def test_instancing_bench_quick(tmp_path):
    run_quick("instancing_bench", tmp_path)
    data = json.loads((tmp_path / "instancing_bench.json").read_text())
    assert data["instances"] == 500
    rows = data["profiles"]
    assert set(rows) == {"desktop", "desktop, instancing off", "iphone4s"}
    # every copy drawn: 200 triangles per instance plus the ground's 2
    assert all(row["triangles"] == 500 * 200 + 2 for row in rows.values())
    assert all(row["frame_ms"] > 0 and row["ms_per_instance"] == pytest.approx(row["frame_ms"] / 500) for row in rows.values())


def test_matrix_bench_quick(tmp_path):
    run_quick("matrix_bench", tmp_path)
    data = json.loads((tmp_path / "matrix_bench.json").read_text())
    assert data["cells"] == 8 and data["bare_ms"] > 0
    assert data["new"]["outcomes"] == {"new": 8} and data["pass"]["outcomes"] == {"pass": 8}
    for run in ("new", "pass"):
        assert data[run]["overhead"] > 0 and data[run]["cells_per_minute"] > 0
    assert "workers x wall / bare" in (tmp_path / "matrix_bench.md").read_text()


def test_sequence_bench_quick(tmp_path):
    run_quick("sequence_bench", tmp_path, timeout=600)
    data = json.loads((tmp_path / "sequence_bench.json").read_text())
    assert data["static"]["fps"] > 0 and data["animated"]["fps"] > 0 and data["steady_fps"] > 0
    assert data["animated"]["gl_objects"]["first"] == data["animated"]["gl_objects"]["last"]  # residency: nothing leaks
    assert data["animated"]["full_extractions"] == 1 and data["animated"]["uploads_per_frame"] == 0
    assert set(data["targets"]) >= {"sequence_vs_static", "rss_long_minus_short_mb", "animated_fps"}
    assert "PNG sequence fps / static fps" in (tmp_path / "sequence_bench.md").read_text()
