"""The benchmark scripts run end to end in a short mode and write valid JSON and Markdown.

Timings are never compared with a bound. What is asserted is what the scripts claim about
their own numbers: counts equal to what was asked, derived fields consistent with the raw
ones they are computed from, deterministic counters (pixels shaded, triangles, casters)
equal where the variants cannot change them, and tables that show the measured numbers.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
QUICK_FRAMES = 2  # benchmarks/report.py: --quick measures 2 frames per variant


def has_row(table: str, *cells: str) -> bool:
    """Whether a Markdown table line starts with these cells, in order."""
    head = "| " + " | ".join(cells) + " |"
    return any(line.startswith(head) for line in table.splitlines())


def check_bench_result(res: dict, *, frames: int = QUICK_FRAMES, profile: str | None = None, pipeline: str | None = None, settings: dict | None = None) -> None:
    """One ``passkit.core.bench.bench`` result: what was asked for, and its derived numbers."""
    assert res["frames"] == frames
    if profile is not None:
        assert res["profile"] == profile
    if pipeline is not None:
        assert res["pipeline"] == pipeline
    if settings is not None:
        assert res["settings"] == settings
    assert res["fps"] == pytest.approx(1000.0 / res["frame_ms"])
    assert res["frame_ms_p5"] <= res["frame_ms"] <= res["frame_ms_p95"]
    assert set(res["passes_cpu_ms"]) == set(res["passes_ms"]) == set(res["passes_work_ms"])  # the loops ran the same passes


def run_quick(script: str, out: Path, *args: str, timeout: int = 300) -> subprocess.CompletedProcess:
    """``benchmarks/<script>.py --quick --out OUT ARGS``; asserts it exits 0 (stderr shown on failure)."""
    proc = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / f"{script}.py"), "--quick", "--out", str(out), *args],
        capture_output=True, text=True, timeout=timeout,
    )
    assert proc.returncode == 0, proc.stderr[-4000:]
    return proc


def lpp_variant_settings() -> dict[str, tuple[str, str, dict]]:
    """benchmarks/lpp_comparisons.py's variants: label -> (stage, pipeline, settings)."""
    out = {f"layout={x}": ("lights_30.usda", "lpp", {"lpp.gbuffer.layout": x}) for x in ("depth", "packed")}
    out |= {f"precision={b}": ("lights_30.usda", "lpp", {"lpp.gbuffer.layout": "depth", "lpp.gbuffer.precision": str(b)}) for b in (8, 16)}
    out |= {f"stencil={m}": ("lights_30.usda", "lpp", {"lpp.stencil": m}) for m in ("off", "full", "simple", "silhouette")}
    out |= {f"falloff={f}": ("lights_30.usda", "lpp", {"lpp.falloff": f}) for f in ("linear", "inverse-quadratic")}
    out |= {f"lights={n} {p}": (f"lights_{n}.usda", p, {}) for n in (3, 30, 100, 300) for p in ("lpp", "forward")}
    return out


