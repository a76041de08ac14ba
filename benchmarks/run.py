"""passkit's benchmark suite: one command, one run, JSON plus one Markdown document.

    python benchmarks/run.py                 # full (several minutes on 2 cores)
    python benchmarks/run.py --quick         # CI: 2 frames per measurement (well under a minute)
    python benchmarks/run.py --out DIR       # default benchmarks/results

Writes ``DIR/summary.json`` (every raw result) and ``DIR/summary.md`` (every
table), plus the per-topic files the topic scripts write on their own
(``lpp_comparisons``, ``csm_comparisons``, ``post_comparison``, ``floor``,
``peer_pyrender``, each ``.json``; the first three also ``.md``). Sections, all
measured in this one process one after the other (the peer in a child
process), so compare within a run, as ratios:

1. ``iphone_demo`` under ``iphone4s``: median frame ms and its p5/p95 over at
   least 100 frames after warm-up, fps, per-pass ms, the issuing thread's CPU
   ms and the Python-only ms per frame, render-target memory.
2. Internal resolution 360x300 (iphone4s) vs 480x320 (a temporary profile
   inheriting iphone4s with ``internal = [480, 320]``), iphone_demo.
3. The comparisons of "Light Pre Pass Renderer on iPhone" (``lpp_comparisons.run``): G-buffer
   layout, normal precision, stencil modes, falloff, and light scaling
   3/30/100/300 point lights, lpp vs forward.
4. Shadows (``csm_comparisons.run``): 4 cascades vs basic, each with and without
   blur, hardware vs shader compare.
5. HDR post (``post_comparison.run``): combined vs separate.
6. A peer: pyrender rendering the same content (``peer_pyrender.py``), or the
   exact reason it could not.
7. The floor (``floor.run``): the same compiled graph with minimal passes.
8. Targets (measured, never asserted): iphone_demo >= 30 fps; the animated loop
   >= 0.9 x the static frame's fps; >= 12 x pyrender's fps; frame <= 1.6 x floor.

The same command runs unchanged on a machine with a GPU: per-pass times then
come from timer queries (``bench``'s ``auto`` timing) and the floor keeps
finish-and-clock. ``docs/benchmarks.md`` explains every table and how to read
llvmpipe numbers.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))

import csm_comparisons  # noqa: E402
import floor  # noqa: E402
import lpp_comparisons  # noqa: E402
import post_comparison  # noqa: E402

from passkit import __version__  # noqa: E402
from passkit.core.output.image import write_text_atomic  # noqa: E402
from passkit.core.bench import bench, bench_animated  # noqa: E402

SEED = ROOT / "stages" / "iphone_demo.usda"
PROFILE = "iphone4s"
TARGET_FPS = 30.0
TARGET_ANIMATED_RATIO = 0.9  # the sequence loop's fps over the static frame's
TARGET_PEER_RATIO = 12.0
TARGET_FLOOR_RATIO = 1.6
PEER_VARIANT = "no shadows"  # the peer's cheapest frame: the ratio target is judged against it


def machine(renderer: str) -> dict:
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        cores = os.cpu_count()
    try:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True, timeout=10).stdout.strip() or None
    except (OSError, subprocess.SubprocessError):
        commit = None
    return {
        "renderer": renderer,
        "nproc": cores,
        "cpu_count": os.cpu_count(),
        "LP_NUM_THREADS": os.environ.get("LP_NUM_THREADS"),
        "python": platform.python_version(),
        "platform": platform.platform(),
        "passkit": __version__,
        "commit": commit,
    }


def machine_line(m: dict) -> str:
    lp = m["LP_NUM_THREADS"] if m["LP_NUM_THREADS"] is not None else "unset (llvmpipe default: one rasteriser thread per CPU)"
    return (
        f"Machine: renderer `{m['renderer']}`; nproc {m['nproc']} (of {m['cpu_count']} CPUs); LP_NUM_THREADS {lp}; "
        f"Python {m['python']}; {m['platform']}; passkit {m['passkit']}" + (f" at {m['commit']}" if m["commit"] else "") + "."
    )


def internal_profile(folder: Path) -> Path:
    path = folder / "iphone4s_internal480.toml"
    path.write_text(
        'name = "iphone4s_internal480"\ninherits = "iphone4s"\n'
        'description = "iphone4s with the internal buffers at the back-buffer size (benchmark variant)"\n'
        'source = "benchmarks/run.py: the internal-resolution comparison"\n\n'
        "[resolution]\ninternal = [480, 320]\n"
    )
    return path


def run_peer(frames: int, warmup: int, quick: bool, folder: Path, log=print) -> dict:
    """pyrender in a child process (its EGL context must not meet passkit's); errors are recorded, never raised."""
    out = folder / "peer_pyrender.json"
    cmd = [sys.executable, str(HERE / "peer_pyrender.py"), "--stage", str(SEED), "--frames", str(frames), "--warmup", str(warmup), "--json", str(out)]
    if quick:
        cmd.append("--no-shadows")
    env = {**os.environ, "PYOPENGL_PLATFORM": os.environ.get("PYOPENGL_PLATFORM", "egl")}
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=240 if quick else 600, env=env)
    except subprocess.TimeoutExpired as err:
        return {"ok": False, "error": f"peer_pyrender.py timed out after {err.timeout} s"}
    for line in proc.stderr.splitlines():
        if line.startswith("  pyrender"):
            log(line)
    if proc.returncode != 0 or not out.exists():
        tail = (proc.stderr or proc.stdout).strip().splitlines()[-1:] or ["(no output)"]
        return {"ok": False, "error": f"peer_pyrender.py exit {proc.returncode}: {tail[0]}"}
    return json.loads(out.read_text())


