"""Compare variants of the animated loop against the static frame in one run: revisions and settings, interleaved.

    python benchmarks/animated_ab.py stages/iphone_demo.usda --variant before@main --variant after

Variants are ``frame_ab``'s (``LABEL[@REVISION][:KEY=VALUE,...]``). Each round runs every variant
in a fresh child process (ABBA order: the order reversed every other round), which opens the stage
twice: a static session at the start time code and a sequence session over the stage's time range.
Each sequence step (stage modifiers, scene sync, the frame's passes, the back buffer's read-back
collected as ``render`` collects it, ``Readback.pixels8``) is timed next to one unsynchronised
static frame of the other session, so the load of a shared machine falls on both alike; the ratio
is the static median over the step median (``passkit bench --animated``'s target is >= 0.9).

CPU (the issuing thread's time, which other load moves far less than wall time): per step, the
modifiers and sync (``scene_at``), the step's drawing beyond drawing the same scene again
(``draw_extra``: what a new scene costs the passes and the GPU copies) and the read-back; their
sum is ``extra``, what a sequence frame costs beyond a static one. Medians over the steps after
the first, then over rounds. Nothing is asserted; ``--save`` writes
``benchmarks/results/animated_ab.{json,md}``.
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from frame_ab import CHILD_PREAMBLE, emit, parse_variant, source_tree, variant_parser  # noqa: E402

_CHILD = CHILD_PREAMBLE + r"""
from pxr import Usd
from passkit.resources import BACKBUFFER
still, still_graph, frame = prepared(3)
seq = Session(scene, profile, None, None, overrides, None)
graph = seq.compile()
seq.prepare(graph)
stage = seq.stage
codes = [Usd.TimeCode(stage.GetStartTimeCode() + i) for i in range(int(stage.GetEndTimeCode() - stage.GetStartTimeCode()) + 1)]
wall, cpu = time.perf_counter, time.thread_time
rows, pending = [], None
try:
    for code in codes:
        w0, c0 = wall(), cpu()
        now = seq.scene_at(code)
        c1 = cpu()
        seq.draw(graph, now)
        c2 = cpu()
        readback = seq.read_later(BACKBUFFER)
        if pending is not None:
            pending.pixels8()
        pending = readback
        c3, step = cpu(), (wall() - w0) * 1e3
        seq.draw(graph, now)  # the same scene again: what a static frame of it costs
        c4 = cpu()
        static = still.draw(still_graph, frame).frame_ms
        rows.append({"step_ms": step, "static_ms": static, "scene_at": (c1 - c0) * 1e3, "draw_extra": ((c2 - c1) - (c4 - c3)) * 1e3, "read": (c3 - c2) * 1e3})
    pending.pixels8()
finally:
    seq.close()
    still.close()
rows = rows[1:]  # the first step is the one full extraction
out = {k: statistics.median(r[k] for r in rows) for k in rows[0]}
out["extra"] = out["scene_at"] + out["draw_extra"] + out["read"]
out["ratio"] = out["static_ms"] / out["step_ms"]
out["steps"] = len(rows)
print(json.dumps(out))
"""

FIELDS = ("static_ms", "step_ms", "ratio", "scene_at", "draw_extra", "read", "extra")


def run_child(path: Path, scene: str, profile: str, overrides: dict, cwd: str) -> dict:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(path), os.environ.get("PYTHONPATH", "")])}
    done = subprocess.run([sys.executable, "-c", _CHILD, scene, profile, json.dumps(overrides), str(path)], env=env, cwd=cwd, capture_output=True, text=True)
    if done.returncode:
        raise SystemExit(f"a variant's child failed:\n{done.stderr[-2000:]}")
    result = json.loads(done.stdout.strip().splitlines()[-1])
    result["load"] = os.getloadavg()[0]
    return result


def main() -> int:
    args = variant_parser(__doc__.splitlines()[0], rounds=4).parse_args()
    variants = [parse_variant(v) for v in args.variant]
    scene = str(Path(args.scene).resolve())
    results: dict[str, list[dict]] = {label: [] for label, _, _ in variants}
    with tempfile.TemporaryDirectory() as tmp:
        paths = {label: source_tree(rev, Path(tmp)) for label, rev, _ in variants}
        for round_ in range(args.rounds):
            for label, _, overrides in variants if round_ % 2 == 0 else variants[::-1]:
                r = run_child(paths[label], scene, args.profile, overrides, tmp)  # the scratch folder: no checkout on sys.path
                results[label].append(r)
                print(f"round {round_} {label}: ratio {r['ratio']:.3f} (static {r['static_ms']:.2f} ms, step {r['step_ms']:.2f} ms), "
                      f"CPU extra {r['extra']:.2f} ms, load {r['load']:.2f}", file=sys.stderr, flush=True)
    summary = {label: {k: statistics.median(r[k] for r in rows) for k in FIELDS} for label, rows in results.items()}
    lines = [
        f"# Animated loop against the static frame: {Path(args.scene).name}, {args.profile}",
        "",
        f"{args.rounds} rounds (ABBA), each variant in a fresh process per round; medians over the steps, then over rounds.",
        "Wall: a sequence step and a static frame side by side; CPU: the issuing thread's ms beyond a static frame.",
        "",
        "| variant | static ms | step ms | ratio (per round) | CPU scene_at | CPU draw extra | CPU read-back | CPU extra | load |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for label, s in summary.items():
        rounds = ", ".join(f"{r['ratio']:.3f}" for r in results[label])
        loads = ", ".join(f"{r['load']:.1f}" for r in results[label])
        lines.append(f"| {label} | {s['static_ms']:.2f} | {s['step_ms']:.2f} | {s['ratio']:.3f} ({rounds}) | {s['scene_at']:.2f} | "
                     f"{s['draw_extra']:.2f} | {s['read']:.2f} | {s['extra']:.2f} | {loads} |")
    emit(args.save, "animated_ab", {"scene": args.scene, "profile": args.profile, "variants": args.variant, "summary": summary, "rounds": results}, lines)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