def check_lpp_comparisons(data: dict, table: str) -> None:
    variants = data["variants"]
    expected = lpp_variant_settings()
    assert set(variants) == set(expected)
    for label, (stage, pipeline, settings) in expected.items():
        res = variants[label]
        check_bench_result(res, frames=data["frames"], profile="iphone4s", pipeline=pipeline, settings=settings)
        assert Path(res["scene"]).name == stage
    for n in (3, 30, 100, 300):  # lights_N.usda: N point lights and one sun
        assert variants[f"lights={n} lpp"]["lights"] == variants[f"lights={n} forward"]["lights"] == n + 1
    shaded = {label: res["counters"].get("lpp.lights", {}).get("shaded_pixels") for label, res in variants.items()}
    # the G-buffer layout, normal precision and marking shader cannot change which pixels a volume shades
    # (the default lpp.stencil = auto culls with the stencil on a GPU and draws silhouettes on llvmpipe: one of the two)
    same = ("layout=depth", "layout=packed", "precision=8", "precision=16", "falloff=linear", "lights=30 lpp")
    assert len({shaded[label] for label in same}) == 1 and shaded["layout=depth"] in (shaded["stencil=simple"], shaded["stencil=silhouette"])
    assert shaded["stencil=silhouette"] > shaded["stencil=off"]  # the flat polygon passes surfaces behind the sphere near its rim
    assert shaded["stencil=full"] == shaded["stencil=simple"] > 0
    assert shaded["stencil=off"] > shaded["stencil=simple"]  # without the stencil, surfaces in front of a volume are shaded too
    assert shaded["falloff=inverse-quadratic"] > 5 * shaded["falloff=linear"]  # the observation of "Light Pre Pass Renderer on iPhone", as a pixel count
    assert shaded["lights=3 lpp"] < shaded["lights=30 lpp"] < shaded["lights=100 lpp"] < shaded["lights=300 lpp"]
    assert all(shaded[f"lights={n} forward"] is None for n in (3, 30, 100, 300))  # forward counts nothing
    assert [row["lights"] for row in data["scaling"]] == [3, 30, 100, 300]
    for row in data["scaling"]:
        n = row["lights"]
        assert row["lpp"] == variants[f"lights={n} lpp"]["frame_ms"] and row["forward"] == variants[f"lights={n} forward"]["frame_ms"]
        assert row["ratio"] == pytest.approx(row["lpp"] / row["forward"])
        assert has_row(table, str(n), f"{row['lpp']:.2f}", f"{row['forward']:.2f}", f"{row['ratio']:.2f}")
    point_lights = 30
    for falloff in ("linear", "inverse-quadratic"):
        res = variants[f"falloff={falloff}"]
        assert has_row(table, falloff, f"{res['passes_ms']['lpp.lights']:.2f}", f"{shaded[f'falloff={falloff}'] / point_lights:.0f}")
    ratio = shaded["falloff=inverse-quadratic"] / shaded["falloff=linear"]
    assert f"| {ratio:.2f} |" in table
    for label in same[:4] + ("stencil=full", "stencil=simple", "stencil=off"):
        assert has_row(table, label, f"{variants[label]['frame_ms']:.2f}")


@pytest.mark.gl
@pytest.mark.slow
def test_lpp_comparisons_quick(tmp_path):
    run_quick("lpp_comparisons", tmp_path)
    data = json.loads((tmp_path / "lpp_comparisons.json").read_text())
    assert data["frames"] == QUICK_FRAMES and data["profile"] == "iphone4s"
    check_lpp_comparisons(data, (tmp_path / "lpp_comparisons.md").read_text())


@pytest.mark.gl
@pytest.mark.slow
def test_skinning_bench_quick(tmp_path):
    run_quick("skinning_bench", tmp_path, "--copies", "1")
    data = json.loads((tmp_path / "skinning_bench.json").read_text())
    assert data["copies"] == 1 and data["frames"] == QUICK_FRAMES
    assert [(c["pipeline"], c["profile"]) for c in data["cases"]] == [("lpp", "iphone4s"), ("forward", "iphone4s"), ("lpp", "desktop")]
    table = (tmp_path / "skinning_bench.md").read_text()
    for case in data["cases"]:
        skinned, baked = case["skinned"], case["baked"]
        for res in (skinned, baked):
            check_bench_result(res, profile=case["profile"], pipeline=case["pipeline"], settings={})
        # baking moves points, never topology or the pipeline: the same triangles through the same passes
        assert skinned["triangles"] == baked["triangles"] > 0 and skinned["lights"] == baked["lights"] == 2
        assert list(skinned["passes_ms"]) == list(baked["passes_ms"])
        for name, ms in skinned["passes_ms"].items():
            b = baked["passes_ms"][name]
            assert has_row(table, case["pipeline"], case["profile"], name, f"{ms:.2f}", f"{b:.2f}", f"{ms - b:+.2f}")
        assert has_row(table, case["pipeline"], case["profile"], "frame", f"{skinned['frame_ms']:.2f}", f"{baked['frame_ms']:.2f}")