# -- tables ----------------------------------------------------------------------------

def _f(v, spec=".2f") -> str:
    return "-" if v is None or v != v else format(v, spec)


def seed_markdown(res: dict) -> str:
    lines = [
        f"Stage `{Path(res['scene']).name}`: {res['triangles']} triangles, {res['lights']} lights; pipeline `{res['pipeline']}`, "
        f"profile `{res['profile']}`; {res['frames']} frames per loop after warm-up; per-pass timing `{res['timing']}`.",
        "",
        "| frame ms (median) | p5 | p95 | fps | CPU ms / frame (issuing thread) | Python ms / frame (draws stubbed) | render targets |",
        "|---|---|---|---|---|---|---|",
        f"| {res['frame_ms']:.2f} | {res['frame_ms_p5']:.2f} | {res['frame_ms_p95']:.2f} | {res['fps']:.1f} | {res['cpu_ms']:.2f} | "
        f"{res['python_ms']:.2f} | {res['render_target_bytes'] / 1024:.0f} KiB ({res['render_target_bytes']} bytes) |",
        "",
        "| pass | ms (median) | share of the sum | counters |",
        "|---|---|---|---|",
    ]
    total = sum(res["passes_ms"].values())
    for name, ms in res["passes_ms"].items():
        counters = ", ".join(f"{k} {v}" for k, v in res["counters"].get(name, {}).items()) or "-"
        lines.append(f"| {name} | {ms:.2f} | {ms / total:.0%} | {counters} |")
    lines.append(f"| sum of passes | {total:.2f} | 100% | |")
    return "\n".join(lines) + "\n"


