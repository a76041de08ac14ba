"""What every benchmark script shares: its command line and writing JSON + Markdown atomically."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Callable

from passkit.core.output.image import write_text_atomic

ROOT = Path(__file__).resolve().parents[1]


def main(name: str, doc: str, run: Callable[[int, int], dict], markdown: Callable[[dict], str], argv=None, frames: int = 50) -> int:
    """``--frames N`` (default ``frames``), ``--quick`` (2 frames, CI), ``--out DIR``: run, write ``<name>.{json,md}``, print the table."""
    ap = argparse.ArgumentParser(description=doc.splitlines()[0])
    ap.add_argument("--frames", type=int, default=frames)
    ap.add_argument("--quick", action="store_true", help="2 frames per variant (CI)")
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results")
    args = ap.parse_args(argv)
    n, warmup = (2, 1) if args.quick else (args.frames, 5)
    write_results(args.out, name, run(n, warmup), markdown)
    return 0


def write_results(out: Path, name: str, results: dict, markdown: Callable[[dict], str]) -> None:
    """Write ``out/<name>.json`` and ``out/<name>.md`` (atomically) and print the table."""
    out.mkdir(parents=True, exist_ok=True)
    write_text_atomic(str(out / f"{name}.json"), json.dumps(results, indent=2, default=str))
    table = markdown(results)
    write_text_atomic(str(out / f"{name}.md"), table)
    print(table)