def test_footik_bench_quick(tmp_path):
    run_quick("footik_bench", tmp_path)
    data = json.loads((tmp_path / "footik_bench.json").read_text())
    assert data["quick"] is True and data["baseline"] is None
    assert [r["characters"] for r in data["stages"].values()] == [1, 4]
    table = (tmp_path / "footik_bench.md").read_text()
    for label, r in data["stages"].items():
        assert (r["frames"], r["rounds"]) == (4, 1)  # --quick: 4 frames x 1 round
        assert r["per_character_ms"] == pytest.approx(r["modify_ms"] / r["characters"])
        assert r["cold_per_character_ms"] == pytest.approx(r["cold_ms"] / r["characters"])
        assert r["modify_ms"] <= r["modify_ms_p95"]
        assert has_row(table, label, str(r["characters"]), f"{r['modify_ms']:.2f}", f"{r['modify_ms_p95']:.2f}", f"{r['per_character_ms']:.2f}")
    assert [r["legs"] for r in data["solver"]] == [2, 16, 1000, 10000]
    for r in data["solver"]:
        assert r["us_per_leg"] == pytest.approx(r["ms"] * 1e3 / r["legs"])
        assert has_row(table, str(r["legs"]), f"{r['ms']:.3f}", f"{r['us_per_leg']:.3f}")
    own = [r["own_us_per_frame"] for r in data["profile"]]
    assert own == sorted(own, reverse=True) and 0 < sum(r["share"] for r in data["profile"]) <= 1 + 1e-9
    assert "ms per character per frame" in table


@pytest.mark.slow
def test_triangulate_bench_quick(tmp_path):
    run_quick("triangulate_bench", tmp_path)  # exits non-zero if the seed scene's triangles changed
    data = json.loads((tmp_path / "triangulate_bench.json").read_text())
    extraction = data["extraction"]
    assert extraction["triangles"] == 41852
    table = (tmp_path / "triangulate_bench.md").read_text()
    assert "iphone_demo extraction (41,852 triangles)" in table
    for clock in ("cpu", "wall"):
        e = extraction[clock]
        assert e["ratio"] == pytest.approx(e["after_ms"] / e["before_ms"])
        assert has_row(table, clock, f"{e['before_ms']:.2f}", f"{e['after_ms']:.2f}", f"{e['ratio']:.3f}")
    faces = data["per_face"]
    assert {name: r["corners"] for name, r in faces.items()} == {"convex hexagon": 6, "L hexagon": 6, "24-corner comb": 24}
    assert "earcut_us_per_face" not in faces["convex hexagon"]  # convex: the fan, no earcut
    fan = faces["convex hexagon"]["us_per_face"]
    for name in ("L hexagon", "24-corner comb"):
        r = faces[name]
        assert r["earcut_us_per_face"] == pytest.approx(r["us_per_face"] - fan)
        assert has_row(table, name, str(r["corners"]), f"{r['us_per_face']:.2f}", f"{r['earcut_us_per_face']:.2f}")


POST_VARIANTS = {
    "basic combined=true": ("basic.usda", "iphone4s", {"post.combined": "true"}),
    "basic combined=false": ("basic.usda", "iphone4s", {"post.combined": "false"}),
    "lights_30 combined=true": ("lights_30.usda", "iphone4s", {"post.combined": "true"}),
    "lights_30 combined=false": ("lights_30.usda", "iphone4s", {"post.combined": "false"}),
    "basic grade=backbuffer": ("basic.usda", "iphone4s", {"post.grade": "backbuffer"}),
    "basic bloom.filter=nearest": ("basic.usda", "iphone4s", {"post.bloom.filter": "nearest"}),
    "basic bloom.filter=bilinear": ("basic.usda", "iphone4s", {"post.bloom.filter": "bilinear"}),
    "basic bloom off": ("basic.usda", "iphone4s", {"post.bloom.intensity": "0"}),
    "basic iphone4 combined=true": ("basic.usda", "iphone4", {}),
}