def ratio_rows(summary: dict) -> list[dict]:
    """The comparisons of "Light Pre Pass Renderer on iPhone", one row each: variant A vs B, the measure compared, B / A."""
    rows = []

    def add(comparison, measure, a_label, a, b_label, b):
        rows.append({"comparison": comparison, "measure": measure, "a": a_label, "a_ms": a, "b": b_label, "b_ms": b, "ratio": b / a if a else float("nan")})

    v = summary["lpp"]["variants"]
    lights = lambda r: r["passes_ms"].get("lpp.lights", float("nan"))  # noqa: E731
    add("G-buffer layout", "frame ms", "depth", v["layout=depth"]["frame_ms"], "packed", v["layout=packed"]["frame_ms"])
    add("normals", "frame ms", "8-bit", v["precision=8"]["frame_ms"], "16-bit", v["precision=16"]["frame_ms"])
    add("stencil", "lpp.lights ms", "simple", lights(v["stencil=simple"]), "full", lights(v["stencil=full"]))
    add("stencil", "lpp.lights ms", "simple", lights(v["stencil=simple"]), "off", lights(v["stencil=off"]))
    add("falloff", "lpp.lights ms", "linear", lights(v["falloff=linear"]), "inverse-quadratic", lights(v["falloff=inverse-quadratic"]))
    p = summary["post"]["variants"]
    for stem in ("basic", "lights_30"):
        add(f"post ({stem})", "post ms", "combined", p[f"{stem} combined=true"]["post_ms"], "separate", p[f"{stem} combined=false"]["post_ms"])
    c = summary["csm"]["variants"]
    add("shadows, blur", "shadow ms", "4 cascades", c["4 cascades, blur"]["shadow_ms"], "basic", c["basic, blur"]["shadow_ms"])
    add("shadows, no blur", "shadow ms", "4 cascades", c["4 cascades, no blur"]["shadow_ms"], "basic", c["basic, no blur"]["shadow_ms"])
    add("shadow compare", "shadow ms", "hardware", c["4 cascades, hardware compare"]["shadow_ms"], "shader", c["4 cascades, shader compare"]["shadow_ms"])
    i = summary["internal_resolution"]
    add("internal resolution (iphone_demo)", "frame ms", "360x300", i["360x300"]["frame_ms"], "480x320", i["480x320"]["frame_ms"])
    return rows


def ratios_markdown(rows: list[dict]) -> str:
    lines = ["| comparison | measure | A | A ms | B | B ms | B / A |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['comparison']} | {r['measure']} | {r['a']} | {_f(r['a_ms'])} | {r['b']} | {_f(r['b_ms'])} | {_f(r['ratio'])} |")
    return "\n".join(lines) + "\n"


def internal_markdown(i: dict) -> str:
    a, b = i["360x300"], i["480x320"]
    lines = ["| internal | frame ms | fps | render targets | " + " | ".join(a["passes_ms"]) + " |", "|---|---|---|---|" + "---|" * len(a["passes_ms"])]
    for label, r in (("360x300", a), ("480x320", b)):
        lines.append(f"| {label} | {r['frame_ms']:.2f} | {r['fps']:.1f} | {r['render_target_bytes'] / 1024:.0f} KiB | " + " | ".join(_f(r["passes_ms"].get(n)) for n in a["passes_ms"]) + " |")
    lines.append(f"| 480x320 / 360x300 | {b['frame_ms'] / a['frame_ms']:.2f} | | {b['render_target_bytes'] / a['render_target_bytes']:.2f} | "
                 + " | ".join(_f(b["passes_ms"].get(n, float("nan")) / ms) for n, ms in a["passes_ms"].items()) + " |")
    return "\n".join(lines) + "\n"


