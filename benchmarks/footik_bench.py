"""Cost of the foot IK stage modifier, per character per frame, and of the vectorised solver.

    python benchmarks/footik_bench.py                       # full: 48 frames x 5 rounds; 1, 2, 4 and 8 characters
    python benchmarks/footik_bench.py --baseline 39af004    # ... and an earlier revision's modifier in the same run
    python benchmarks/footik_bench.py --quick               # CI: 4 frames x 1 round; 1 and 4 characters

Writes ``<out>/footik_bench.json`` and ``<out>/footik_bench.md`` (default
``benchmarks/results``). ``modify_ms`` is the wall time of ``apply_modifiers`` with only
``footik`` at one time code (artist's pose, terrain rays, pelvis, solve, session-layer
write), median over frames after one warm-up pass over the range (the first touch copies
the artist's samples into the session layer and builds the terrain grid);
``per_character_ms`` divides it by the characters on the stage. ``cold_ms`` is the same with
a 16 MB array summed between frames, as a renderer's frame does between two modifier runs:
the modifier is a few hundred small numpy and USD calls, and they run slower out of a cold
cache. The 4- and 8-character stages are built in memory with ``stages/humanoid.py``.

``--baseline REV`` times the modifier of git revision ``REV`` (its ``plugins/footik`` and
``passkit/core/terrain.py``, extracted with ``git show`` into a temporary package) on the
same stages, rounds interleaved with the current code's so both see the same machine load;
results record the ratio. On a shared machine absolute numbers drift; compare within a run.
"""

from __future__ import annotations

import argparse
import cProfile
import importlib
import json
import pstats
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from pxr import Usd, UsdGeom

from passkit.core.output.image import write_text_atomic
from passkit.core.scene.modifiers import apply_modifiers
from passkit_footik import FootIK, solve_two_joint

ROOT = Path(__file__).resolve().parents[1]
DEMO = ROOT / "stages" / "footik_demo.usda"
SEED = ROOT / "stages" / "iphone_demo.usda"
sys.path.insert(0, str(ROOT / "stages"))

_BASELINE_FILES = ("plugins/footik/__init__.py", "plugins/footik/modifier.py", "plugins/footik/solver.py",
                   "plugins/footik/rigs.py", "plugins/footik/pose.py")