def check_post_comparison(data: dict, table: str) -> None:
    variants = data["variants"]
    assert set(variants) == set(POST_VARIANTS)
    for label, (stage, profile, settings) in POST_VARIANTS.items():
        res = variants[label]
        check_bench_result(res, frames=data["frames"], profile=profile, pipeline="lpp", settings=settings)
        assert Path(res["scene"]).name == stage
        post = sum(ms for name, ms in res["passes_ms"].items() if name.startswith("post."))
        assert res["post_ms"] == pytest.approx(post)
        assert res["post_share"] == pytest.approx(post / sum(res["passes_ms"].values()))
        assert has_row(table, label, f"{res['frame_ms']:.2f}", f"{res['post_ms']:.2f}", f"{100 * res['post_share']:.1f} %")
    separate = set(variants["basic combined=false"]["passes_ms"])
    assert {"post.bloom_add", "post.tonemap", "post.photofilter", "post.present"} <= separate
    for label in ("basic combined=true", "lights_30 combined=true", "basic grade=backbuffer", "basic iphone4 combined=true"):
        assert not {"post.bloom_add", "post.tonemap", "post.photofilter"} & set(variants[label]["passes_ms"])
    assert "post.bloom" not in variants["basic bloom off"]["passes_ms"]  # intensity 0: the graph culls the bloom
    for stem in ("basic", "lights_30"):
        a, b = variants[f"{stem} combined=true"]["post_ms"], variants[f"{stem} combined=false"]["post_ms"]
        assert has_row(table, stem, f"{a:.2f}", f"{b:.2f}", f"{b / a:.2f}")


@pytest.mark.gl
@pytest.mark.slow
def test_post_comparison_quick(tmp_path):
    run_quick("post_comparison", tmp_path)
    data = json.loads((tmp_path / "post_comparison.json").read_text())
    assert data["frames"] == QUICK_FRAMES
    check_post_comparison(data, (tmp_path / "post_comparison.md").read_text())


def _strict_json(path: Path):
    """Parse ``path`` as strict JSON: NaN / Infinity (Python's extension) are rejected."""

    def reject(token):
        raise ValueError(f"{path.name}: non-standard JSON constant {token}")

    return json.loads(path.read_text(), parse_constant=reject)