def peer_markdown(peer: dict, seed: dict) -> str:
    if not peer.get("ok"):
        return f"pyrender did not run here: `{peer.get('error', 'unknown error')}`. passkit: {seed['fps']:.1f} fps.\n"
    cap = peer["light_cap"]
    lines = [
        f"pyrender {peer['pyrender_version']} on `{peer['renderer']}` (PYOPENGL_PLATFORM={peer['PYOPENGL_PLATFORM']}), "
        f"{peer['width']}x{peer['height']}, {peer['meshes']} meshes, {peer['triangles']} triangles, lights {peer['lights']}.",
        f"Light cap: pyrender's default is {cap['default_per_type']} lights per type (the nearest to each mesh node); raised with "
        f"`{cap['how']}`; shader arrays after the raise [directional, spot, point] = {cap['shader_max_lights [directional, spot, point]']}; "
        f"raising it changes {100 * cap['pixels_changed_by_raising_cap']:.1f} % of the pixels.",
        "",
        "| renderer | variant | frame ms (median) | p5 | p95 | fps | passkit fps / this fps |",
        "|---|---|---|---|---|---|---|",
        f"| passkit | lpp, iphone4s, 4-cascade sun shadow, HDR post | {seed['frame_ms']:.2f} | {seed['frame_ms_p5']:.2f} | {seed['frame_ms_p95']:.2f} | {seed['fps']:.1f} | 1.00 |",
    ]
    for label, r in peer["variants"].items():
        if "error" in r:
            lines.append(f"| pyrender | {label} | failed: `{r['error']}` | | | | |")
        else:
            lines.append(f"| pyrender | {label} | {r['frame_ms']:.2f} | {r['frame_ms_p5']:.2f} | {r['frame_ms_p95']:.2f} | {r['fps']:.2f} | {seed['fps'] / r['fps']:.1f} |")
    lines += ["", "Limits of the peer, as measured here:", ""] + [f"* {item}" for item in peer["limits"]]
    if peer.get("compat_shims"):
        lines += [f"* compatibility shim applied: {s}" for s in peer["compat_shims"]]
    return "\n".join(lines) + "\n"


def animated_markdown(res: dict) -> str:
    return (
        f"`passkit bench --animated` over time codes {res['time_codes'][0]:g}..{res['time_codes'][1]:g} ({res['frames']} frames after the first, "
        f"{res['first_frame_ms']:.0f} ms): {res['frame_ms']:.2f} ms a frame, {res['fps']:.1f} fps.\n\n"
        "| modifiers ms | sync ms | draw ms | read-back ms | full extractions | uploads / frame | GL objects first / last |\n|---|---|---|---|---|---|---|\n"
        f"| {res['modifiers_ms']:.2f} | {res['sync_ms']:.2f} | {res['draw_ms']:.2f} | {res['readback_ms']:.2f} | {res['full_extractions']} | "
        f"{res['uploads_per_frame']:.2f} | {res['gl_objects']['first']} / {res['gl_objects']['last']} |\n"
    )


def targets(summary: dict) -> list[dict]:
    seed, peer, fl = summary["iphone_demo"], summary["peer"], summary["floor"]
    moving = summary["iphone_demo_animated"]
    rows = [
        {"target": "iphone_demo fps under iphone4s", "measured": seed["fps"], "goal": f">= {TARGET_FPS:g}", "met": seed["fps"] >= TARGET_FPS},
        {"target": "iphone_demo static frame ms / animated (bench --animated) frame ms, medians", "measured": seed["frame_ms"] / moving["frame_ms_median"],
         "goal": f">= {TARGET_ANIMATED_RATIO:g}", "met": seed["frame_ms"] / moving["frame_ms_median"] >= TARGET_ANIMATED_RATIO},
    ]
    pv = peer.get("variants", {}).get(PEER_VARIANT, {}) if peer.get("ok") else {}
    if "fps" in pv:
        ratio = seed["fps"] / pv["fps"]
        rows.append({"target": f"passkit fps / pyrender fps ({PEER_VARIANT})", "measured": ratio, "goal": f">= {TARGET_PEER_RATIO:g}", "met": ratio >= TARGET_PEER_RATIO})
    else:
        rows.append({"target": f"passkit fps / pyrender fps ({PEER_VARIANT})", "measured": None, "goal": f">= {TARGET_PEER_RATIO:g}", "met": None,
                     "note": peer.get("error") or pv.get("error")})
    ratio = seed["frame_ms"] / fl["floor_frame_ms"]
    rows.append({"target": "iphone_demo frame ms / floor frame ms", "measured": ratio, "goal": f"<= {TARGET_FLOOR_RATIO:g}", "met": ratio <= TARGET_FLOOR_RATIO})
    return rows


