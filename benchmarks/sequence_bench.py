"""Animated sequences against the static frame: fps, per-frame phases, memory over long runs (iphone_demo, iphone4s).

    python benchmarks/sequence_bench.py            # full: 24/120 and 100/1000-frame sequences (about 2 minutes)
    python benchmarks/sequence_bench.py --quick    # CI: 6/12 frames, smoke only

Every measurement runs in its own child process (a fresh interpreter and GL
context, peak RSS from ``resource.getrusage``), one after the other in one run:

1. ``static``: ``passkit bench`` of one time code (``bench``: median frame ms, fps).
2. ``animated``: ``passkit bench --animated`` over the stage's 48 time codes, with and
   without writing PNGs (the whole per-frame loop: modifiers, sync, draw, read-back), and
   with ``physics.enable = false`` (the seed scene's crates left where they are authored),
   the two interleaved A B B A (the full mode; A B in quick mode) so the physics' share is
   a ratio measured in one run: ``physics_ms`` per frame, fps with over fps without.
3. ``sequence``: ``passkit.render`` to a PNG sequence of 24, 120, 100 and 1,000 frames, the
   time codes cycling through the stage's 1..48 so every frame moves. Steady-state fps
   comes from the difference of two runs ((120 - 24) frames over the difference of their
   wall times), which takes out start-up and the first frame; memory is the peak RSS;
   ``written`` counts the PNGs each run left in its folder. The quick mode's 6 and 12 frames
   are too close for the difference to mean anything (it can come out negative on a busy
   machine): a smoke test of the loop, not a number to read.

Targets (reported, never asserted): a PNG sequence at >= 0.85 x the static fps; peak RSS
of 120 frames within 40 MB of 24; 1,000 frames' peak RSS and per-frame time within 5% of
100's; the animated seed scene at >= 30 fps; its physics at most 1 ms a frame, and its
fps with physics within 5% of its fps without.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from report import ROOT, write_results  # noqa: E402

SEED = ROOT / "stages" / "iphone_demo.usda"
PROFILE = "iphone4s"
CYCLE = 48  # the seed scene's time codes 1..48

_CHILD = r"""
import json, resource, sys, time, logging
logging.getLogger("passkit").setLevel(logging.ERROR)
kind, scene, profile, n, out = sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4]), sys.argv[5]
start = time.perf_counter()
if kind == "static":
    from passkit.core.bench import bench
    res = bench(scene, profile=profile, frames=n)
elif kind in ("animated", "animated_write", "animated_no_physics"):
    from passkit.core.bench import bench_animated
    res = bench_animated(scene, profile=profile, write=kind == "animated_write", overrides={"physics.enable": kind != "animated_no_physics"})
else:
    import glob, passkit
    times = [1 + i % %(cycle)d for i in range(n)]
    passkit.render(scene, out + "/f_####.png", profile=profile, times=[float(t) for t in times])
    res = {"frames": n, "written": len(glob.glob(out + "/f_*.png"))}