@pytest.mark.gl
@pytest.mark.slow
def test_run_quick(tmp_path):
    """``benchmarks/run.py --quick``: the one benchmark command, end to end, in its CI mode."""
    run_quick("run", tmp_path, timeout=420)
    data = _strict_json(tmp_path / "summary.json")
    assert data["quick"] is True
    assert data["frames"] == {"iphone_demo": 2, "comparisons": 2, "post": 2, "peer": 2, "warmup": 1}
    m = data["machine"]
    seed = data["iphone_demo"]
    assert m["renderer"] == seed["renderer"]  # the machine line names the renderer that measured
    assert m["LP_NUM_THREADS"] == os.environ.get("LP_NUM_THREADS") and m["nproc"] == len(os.sched_getaffinity(0))
    check_bench_result(seed, profile="iphone4s", pipeline="lpp", settings={})
    assert seed["triangles"] == 41852 and {"lpp.gbuffer", "lpp.lights", "lpp.material", "post.present"} <= set(seed["passes_ms"])
    internal = data["internal_resolution"]
    assert internal["360x300"] == seed and internal["480x320"]["profile"] == "iphone4s_internal480"
    small, large = (internal[k]["counters"]["lpp.lights"]["shaded_pixels"] for k in ("360x300", "480x320"))
    # the same light volumes over 480x320 instead of 360x300 internal pixels shade that many times more
    assert large / small == pytest.approx(480 * 320 / (360 * 300), rel=0.02)
    assert internal["480x320"]["render_target_bytes"] > internal["360x300"]["render_target_bytes"]
    check_lpp_comparisons(data["lpp"], (tmp_path / "lpp_comparisons.md").read_text())
    check_post_comparison(data["post"], (tmp_path / "post_comparison.md").read_text())
    assert {"4 cascades, blur", "basic, no blur", "4 cascades, shader compare"} <= set(data["csm"]["variants"])
    fl = data["floor"]
    assert set(fl["passes"]) == set(seed["passes_ms"]) and fl["render_target_bytes"] == seed["render_target_bytes"]
    assert fl["floor_passes_sum_ms"] == pytest.approx(sum(p["floor_ms"] for p in fl["passes"].values()))
    assert all(p["kind"] in ("fullscreen", "geometry", "casters") for p in fl["passes"].values())
    peer = data["peer"]
    if peer["ok"]:
        assert peer["variants"]["no shadows"]["fps"] > 0
        assert peer["light_cap"]["raised_to"] >= peer["lights"]["point"] and peer["light_cap"]["default_per_type"] == 4
    else:
        assert peer["error"]  # the exact reason is recorded and the suite still completes
    comparisons = {(r["comparison"], r["b"]) for r in data["ratios"]}
    assert {("G-buffer layout", "packed"), ("normals", "16-bit"), ("stencil", "off"), ("stencil", "full"), ("falloff", "inverse-quadratic"),
            ("shadows, blur", "basic"), ("shadows, no blur", "basic"), ("shadow compare", "shader"),
            ("internal resolution (iphone_demo)", "480x320"), ("post (basic)", "separate")} <= comparisons
    md = (tmp_path / "summary.md").read_text()
    rows = {(r["comparison"], r["b"]): r for r in data["ratios"]}
    for r in data["ratios"]:
        assert r["ratio"] == pytest.approx(r["b_ms"] / r["a_ms"])
        assert has_row(md, r["comparison"], r["measure"], r["a"], f"{r['a_ms']:.2f}", r["b"], f"{r['b_ms']:.2f}", f"{r['ratio']:.2f}")
    lpp = data["lpp"]["variants"]
    assert rows["G-buffer layout", "packed"]["a_ms"] == lpp["layout=depth"]["frame_ms"]
    assert rows["falloff", "inverse-quadratic"]["b_ms"] == lpp["falloff=inverse-quadratic"]["passes_ms"]["lpp.lights"]
    assert rows["internal resolution (iphone_demo)", "480x320"]["b_ms"] == internal["480x320"]["frame_ms"]
    moving = data["iphone_demo_animated"]
    assert moving["frames"] == 11 and moving["time_codes"] == [1.0, 12.0]  # --quick: time codes 1..12, the first apart
    assert moving["fps"] == pytest.approx(1000.0 / moving["frame_ms"])
    assert moving["full_extractions"] == 1
    # each crate the physics sets moving gets its own vertex arrays (it leaves the merged casters), once: 27 rigid bodies
    assert moving["gl_objects"]["first"] <= moving["gl_objects"]["last"] <= moving["gl_objects"]["first"] + 27
    targets = data["targets"]
    assert [t["goal"] for t in targets] == [">= 30", ">= 0.9", ">= 12", "<= 1.6"]
    assert targets[0]["measured"] == seed["fps"] and targets[1]["measured"] == pytest.approx(seed["frame_ms"] / moving["frame_ms_median"])
    assert targets[3]["measured"] == pytest.approx(seed["frame_ms"] / fl["floor_frame_ms"])
    for t, met in zip(targets, (seed["fps"] >= 30, seed["frame_ms"] >= 0.9 * moving["frame_ms_median"], None, seed["frame_ms"] / fl["floor_frame_ms"] <= 1.6)):
        if t["measured"] is None:
            assert t["met"] is None and not peer["ok"]
        elif met is not None:
            assert t["met"] is met
    for heading in ("## Targets", "## iphone_demo under iphone4s", "## iphone_demo animated (the sequence loop)", "## The comparisons of \"Light Pre Pass Renderer on iPhone\", as ratios", "## Internal resolution",
                    "## Floor", "## Peer: pyrender", "## Light scaling", "## Shadows", "## HDR post"):
        assert heading in md
    assert has_row(md, f"{seed['frame_ms']:.2f}", f"{seed['frame_ms_p5']:.2f}", f"{seed['frame_ms_p95']:.2f}", f"{seed['fps']:.1f}")
    for name, ms in seed["passes_ms"].items():
        counters = ", ".join(f"{k} {v}" for k, v in seed["counters"].get(name, {}).items()) or "-"
        assert has_row(md, name, f"{ms:.2f}") and f"| {counters} |" in md
    assert "LP_NUM_THREADS" in md and f"nproc {m['nproc']}" in md
    for name in ("lpp_comparisons", "csm_comparisons", "post_comparison", "floor", "peer_pyrender"):
        _strict_json(tmp_path / f"{name}.json")