def targets_markdown(rows: list[dict]) -> str:
    lines = ["| target | measured | goal | met |", "|---|---|---|---|"]
    for r in rows:
        met = "n/a (" + str(r.get("note")) + ")" if r["met"] is None else ("met" if r["met"] else "not met")
        lines.append(f"| {r['target']} | {_f(r['measured'])} | {r['goal']} | {met} |")
    return "\n".join(lines) + "\n"


def strict(data):
    """``data`` with NaN and infinities as ``null``, so the JSON is strict (RFC 8259), not Python's superset."""
    if isinstance(data, float):
        return data if data == data and abs(data) != float("inf") else None
    if isinstance(data, dict):
        return {str(k): strict(v) for k, v in data.items()}
    if isinstance(data, (list, tuple)):
        return [strict(v) for v in data]
    return data


def _dump(data) -> str:
    return json.dumps(strict(data), indent=2, default=str, allow_nan=False)


def _demote(md: str) -> str:
    """A topic script's Markdown under this document: its title becomes a third-level heading."""
    return "\n".join(("###" + line[1:]) if line.startswith("# ") else line for line in md.splitlines()) + "\n"


def markdown(summary: dict) -> str:
    s = summary
    mode = "quick (2 frames per measurement: a smoke test, not numbers to read)" if s["quick"] else "full"
    parts = [
        "# passkit benchmarks",
        "",
        machine_line(s["machine"]),
        f"Mode: {mode}; run took {s['wall_s']:.0f} s. Every number is from this one run; on a shared machine absolute times drift 20-40% "
        "between runs, so read ratios. Per-pass ms are medians with finish-and-clock timing on software renderers (timer queries on GPUs); "
        "frame ms is the median of unsynchronised frames. See docs/benchmarks.md.",
        "",
        "## Targets (measured, not asserted)",
        "",
        targets_markdown(s["targets"]),
        "## iphone_demo under iphone4s",
        "",
        seed_markdown(s["iphone_demo"]),
        "## iphone_demo animated (the sequence loop)",
        "",
        animated_markdown(s["iphone_demo_animated"]),
        '## The comparisons of "Light Pre Pass Renderer on iPhone", as ratios',
        "",
        "B / A < 1: B is cheaper. Stage `lights_30.usda` for the G-buffer, stencil and falloff rows, `iphone_demo.usda` for shadows and resolution.",
        "",
        ratios_markdown(s["ratios"]),
        "## Internal resolution (iphone_demo)",
        "",
        internal_markdown(s["internal_resolution"]),
        "## Floor: minimal passes on the same targets (iphone_demo)",
        "",
        floor.markdown(s["floor"], s["iphone_demo"]),
        "## Peer: pyrender, same content",
        "",
        peer_markdown(s["peer"], s["iphone_demo"]),
        "## Light scaling, G-buffer, stencil and falloff (lights_N.usda)",
        "",
        _demote(lpp_comparisons.markdown(s["lpp"])),
        "## Shadows (iphone_demo)",
        "",
        _demote(csm_comparisons.markdown(s["csm"])),
        "## HDR post",
        "",
        _demote(post_comparison.markdown(s["post"])),
    ]
    return "\n".join(parts)


