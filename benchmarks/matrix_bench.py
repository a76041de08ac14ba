"""What ``passkit matrix`` itself costs: the sample matrix against the sum of its cells rendered bare.

    python benchmarks/matrix_bench.py            # full: stages/*.usda x 5 profiles x lpp, forward (80 cells)
    python benchmarks/matrix_bench.py --quick    # CI: 2 stages x 2 profiles (8 cells)

The matrix (in a temporary folder) is every stage of ``stages/`` at its own
size (480x320) under iphone4s, ipad2, iphone4, desktop and a user profile
inheriting iphone4s, with the lpp and forward pipelines. In one run:

1. *bare*: each cell rendered alone, in this process, one after the other,
   the way a script calling ``passkit.render`` for one image would (open the
   stage, compile the graph, allocate GL, extract, draw, write the PNG; the
   process and its GL context are already up): the sum of their wall times;
2. ``passkit matrix run --workers 2`` as a fresh command, with no
   references (every cell ``new``) and after ``passkit matrix accept``
   (every cell compared: ``pass``), alternating, three times each: wall time
   of the whole command, the median reported.

The matrix's overhead is ``workers x wall / sum(bare)``: the core-seconds the
matrix spends per core-second of bare rendering (worker start-up, stage
reuse, comparison, files, report included). Cells per minute is
``cells / wall``. Compare within a run; 20-40% drift between runs.
"""

from __future__ import annotations

import json
import logging
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from report import ROOT, write_results  # noqa: E402

import passkit  # noqa: E402
from passkit.core.bench import session_renderer  # noqa: E402
from passkit.core.registry import build_registry  # noqa: E402
from passkit.matrix.cells import expand  # noqa: E402
from passkit.matrix.spec import load_matrix  # noqa: E402

WORKERS = 2
REPEATS = 3  # each kind of run (1 with --quick); the median is reported, every ratio kept
USER_PROFILE = 'name = "iphone4s_ios7"\ninherits = "iphone4s"\n[caps]\ninstancing = true\nmax_vertex_texture_units = 4\n'


def write_matrix(folder: Path, quick: bool) -> Path:
    stages = sorted((ROOT / "stages").glob("*.usda"))[: 2 if quick else None]
    profiles = ["iphone4s", "desktop"] if quick else ["iphone4s", "ipad2", "iphone4", "desktop", "iphone4s_ios7.toml"]
    (folder / "iphone4s_ios7.toml").write_text(USER_PROFILE)
    path = folder / "matrix.toml"
    path.write_text(f'[matrix]\nscenes = {json.dumps([str(s) for s in stages])}\nprofiles = {json.dumps(profiles)}\npipelines = ["lpp", "forward"]\nreferences = "references"\n')
    return path


def bare(matrix: Path, folder: Path) -> tuple[float, dict[str, float]]:
    """Sum of the cells' wall ms rendered one by one with ``passkit.render`` (after one warm-up render)."""
    registry = build_registry()
    cells = expand(load_matrix(matrix, registry), registry)
    logging.getLogger("passkit").setLevel(logging.ERROR)
    passkit.render(str(cells[0].scene.path), str(folder / "warmup.png"), profile=cells[0].profile.path, pipeline=cells[0].pipeline)
    per_cell = {}
    for cell in cells:
        start = time.perf_counter()
        passkit.render(str(cell.scene.path), str(folder / "bare.png"), profile=cell.profile.path, pipeline=cell.pipeline)
        per_cell[cell.id] = (time.perf_counter() - start) * 1e3
    return sum(per_cell.values()), per_cell


def matrix_run(matrix: Path, out: Path) -> dict:
    start = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "passkit", "matrix", "run", str(matrix), "--out", str(out), "--workers", str(WORKERS)], capture_output=True, text=True)
    wall = time.perf_counter() - start
    if proc.returncode not in (0, 1):
        raise SystemExit(f"matrix run failed ({proc.returncode}): {proc.stderr}")
    summary = json.loads((out / "results.json").read_text())["summary"]
    return {"wall_s": wall, "run_wall_s": summary["wall_s"], "cells_ms": summary["render_ms"], "outcomes": {k: v for k, v in summary["outcomes"].items() if v}}


def run(quick: bool) -> dict:
    with tempfile.TemporaryDirectory(prefix="passkit-matrix-bench-") as tmp:
        folder = Path(tmp)
        matrix = write_matrix(folder, quick)
        bare_ms, per_cell = bare(matrix, folder)
        refs, aside = folder / "references", folder / "references-aside"
        runs: dict[str, list[dict]] = {"new": [], "pass": []}
        repeats = 1 if quick else REPEATS
        for repeat in range(repeats):  # alternate, so drift over the run touches both kinds alike
            if repeat:
                refs.rename(aside)
            runs["new"].append(matrix_run(matrix, folder / "run-new"))
            if repeat:
                shutil.rmtree(refs, ignore_errors=True)
                aside.rename(refs)
            else:
                subprocess.run([sys.executable, "-m", "passkit", "matrix", "accept", str(folder / "run-new")], capture_output=True, check=True)
            runs["pass"].append(matrix_run(matrix, folder / "run-pass"))
    cells = len(per_cell)
    out = {"cells": cells, "workers": WORKERS, "repeats": repeats, "bare_ms": bare_ms, "bare_cell_ms": {"mean": bare_ms / cells, "max": max(per_cell.values())}, "renderer": session_renderer()}
    for name, results in runs.items():
        walls = [r["wall_s"] for r in results]
        best = results[walls.index(statistics.median_low(walls))]
        best["overhead"] = WORKERS * best["wall_s"] * 1e3 / bare_ms
        best["overhead_all"] = [WORKERS * w * 1e3 / bare_ms for w in walls]
        best["cells_per_minute"] = cells / best["wall_s"] * 60
        out[name] = best
    return out


def markdown(res: dict) -> str:
    lines = [
        f"# passkit matrix: {res['cells']} cells, --workers {res['workers']} ({res['renderer']})",
        "",
        f"Bare: each cell rendered alone with `passkit.render`, one after another: {res['bare_ms'] / 1e3:.1f} s in all, {res['bare_cell_ms']['mean']:.0f} ms per cell on average (slowest {res['bare_cell_ms']['max']:.0f} ms).",
        "",
        f"Each matrix run {res['repeats']} times, new and pass alternating; the median run is shown, every ratio in the last column.",
        "",
        "| run | outcomes | wall s (command) | cells' own render s | workers x wall / bare | cells per minute | all ratios |",
        "|---|---|---:|---:|---:|---:|---|",
    ]
    for name in ("new", "pass"):
        r = res[name]
        outcomes = ", ".join(f"{n} {o}" for o, n in r["outcomes"].items())
        ratios = ", ".join(f"{x:.2f}" for x in r["overhead_all"])
        lines.append(f"| {name} | {outcomes} | {r['wall_s']:.1f} | {r['cells_ms'] / 1e3:.1f} | {r['overhead']:.2f} | {r['cells_per_minute']:.0f} | {ratios} |")
    lines.append("")
    return "\n".join(lines)


if __name__ == "__main__":
    quick = "--quick" in sys.argv
    out = ROOT / "benchmarks" / "results"
    if "--out" in sys.argv:
        out = Path(sys.argv[sys.argv.index("--out") + 1])
    write_results(out, "matrix_bench", run(quick), markdown)
