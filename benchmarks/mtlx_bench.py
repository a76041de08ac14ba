"""The cost of MaterialX conversion when opening a stage, measured in one run.

    python benchmarks/mtlx_bench.py [CHESS_SET] [--repeat N] [--out DIR] [--quick]

``CHESS_SET`` is ``full_assets/OpenChessSet/chess_set.usda`` of a usd-wg/assets
checkout (its 7 pieces' ``.mtlx`` references, 21 meshes); without it, the Knight
vendored in ``tests/data/materialx/knight``. ``--quick`` (the test) measures once. Each case runs in a
fresh process (the layer registry and the conversion cache start empty, as for
``passkit render``), ``--repeat`` times (default 5), and reports the median
wall-clock milliseconds of opening the stage (Python start-up and ``import
pxr`` excluded):

* ``no conversion``: ``Usd.Stage.Open`` alone (the ``.mtlx`` arcs fail; the
  materials are missing);
* ``with conversion``: :func:`passkit.core.scene.stage_file.open_stage` (the walk,
  MaterialX's import and standard libraries, 7 documents converted);
* ``plain stage, Usd.Stage.Open`` / ``plain stage, open_stage``: a stage
  without ``.mtlx`` (``stages/lights_3.usda``), which pays the walk over its
  arcs only; whether MaterialX got imported is reported. ``plain stage, the
  .mtlx walk alone`` times just what ``open_stage`` adds for MaterialX (the
  compose module's import, the walk before opening, the pass after), the stage
  already open.

Writes ``DIR/mtlx_bench.json`` (default ``benchmarks/results``) and prints a Markdown table.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

_CHILD = """
import os, sys, time
from pxr import Usd, Tf
import passkit.core.scene.stage_file
path, mode = sys.argv[1], sys.argv[2]
begin = time.perf_counter()
if mode == "usd":
    stage = Usd.Stage.Open(path, Usd.Stage.LoadAll)
elif mode == "walk":  # what open_stage adds for MaterialX: the compose module, the walk before opening, the pass after
    stage = Usd.Stage.Open(path, Usd.Stage.LoadAll)
    begin = time.perf_counter()
    from passkit.core.scene.mtlx import compose
    held = compose.prepare(path)
    compose.repoint_stage(stage)
else:
    stage = passkit.core.scene.stage_file.open_stage(path)
ms = (time.perf_counter() - begin) * 1e3
print(ms, int("MaterialX" in sys.modules), len(stage.GetCompositionErrors()))
"""


def measure(path: Path, mode: str, repeat: int) -> dict:
    runs, imported, errors = [], 0, 0
    for _ in range(repeat):
        proc = subprocess.run([sys.executable, "-c", _CHILD, str(path), mode], capture_output=True, text=True, check=True)
        ms, mx, errs = proc.stdout.split()
        runs.append(float(ms))
        imported, errors = int(mx), int(errs)
    return {"median_ms": statistics.median(runs), "runs_ms": runs, "materialx_imported": bool(imported), "composition_errors": errors}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("chess_set", type=Path, nargs="?", default=ROOT / "tests" / "data" / "materialx" / "knight" / "Knight.usd")
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results")
    parser.add_argument("--quick", action="store_true", help="measure each case once")
    args = parser.parse_args(argv)
    if args.quick:
        args.repeat = 1
    plain = ROOT / "stages" / "lights_3.usda"
    cases = {
        "no conversion": (args.chess_set, "usd"),
        "with conversion": (args.chess_set, "passkit"),
        "plain stage, Usd.Stage.Open": (plain, "usd"),
        "plain stage, open_stage": (plain, "passkit"),
        "plain stage, the .mtlx walk alone": (plain, "walk"),
    }
    results = {name: measure(path, mode, args.repeat) for name, (path, mode) in cases.items()}
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "mtlx_bench.json").write_text(json.dumps({"stage": str(args.chess_set), "repeat": args.repeat, "cases": results}, indent=2) + "\n")
    print(f"{args.chess_set}, median of {args.repeat} fresh processes")
    print("| case | median ms | MaterialX imported | composition errors |\n|---|---:|---|---:|")
    for name, r in results.items():
        print(f"| {name} | {r['median_ms']:.1f} | {'yes' if r['materialx_imported'] else 'no'} | {r['composition_errors']} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