def run(quick: bool, out: Path, frames: int | None = None, peer: bool = True, log=print) -> dict:
    t_start = time.perf_counter()
    if quick:
        seed_frames, cmp_frames, post_frames, warmup, peer_frames = 2, 2, 2, 1, 2
    else:
        seed_frames, cmp_frames, post_frames, warmup, peer_frames = max(frames or 120, 100), frames or 50, frames or 30, 10, 20
    summary: dict = {"quick": quick, "frames": {"iphone_demo": seed_frames, "comparisons": cmp_frames, "post": post_frames, "peer": peer_frames, "warmup": warmup}}
    with tempfile.TemporaryDirectory(prefix="passkit-bench-") as tmp:
        tmp = Path(tmp)
        log(f"passkit benchmarks ({'quick' if quick else 'full'}): iphone_demo, {seed_frames} frames after {warmup} warm-up")
        seed = bench(str(SEED), profile=PROFILE, pipeline="lpp", frames=seed_frames, warmup=warmup)
        summary["machine"] = machine(seed["renderer"])
        log(f"  iphone_demo {seed['frame_ms']:.2f} ms (p5 {seed['frame_ms_p5']:.2f}, p95 {seed['frame_ms_p95']:.2f}), {seed['fps']:.1f} fps")
        summary["iphone_demo"] = seed
        moving = bench_animated(str(SEED), profile=PROFILE, pipeline="lpp", times=list(range(1, 13)) if quick else None)
        log(f"  iphone_demo animated {moving['frame_ms']:.2f} ms a frame, {moving['fps']:.1f} fps (modifiers {moving['modifiers_ms']:.2f}, sync {moving['sync_ms']:.2f}, draw {moving['draw_ms']:.2f} ms)")
        summary["iphone_demo_animated"] = moving
        wide = bench(str(SEED), profile=str(internal_profile(tmp)), pipeline="lpp", frames=cmp_frames, warmup=warmup)
        log(f"  iphone_demo internal 480x320 {wide['frame_ms']:.2f} ms")
        summary["internal_resolution"] = {"360x300": seed, "480x320": wide}
        summary["floor"] = floor.run(SEED, PROFILE, "lpp", frames=cmp_frames, warmup=warmup, log=log)
        summary["lpp"] = lpp_comparisons.run(cmp_frames, warmup, PROFILE, log=log)
        summary["csm"] = csm_comparisons.run(cmp_frames, warmup, PROFILE, log=log)
        summary["post"] = post_comparison.run(post_frames, warmup, log=log)
        if peer:
            log("peer: pyrender (child process)")
            summary["peer"] = run_peer(peer_frames, 1 if quick else 3, quick, tmp, log)
        else:
            summary["peer"] = {"ok": False, "error": "skipped (--no-peer)"}
        if not summary["peer"].get("ok"):
            log(f"  pyrender: {summary['peer'].get('error')}")
    summary["ratios"] = ratio_rows(summary)
    summary["targets"] = targets(summary)
    summary["wall_s"] = time.perf_counter() - t_start
    out.mkdir(parents=True, exist_ok=True)
    for name, data, md in (
        ("lpp_comparisons", summary["lpp"], lpp_comparisons.markdown(summary["lpp"])),
        ("csm_comparisons", summary["csm"], csm_comparisons.markdown(summary["csm"])),
        ("post_comparison", summary["post"], post_comparison.markdown(summary["post"])),
        ("floor", summary["floor"], None),
        ("peer_pyrender", summary["peer"], None),
    ):
        write_text_atomic(str(out / f"{name}.json"), _dump(data))
        if md:
            write_text_atomic(str(out / f"{name}.md"), md)
    write_text_atomic(str(out / "summary.json"), _dump(summary))
    write_text_atomic(str(out / "summary.md"), markdown(summary))
    return summary


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="2 frames per measurement (CI smoke test)")
    ap.add_argument("--out", type=Path, default=HERE / "results", help="output folder (default benchmarks/results)")
    ap.add_argument("--frames", type=int, help="full mode: frames per comparison variant (default 50; 30 for post; iphone_demo max(this, 100))")
    ap.add_argument("--no-peer", action="store_true", help="skip the pyrender peer")
    args = ap.parse_args(argv)
    if args.frames is not None and args.frames < 2:
        ap.error("--frames must be >= 2")
    summary = run(args.quick, args.out, args.frames, not args.no_peer)
    print()
    print(targets_markdown(summary["targets"]))
    print(f"wrote {args.out / 'summary.md'} and {args.out / 'summary.json'} ({summary['wall_s']:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