res["wall_s"] = time.perf_counter() - start
res["peak_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
print(json.dumps(res))
""".replace("%(cycle)d", str(CYCLE))


def child(kind: str, n: int) -> dict:
    with tempfile.TemporaryDirectory(prefix="passkit-seq-") as out:
        proc = subprocess.run([sys.executable, "-c", _CHILD, kind, str(SEED), PROFILE, str(n), out], capture_output=True, text=True, timeout=1800)
    if proc.returncode != 0:
        raise SystemExit(f"{kind} {n}: {proc.stderr.strip().splitlines()[-1:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def run(quick: bool) -> dict:
    short, long_, hundred, thousand = (6, 12, 6, 12) if quick else (24, 120, 100, 1000)
    static = child("static", 10 if quick else 100)
    order = ["animated", "animated_no_physics"] if quick else ["animated", "animated_no_physics", "animated_no_physics", "animated"]
    paired = {"animated": [], "animated_no_physics": []}
    for kind in order:  # interleaved: the machine's drift falls on both
        paired[kind].append(child(kind, 0))
    animated = min(paired["animated"], key=lambda r: r["frame_ms"])
    still = min(paired["animated_no_physics"], key=lambda r: r["frame_ms"])
    animated_write = child("animated_write", 0)
    runs = {n: child("sequence", n) for n in sorted({short, long_, hundred, thousand})}
    steady = (long_ - short) / (runs[long_]["wall_s"] - runs[short]["wall_s"])
    per_frame = {n: runs[n]["wall_s"] / n for n in (hundred, thousand)}
    res = {
        "profile": PROFILE,
        "static": {k: static[k] for k in ("frame_ms", "fps", "peak_rss_mb")},
        "animated": {k: animated[k] for k in ("frames", "fps", "frame_ms", "modifiers_ms", "physics_ms", "sync_ms", "draw_ms", "readback_ms", "full_extractions", "uploads_per_frame", "gl_objects")},
        "animated_no_physics": {k: still[k] for k in ("frames", "fps", "frame_ms", "modifiers_ms", "physics_ms", "sync_ms", "draw_ms", "readback_ms", "full_extractions", "uploads_per_frame", "gl_objects")},
        "physics_runs": {kind: [r["fps"] for r in runs_] for kind, runs_ in paired.items()},
        "animated_write": {k: animated_write[k] for k in ("fps", "frame_ms")},
        "sequence": {str(n): {"wall_s": r["wall_s"], "peak_rss_mb": r["peak_rss_mb"], "written": r["written"]} for n, r in runs.items()},
        "steady_fps": steady,
        "lengths": [short, long_, hundred, thousand],
    }
    res["targets"] = {
        "sequence_vs_static": steady / static["fps"],
        "rss_long_minus_short_mb": runs[long_]["peak_rss_mb"] - runs[short]["peak_rss_mb"],
        "rss_thousand_vs_hundred": runs[thousand]["peak_rss_mb"] / runs[hundred]["peak_rss_mb"],
        "frame_time_thousand_vs_hundred": per_frame[thousand] / per_frame[hundred],
        "animated_fps": animated["fps"],
        "physics_ms": animated["physics_ms"],
        "physics_fps_ratio": animated["fps"] / still["fps"],
    }
    return res


def markdown(res: dict) -> str:
    s, a, w, t = res["static"], res["animated"], res["animated_write"], res["targets"]
    n = res["animated_no_physics"]
    short, long_, hundred, thousand = res["lengths"]
    seq = res["sequence"]
    lines = [
        f"# Animated sequences: iphone_demo under {res['profile']}",
        "",
        "| measurement | fps | frame ms | note |",
        "|---|---:|---:|---|",
        f"| static `bench` (one time code) | {s['fps']:.1f} | {s['frame_ms']:.1f} | |",
        f"| `bench --animated` | {a['fps']:.1f} | {a['frame_ms']:.1f} | modifiers {a['modifiers_ms']:.2f}, sync {a['sync_ms']:.2f}, draw {a['draw_ms']:.1f}, read-back {a['readback_ms']:.2f} ms |",
        f"| `bench --animated --set physics.enable=false` | {n['fps']:.1f} | {n['frame_ms']:.1f} | modifiers {n['modifiers_ms']:.2f}, sync {n['sync_ms']:.2f}, draw {n['draw_ms']:.1f}, read-back {n['readback_ms']:.2f} ms |",
        f"| `bench --animated --write` | {w['fps']:.1f} | {w['frame_ms']:.1f} | PNGs on the writer thread |",
        f"| PNG sequence, steady state ({long_} - {short} frames) | {res['steady_fps']:.1f} | {1000 / res['steady_fps']:.1f} | `passkit.render`, time codes cycling 1..{CYCLE} |",
        "",
        f"GL objects alive: {a['gl_objects']['first']} after the first frame, {a['gl_objects']['last']} after the last "
        f"(without physics {n['gl_objects']['first']} and {n['gl_objects']['last']}: the crates the physics sets moving get a shadow-caster batch of their own); "
        f"{a['full_extractions']} full extraction, {a['uploads_per_frame']:.2f} mesh uploads per frame.",
        "",
        "| frames | wall s | peak RSS MB |",
        "|---:|---:|---:|",
        *(f"| {n} | {seq[n]['wall_s']:.1f} | {seq[n]['peak_rss_mb']:.0f} |" for n in map(str, (short, long_, hundred, thousand))),
        "",
        "| target | measured | goal |",
        "|---|---:|---|",
        f"| PNG sequence fps / static fps | {t['sequence_vs_static']:.2f} | >= 0.85 |",
        f"| peak RSS, {long_} minus {short} frames | {t['rss_long_minus_short_mb']:+.1f} MB | within 40 MB |",
        f"| peak RSS, {thousand} / {hundred} frames | {t['rss_thousand_vs_hundred']:.3f} | within 5% |",
        f"| time per frame, {thousand} / {hundred} frames | {t['frame_time_thousand_vs_hundred']:.3f} | within 5% |",
        f"| animated seed scene fps | {t['animated_fps']:.1f} | >= 30 |",
        f"| its physics, ms a frame (10 substeps) | {t['physics_ms']:.2f} | <= 1 (8 substeps) |",
        f"| fps with physics / without | {t['physics_fps_ratio']:.3f} | >= 0.95 |",
        "",
    ]
    return "\n".join(lines)


if __name__ == "__main__":
    out = ROOT / "benchmarks" / "results"
    if "--out" in sys.argv:
        out = Path(sys.argv[sys.argv.index("--out") + 1])
    write_results(out, "sequence_bench", run("--quick" in sys.argv), markdown)
