"""``passkit matrix run | accept | report``: the command line of the test matrix (``docs/matrix.md``).

Exit status of ``run`` and ``report``: 0 when every cell has its expected
outcome, 1 otherwise, 2 for a bad matrix file or option, 130 interrupted.
"""

from __future__ import annotations

import sys
from pathlib import Path

from passkit.errors import PasskitError

#: Unexpected cells listed on the terminal (all of them are in results.json and the report).
SHOWN_CHANGES = 20


def add_parser(sub) -> None:
    m = sub.add_parser("matrix", help="run a test matrix: scenes x profiles x pipelines x variants x frames")
    actions = m.add_subparsers(dest="matrix_action", required=True, parser_class=type(m))

    r = actions.add_parser("run", help="render every cell, compare with the references, write results.json, junit.xml, report.html")
    r.add_argument("matrix", help="matrix file (TOML)")
    r.add_argument("--out", default="matrix-run", help="run folder (default: matrix-run)")
    r.add_argument("--only", action="append", default=[], metavar="GLOB", help="only the cells whose id matches (repeatable)")
    r.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE", help="a setting for every cell, after the variants")
    r.add_argument("--rerun", type=int, default=0, metavar="N", help="render each cell N more times; different images make it flaky")
    r.add_argument("--workers", type=int, metavar="N", help="worker processes (default: the CPU count; 0: in this process)")
    r.add_argument("--shard", metavar="I/N", help="run the I-th of N interleaved shards")
    r.add_argument("--scheduler", metavar="ADDRESS", help="a dask.distributed scheduler (tcp://HOST:PORT) to send the cells to")
    r.add_argument("--resume", metavar="DIR", help="finish the interrupted run in DIR (same matrix and options)")

    a = actions.add_parser("accept", help="store a run's new and failed images as references")
    a.add_argument("run_dir", help="the run folder")
    a.add_argument("--only", action="append", default=[], metavar="GLOB", help="only the cells whose id matches (repeatable)")
    a.add_argument("--promote", action="store_true", help="then move references up to an ancestor profile where every descendant agrees")

    p = actions.add_parser("report", help="merge run folders (shards) into one report")
    p.add_argument("run_dirs", nargs="+", metavar="DIR")
    p.add_argument("--out", required=True, help="folder for the merged results.json, junit.xml and report.html")


def _progress():
    if not sys.stderr.isatty():
        return None

    def show(done: int, total: int) -> None:
        width = 30
        fill = int(width * done / total) if total else width
        sys.stderr.write(f"\rpasskit: matrix [{'#' * fill}{'.' * (width - fill)}] {done}/{total} cells")
        if done == total:
            sys.stderr.write("\n")
        sys.stderr.flush()

    return show


def _print_summary(result) -> None:
    s = result.summary
    counts = ", ".join(f"{n} {o}" for o, n in s["outcomes"].items() if n)
    print(f"{s['cells']} cells: {counts or 'none'}; {s['unexpected']} unexpected")
    shown = [c for c in s["changes"] if c["outcome"] != "new"]
    for change in shown[:SHOWN_CHANGES]:
        print(f"  {change['id']}: {change['change']}" + (f": {change['message']}" if change["message"] else ""))
    if len(shown) > SHOWN_CHANGES:
        print(f"  ... and {len(shown) - SHOWN_CHANGES} more unexpected cells (results.json lists them)")
    new = s["outcomes"].get("new", 0)
    if new:
        print(f"  {new} new cells have no reference yet: `passkit matrix accept {result.out}` stores their images")
    print(f"report: {result.out / 'report.html'}")


def command(args) -> int:
    from passkit.core.config.settings import parse_assignments
    from passkit.matrix import runner
    from passkit.matrix.cells import parse_shard

    if args.matrix_action == "run":
        out = Path(args.resume or args.out)
        options = runner.RunOptions(
            out=out, only=args.only, sets=parse_assignments(args.sets), rerun=args.rerun, workers=args.workers,
            shard=parse_shard(args.shard) if args.shard else None, scheduler=args.scheduler, resume=bool(args.resume),
        )
        try:
            result = runner.run(args.matrix, options, progress=_progress())
        except (KeyboardInterrupt, runner.Interrupted) as err:
            how, code = ("terminated", 143) if isinstance(err, runner.Interrupted) else ("interrupted", 130)
            kept = len(list((out / "cells").rglob("*.json"))) if (out / "cells").is_dir() else 0
            print(f"\npasskit: error: matrix run {how}: {out} keeps the {kept} finished cells; `passkit matrix run {args.matrix} --resume {out}` finishes it", file=sys.stderr)
            return code
        _print_summary(result)
        return result.exit_code
    if args.matrix_action == "accept":
        for line in runner.accept(Path(args.run_dir), args.only, args.promote):
            print(line)
        return 0
    if args.matrix_action == "report":
        result = runner.merge([Path(d) for d in args.run_dirs], Path(args.out))
        _print_summary(result)
        return result.exit_code
    raise PasskitError(f"matrix: unknown action {args.matrix_action!r}")