def _check_trace(path: Path, passes: list[str]) -> None:
    trace = _strict_json(path)
    events = [e for e in trace["traceEvents"] if e["ph"] == "X"]
    assert [e["name"] for e in events] == passes  # one complete event per executed pass, in execution order
    for index, e in enumerate(events):
        assert {"name", "ph", "ts", "dur", "pid", "tid", "args"} <= set(e)
        assert e["args"]["index"] == index and e["dur"] == pytest.approx(e["args"]["ms"] * 1e3)  # microseconds of the pass's ms
    # laid out back to back from the first pass's start (passkit.core.bench.chrome_trace)
    assert all(b["ts"] == pytest.approx(a["ts"] + a["dur"]) for a, b in zip(events, events[1:]))
    assert trace["otherData"]["frame_ms"] > 0 and trace["otherData"]["timing"] in ("finish", "query")


@pytest.mark.gl
def test_bench_trace(tmp_path):
    from passkit.core.bench import bench

    out = tmp_path / "frame.trace.json"
    res = bench(str(ROOT / "stages" / "basic.usda"), frames=2, warmup=1, trace=str(out))
    _check_trace(out, list(res["passes_ms"]))


@pytest.mark.gl
def test_cli_bench_trace(tmp_path, capsys):
    from passkit.cli import main

    out = tmp_path / "cli.trace.json"
    assert main(["bench", str(ROOT / "stages" / "basic.usda"), "--pipeline", "forward", "--frames", "2", "--trace", str(out), "--json", str(tmp_path / "b.json")]) == 0
    res = json.loads((tmp_path / "b.json").read_text())
    _check_trace(out, list(res["passes_ms"]))
    assert "trace of one frame" in capsys.readouterr().out
    assert main(["bench", str(ROOT / "stages" / "basic.usda"), "--frames", "2", "--trace", str(tmp_path / "missing" / "t.json")]) == 2


@pytest.mark.gl
@pytest.mark.slow
def test_instancing_bench_quick(tmp_path):
    run_quick("instancing_bench", tmp_path)
    data = json.loads((tmp_path / "instancing_bench.json").read_text())
    assert data["instances"] == 500 and data["prototype_triangles"] == 200
    rows = data["profiles"]
    assert set(rows) == {"desktop", "desktop, instancing off", "iphone4s"}
    # every copy drawn: 200 triangles per instance plus the ground's 2
    assert all(row["triangles"] == 500 * 200 + 2 for row in rows.values())
    assert set(rows["desktop"]["passes_ms"]) == set(rows["desktop, instancing off"]["passes_ms"])
    table = (tmp_path / "instancing_bench.md").read_text()
    base = rows["desktop"]["frame_ms"]
    for label, row in rows.items():
        assert row["ms_per_instance"] == pytest.approx(row["frame_ms"] / 500)
        assert row["ratio_to_desktop_instanced"] == pytest.approx(row["frame_ms"] / base)
        assert has_row(table, label, f"{row['frame_ms']:.1f}", f"{row['ms_per_instance'] * 1e3:.2f}", f"{row['cpu_ms']:.1f}", f"{row['python_ms']:.1f}",
                       f"{row['ratio_to_desktop_instanced']:.2f}")