def crowd_stage(count: int) -> Usd.Stage:
    """``count`` walkers (``stages/humanoid.py``) on an 8 m heightfield, four abreast per row."""
    from humanoid import make_heightfield, make_humanoid

    stage = Usd.Stage.CreateInMemory()
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    stage.SetStartTimeCode(1)
    stage.SetEndTimeCode(48)
    make_heightfield(stage, "/World/Terrain", size=8.0, cells=16)
    for i in range(count):
        make_humanoid(stage, f"/World/Walker{i}", translate=(-1.5 + i % 4, 0.0, -1.1 - 1.5 * (i // 4)), phase=0.25 * i)
    return stage


def load_baseline(rev: str, into: Path):
    """The ``FootIK`` class of git revision ``rev``, as package ``footik_baseline`` under ``into``."""
    package = into / "footik_baseline"
    package.mkdir()
    for path in _BASELINE_FILES + ("passkit/core/terrain.py",):
        shown = subprocess.run(["git", "-C", str(ROOT), "show", f"{rev}:{path}"], capture_output=True, text=True)
        if shown.returncode != 0:
            if path == "plugins/footik/__init__.py":
                raise SystemExit(f"passkit: error: --baseline {rev}: {shown.stderr.strip()}")
            continue  # a module that revision did not have
        name = "_terrain.py" if path.endswith("terrain.py") else Path(path).name
        (package / name).write_text(shown.stdout.replace("from passkit.core.terrain import", "from ._terrain import"))
    sys.path.insert(0, str(into))
    module = importlib.import_module("footik_baseline")
    return module.FootIK, module.solve_two_joint


def _touch(big: np.ndarray) -> None:
    big.sum()


def time_stages(stages: dict, impls: dict, frames: list[int], rounds: int) -> dict:
    """Per stage and implementation: warm and cold medians of ``apply_modifiers`` over ``frames`` x ``rounds``."""
    big = np.ones(2_000_000)  # 16 MB
    results = {}
    for label, make in stages.items():
        runs = {}
        for name, cls in impls.items():
            stage, modifier = make(), cls()
            for f in frames:  # warm-up: first touch, terrain grid, reference stage
                apply_modifiers(stage, [modifier], Usd.TimeCode(f), {})
            runs[name] = {"stage": stage, "modifier": modifier, "warm": [], "cold": []}
        for _ in range(rounds):
            for name, run in runs.items():  # interleaved, so every implementation sees the same load
                for kind in ("warm", "cold"):
                    for f in frames:
                        if kind == "cold":
                            _touch(big)
                        t0 = time.perf_counter()
                        apply_modifiers(run["stage"], [run["modifier"]], Usd.TimeCode(f), {})
                        run[kind].append((time.perf_counter() - t0) * 1000.0)
        entry = {}
        for name, run in runs.items():
            characters = len(run["modifier"].state(run["stage"]).rigs)
            warm, cold = statistics.median(run["warm"]), statistics.median(run["cold"])
            entry[name] = {"characters": characters, "frames": len(frames), "rounds": rounds, "modify_ms": warm,
                           "modify_ms_p95": float(np.percentile(run["warm"], 95)), "per_character_ms": warm / max(characters, 1),
                           "cold_ms": cold, "cold_per_character_ms": cold / max(characters, 1)}
        if "baseline" in entry:
            entry["current"]["speedup"] = entry["baseline"]["modify_ms"] / entry["current"]["modify_ms"]
            entry["current"]["cold_speedup"] = entry["baseline"]["cold_ms"] / entry["current"]["cold_ms"]
        results[label] = entry
    return results


def time_solver(solve, n: int, repeats: int) -> dict:
    rng = np.random.default_rng(0)
    hip = rng.standard_normal((n, 3))
    knee, foot, target = hip + rng.standard_normal((n, 3)), hip + 2 * rng.standard_normal((n, 3)), hip + rng.standard_normal((n, 3))
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        solve(hip, knee, foot, target)
        best = min(best, time.perf_counter() - t0)
    return {"legs": n, "ms": best * 1000.0, "us_per_leg": best * 1e6 / n}


def profile(make, frames: list[int], top: int = 14) -> list[dict]:
    """cProfile of the current modifier over ``frames`` (after a warm-up pass): the functions with the most own time."""
    stage, modifier = make(), FootIK()
    for f in frames:
        apply_modifiers(stage, [modifier], Usd.TimeCode(f), {})
    prof = cProfile.Profile()
    prof.enable()
    for f in frames:
        apply_modifiers(stage, [modifier], Usd.TimeCode(f), {})
    prof.disable()
    stats = pstats.Stats(prof).stats
    rows = sorted(stats.items(), key=lambda kv: -kv[1][2])[:top]
    total = sum(v[2] for v in stats.values())
    return [{"function": f"{Path(file).name}:{line}({name})" if line else name, "calls_per_frame": v[1] / len(frames),
             "own_us_per_frame": v[2] * 1e6 / len(frames), "share": v[2] / total} for (file, line, name), v in rows]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="4 frames, 1 round, 1 and 4 characters (CI)")
    ap.add_argument("--baseline", metavar="REV", help="also time the modifier of this git revision (e.g. 39af004, before vectorisation)")
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results"))
    args = ap.parse_args(argv)
    frames = list(range(1, 5)) if args.quick else list(range(1, 49))
    rounds = 1 if args.quick else 5
    with tempfile.TemporaryDirectory() as tmp:
        impls, solvers = {}, {}
        if args.baseline:
            impls["baseline"], solvers["baseline"] = load_baseline(args.baseline, Path(tmp))
        impls["current"], solvers["current"] = FootIK, solve_two_joint
        stages = {"footik_demo.usda (1 character)": lambda: Usd.Stage.Open(str(DEMO))}
        if not args.quick:
            stages["iphone_demo.usda (2 characters)"] = lambda: Usd.Stage.Open(str(SEED))
        stages["in-memory crowd (4 characters)"] = lambda: crowd_stage(4)
        if not args.quick:
            stages["in-memory crowd (8 characters)"] = lambda: crowd_stage(8)
        timed = time_stages(stages, impls, frames, rounds)
        sizes = (2, 16, 1000, 100000 if not args.quick else 10000)
        solver = {name: [time_solver(solve, n, 3 if args.quick else 10) for n in sizes] for name, solve in solvers.items()}
    results = {"quick": args.quick, "baseline": args.baseline, "stages": {k: v["current"] for k, v in timed.items()},
               "solver": solver["current"]}
    if args.baseline:
        results["baseline_stages"] = {k: v["baseline"] for k, v in timed.items()}
        results["baseline_solver"] = solver["baseline"]
    seed_or_demo = stages.get("iphone_demo.usda (2 characters)", stages["footik_demo.usda (1 character)"])
    results["profile"] = profile(seed_or_demo, frames)

    head = f"{'quick' if args.quick else 'full'} run; median over {len(frames)} frames x {rounds} rounds"
    lines = ["# Foot IK modifier cost", "", head + (f"; baseline: revision {args.baseline}, in the same run." if args.baseline else "."), "",
             "Warm: back-to-back frames. Cold: a 16 MB array summed before each frame (what a render does between two modifier runs).", ""]
    cols = "| stage | characters | modify ms (median) | p95 ms | ms per character per frame | cold ms per character |"
    if args.baseline:
        cols += " baseline ms per character | baseline cold | speedup (warm / cold) |"
    lines += [cols, "|" + "---|" * cols.count(" |")]
    for name, entry in timed.items():
        r = entry["current"]
        row = f"| {name} | {r['characters']} | {r['modify_ms']:.2f} | {r['modify_ms_p95']:.2f} | {r['per_character_ms']:.2f} | {r['cold_per_character_ms']:.2f} |"
        if args.baseline:
            b = entry["baseline"]
            row += f" {b['per_character_ms']:.2f} | {b['cold_per_character_ms']:.2f} | {r['speedup']:.1f}x / {r['cold_speedup']:.1f}x |"
        lines.append(row)
    lines += ["", "| solve_two_joint legs per call | ms | us per leg |" + (" baseline ms |" if args.baseline else ""),
              "|---|---|---|" + ("---|" if args.baseline else "")]
    for n, r in enumerate(solver["current"]):
        lines.append(f"| {r['legs']} | {r['ms']:.3f} | {r['us_per_leg']:.3f} |" + (f" {solver['baseline'][n]['ms']:.3f} |" if args.baseline else ""))
    where = "iphone_demo.usda" if not args.quick else "footik_demo.usda"
    lines += ["", f"Where the time goes (current code, cProfile over the frames of {where}; own time, profiler overhead included):", "",
              "| function | calls per frame | own us per frame | share |", "|---|---|---|---|"]
    for r in results["profile"]:
        lines.append(f"| `{r['function']}` | {r['calls_per_frame']:.0f} | {r['own_us_per_frame']:.1f} | {100 * r['share']:.0f}% |")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    write_text_atomic(str(out / "footik_bench.json"), json.dumps(results, indent=2))
    write_text_atomic(str(out / "footik_bench.md"), "\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