@pytest.mark.gl
@pytest.mark.slow
def test_matrix_bench_quick(tmp_path):
    run_quick("matrix_bench", tmp_path)
    data = json.loads((tmp_path / "matrix_bench.json").read_text())
    assert data["cells"] == 8 and data["repeats"] == 1  # --quick: 2 stages x 2 profiles x 2 pipelines, once
    assert data["new"]["outcomes"] == {"new": 8} and data["pass"]["outcomes"] == {"pass": 8}
    assert data["bare_cell_ms"]["mean"] == pytest.approx(data["bare_ms"] / 8) and data["bare_cell_ms"]["mean"] <= data["bare_cell_ms"]["max"] < data["bare_ms"]
    table = (tmp_path / "matrix_bench.md").read_text()
    for run in ("new", "pass"):
        r = data[run]
        assert r["overhead"] == pytest.approx(data["workers"] * r["wall_s"] * 1e3 / data["bare_ms"]) and r["overhead_all"] == [r["overhead"]]
        assert r["cells_per_minute"] == pytest.approx(8 / r["wall_s"] * 60)
        assert r["run_wall_s"] <= r["wall_s"]  # the run's own clock lies inside the command's
        assert has_row(table, run, f"8 {run}", f"{r['wall_s']:.1f}", f"{r['cells_ms'] / 1e3:.1f}", f"{r['overhead']:.2f}", f"{r['cells_per_minute']:.0f}")


@pytest.mark.gl
@pytest.mark.slow
def test_sequence_bench_quick(tmp_path):
    run_quick("sequence_bench", tmp_path, timeout=600)
    data = json.loads((tmp_path / "sequence_bench.json").read_text())
    short, long_, hundred, thousand = data["lengths"]
    assert data["lengths"] == [6, 12, 6, 12]  # --quick
    seq = data["sequence"]
    assert set(seq) == {"6", "12"} and all(seq[n]["written"] == int(n) for n in seq)  # one PNG per frame asked for
    static, animated, t = data["static"], data["animated"], data["targets"]
    assert static["fps"] == pytest.approx(1000.0 / static["frame_ms"]) and animated["fps"] == pytest.approx(1000.0 / animated["frame_ms"])
    assert animated["frames"] == 47  # the seed scene's time codes 1..48, the first frame apart
    still = data["animated_no_physics"]
    assert still["gl_objects"]["first"] == still["gl_objects"]["last"]  # residency: nothing leaks
    # with physics, each crate that starts moving gets its own vertex arrays (it leaves the merged casters), once
    crates = 27
    assert still["gl_objects"]["first"] <= animated["gl_objects"]["first"] <= animated["gl_objects"]["last"] <= animated["gl_objects"]["first"] + crates
    assert animated["full_extractions"] == 1 and animated["uploads_per_frame"] == 0
    assert animated["physics_ms"] > 0 and still["physics_ms"] < animated["physics_ms"]
    assert t["physics_fps_ratio"] == pytest.approx(animated["fps"] / still["fps"])
    # 6 and 12 frames are too close for the steady-state difference to mean anything: only its arithmetic is held
    assert data["steady_fps"] == pytest.approx((long_ - short) / (seq[str(long_)]["wall_s"] - seq[str(short)]["wall_s"]))
    assert t["sequence_vs_static"] == pytest.approx(data["steady_fps"] / static["fps"])
    assert t["rss_long_minus_short_mb"] == pytest.approx(seq[str(long_)]["peak_rss_mb"] - seq[str(short)]["peak_rss_mb"])
    assert t["animated_fps"] == animated["fps"]
    table = (tmp_path / "sequence_bench.md").read_text()
    assert has_row(table, "static `bench` (one time code)", f"{static['fps']:.1f}", f"{static['frame_ms']:.1f}")
    assert has_row(table, "PNG sequence fps / static fps", f"{t['sequence_vs_static']:.2f}")
    assert has_row(table, str(long_), f"{seq[str(long_)]['wall_s']:.1f}", f"{seq[str(long_)]['peak_rss_mb']:.0f}")


@pytest.mark.gl
@pytest.mark.slow
def test_view_bench_quick(tmp_path):
    run_quick("view_bench", tmp_path, timeout=600)
    data = json.loads((tmp_path / "view_bench.json").read_text())
    orbit, browser, play, bench = data["orbit_socket"], data["orbit_chromium"], data["play_socket"], data["bench"]
    for run in (orbit, browser, play):
        assert run["frames"] >= 1 and run["fps"] == pytest.approx(run["frames"] / run["seconds"])
    assert orbit["size"] == [480, 320] and bench["profile"] == "iphone4s" and bench["frames"] == 5  # --quick
    assert orbit["frames"] + orbit["dropped"] <= orbit["requests"] + 1  # every request rendered once at most
    assert play["dropped"] == 0 and play["frames"] <= play["requests"] <= play["frames"] + 2  # the next time code on each frame
    assert data["viewer_vs_bench"] == pytest.approx(orbit["fps"] / bench["fps"])
    assert data["transport"]["raw_bytes"] == 480 * 320 * 4 and 0 < data["transport"]["png_bytes"] < data["transport"]["raw_bytes"]
    table = (tmp_path / "view_bench.md").read_text()
    assert has_row(table, "orbit, WebSocket client at 60 Hz", f"{orbit['fps']:.1f}", str(orbit["frames"]), str(orbit["requests"]), str(orbit["dropped"]))
    assert has_row(table, "play (walkers, foot IK)", f"{play['fps']:.1f}", str(play["frames"]))


@pytest.mark.gl
def test_frame_ab_compares_a_revision_and_settings_with_their_work():
    """``frame_ab.py``: variants of one revision share its tree; every row has a value and a ratio per variant."""
    proc = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "frame_ab.py"), str(ROOT / "stages" / "basic.usda"), "--variant", "a",
         "--variant", "b@HEAD", "--variant", "c@HEAD:post.bloom.intensity=0", "--rounds", "1", "--frames", "1"],
        capture_output=True, text=True, timeout=300,
    )
    assert proc.returncode == 0, proc.stderr[-4000:]
    rows = {line.split("|")[1].strip(): line.split("|")[2:-1] for line in proc.stdout.splitlines() if line.startswith("| ") and "---" not in line}
    assert len(rows["CPU work, all threads"]) == 3 * 2 + 3  # value and ratio per variant, then the CPU columns
    assert float(rows["CPU work, all threads"][0]) > 0 and rows["CPU work, all threads"][1].strip() == "1.00"
    assert "post.bloom" in rows and "lpp.lights" in rows


@pytest.mark.gl
@pytest.mark.slow
def test_animated_ab_reports_the_ratio_and_the_cpu_beyond_a_static_frame():
    proc = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "animated_ab.py"), str(ROOT / "stages" / "footik_demo.usda"), "--variant", "a", "--rounds", "1"],
        capture_output=True, text=True, timeout=600,
    )
    assert proc.returncode == 0, proc.stderr[-4000:]
    row = next(line for line in proc.stdout.splitlines() if line.startswith("| a |")).split("|")[2:-1]
    static_ms, step_ms, ratio = float(row[0]), float(row[1]), float(row[2].split()[0])
    assert static_ms > 0 and step_ms > 0 and 0 < ratio < 1.5  # a step does at least a static frame's work, give or take noise
    assert float(row[3]) > 0  # the foot IK modifier and the sync ran in every step
