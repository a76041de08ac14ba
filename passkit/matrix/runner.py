"""``passkit matrix run``: expand the matrix, render the cells on a backend, record and report.

The run folder holds

* ``run.json``: the options the run was started with (``--resume`` checks them);
* ``cells/<id>.json``: one record per finished cell, written atomically as it
  finishes, so an interrupted run keeps what it did;
* ``images/<id>.png`` (and ``<id>.flip.png``, ``<id>.diff.png`` for ``fail``
  cells): the cell's display image, FLIP heatmap and difference;
* ``results.json``, ``junit.xml``, ``report.html``: written at the end (also
  after an interruption, covering the cells that finished).
"""

from __future__ import annotations

import json
import logging
import os
import shutil
import signal
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable

from passkit.core.output import image
from passkit.core.registry import Registry, build_registry
from passkit.errors import PasskitError
from passkit.matrix import references, report
from passkit.matrix.cells import Cell, expand, select, shard
from passkit.matrix.results import CellResult, summarize
from passkit.matrix.spec import MatrixSpec, load_matrix
from passkit.matrix.worker import CellOutput, CellTask

log = logging.getLogger("passkit")

RUN_FILE = "run.json"
RESULTS_FILE = "results.json"


@dataclass
class RunOptions:
    """``passkit matrix run``'s options (see the CLI help and ``docs/matrix.md``)."""

    out: Path
    only: list[str] = field(default_factory=list)
    sets: dict[str, str] = field(default_factory=dict)
    rerun: int = 0
    workers: int | None = None  # None: the CPU count; 0: in this process
    shard: tuple[int, int] | None = None
    scheduler: str | None = None
    resume: bool = False

    def fingerprint(self, spec: MatrixSpec) -> dict[str, Any]:
        """What must match for ``--resume`` to continue a run (not how it is distributed)."""
        return {"matrix": str(spec.path), "only": self.only, "sets": self.sets, "rerun": self.rerun, "shard": list(self.shard) if self.shard else None}


@dataclass
class RunResult:
    exit_code: int
    cells: list[CellResult]
    summary: dict[str, Any]
    out: Path


class Interrupted(Exception):
    """SIGTERM during a run: stop like Ctrl-C does, keeping the finished cells."""


def rel(path: Path | None, base: Path) -> str | None:
    return None if path is None else Path(os.path.relpath(path, base)).as_posix()


def cell_result(cell: Cell, out: CellOutput, run_dir: Path, reference: tuple[Path | None, str | None]) -> CellResult:
    """The record of ``cell`` from a worker's ``out``: expected or not, and where its files are."""
    expectation = cell.expectation
    expected_outcome = cell.expected_outcome
    expected = out.outcome == expected_outcome and out.outcome != "new"
    if expected and expectation is not None and expectation.capability is not None:
        expected = out.capability == expectation.capability
    files = {}
    for kind, data, suffix in (("image", out.image, ".png"), ("heatmap", out.heatmap, ".flip.png"), ("diff", out.diff, ".diff.png")):
        if data is not None:
            path = run_dir / "images" / f"{cell.id}{suffix}"
            path.parent.mkdir(parents=True, exist_ok=True)
            with image.atomic_path(str(path)) as tmp:
                Path(tmp).write_bytes(data)
            files[kind] = rel(path, run_dir)
    ref_path, ref_profile = reference if out.image is not None or out.outcome == "error" else (None, None)
    return CellResult(
        id=cell.id, index=cell.index, scene=cell.scene.stem, scene_path=str(cell.scene.path), profile=cell.profile.name,
        pipeline=cell.pipeline, variant=cell.variant, frame=cell.frame, outcome=out.outcome, expected=expected,
        expected_outcome=expected_outcome + (f" ({expectation.capability})" if expectation and expectation.capability else ""),
        capability=out.capability, message=out.message, reference=rel(ref_path, run_dir), reference_profile=ref_profile,
        flip_mean=out.flip_mean, flip_p99=out.flip_p99, abs_fraction=out.abs_fraction, ms=out.ms, size=out.size,
        settings=dict(cell.settings), warnings=list(out.warnings), **files,
    )


def task_for(cell: Cell, spec: MatrixSpec, rerun: int) -> tuple[CellTask, tuple[Path | None, str | None]]:
    ref_path, ref_profile = references.lookup(spec.references, cell)
    task = CellTask(
        id=cell.id, scene_path=str(cell.scene.path), scene_label=str(cell.scene.path), profile=cell.profile,
        pipeline=cell.pipeline, settings=dict(cell.settings), time=cell.time, tolerance=cell.tolerance,
        session_key=cell.session_key, reference=ref_path.read_bytes() if ref_path else None,
        reference_label=str(ref_path) if ref_path else None, rerun=rerun,
        known=references.known_agreement(spec.references, cell, ref_path) if ref_profile != cell.profile.name else None,
    )
    return task, (ref_path, ref_profile)


def groups_of(tasks: list[CellTask]) -> list[list[CellTask]]:
    """Consecutive tasks with the same session key, together (they share a prepared renderer)."""
    groups: list[list[CellTask]] = []
    for task in tasks:
        if groups and groups[-1][0].session_key == task.session_key:
            groups[-1].append(task)
        else:
            groups.append([task])
    return groups


def make_backend(options: RunOptions):
    from passkit.matrix.backends import InProcess, LocalProcesses

    if options.scheduler:
        from passkit.matrix.distributed import DaskCluster

        return DaskCluster(options.scheduler)
    workers = (os.cpu_count() or 1) if options.workers is None else options.workers
    if workers < 0:
        raise PasskitError(f"--workers: expected a count >= 0, got {workers}")
    return InProcess() if workers == 0 else LocalProcesses(workers)


@contextmanager
def _sigterm_interrupts():
    """SIGTERM (a farm stopping the job) ends the run the way Ctrl-C does: finished cells kept."""
    def handler(signum, frame):
        raise Interrupted("terminated")

    try:
        previous = signal.signal(signal.SIGTERM, handler)
    except ValueError:  # not the main thread: leave signals alone
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _prepare_dir(out: Path, fingerprint: dict[str, Any], resume: bool) -> dict[str, CellResult]:
    """Create or reuse the run folder; the finished cells of a resumed run, by id."""
    run_file = out / RUN_FILE
    if resume:
        try:
            recorded = json.loads(run_file.read_text())
        except (OSError, ValueError):
            raise PasskitError(f"--resume {out}: not a matrix run folder (no readable {RUN_FILE})") from None
        if recorded.get("fingerprint") != fingerprint:
            raise PasskitError(f"--resume {out}: that run was started with other options ({json.dumps(recorded.get('fingerprint'))}); rerun with the same matrix, --only, --set, --rerun and --shard")
        done = {}
        for path in sorted((out / "cells").rglob("*.json")):
            try:
                record = CellResult.from_dict(json.loads(path.read_text()))
            except (OSError, ValueError, TypeError):
                continue  # a record cut short is rendered again
            done[record.id] = record
        return done
    if out.exists() and not out.is_dir():
        raise PasskitError(f"--out {out}: is a file")
    if run_file.is_file():  # an earlier run in this folder: its cells are not this run's
        for sub in ("cells", "images"):
            shutil.rmtree(out / sub, ignore_errors=True)
    out.mkdir(parents=True, exist_ok=True)
    image.write_text_atomic(str(run_file), json.dumps({"fingerprint": fingerprint, "started": time.strftime("%Y-%m-%dT%H:%M:%S%z")}, indent=1))
    return {}


def plan(spec: MatrixSpec, registry: Registry, options: RunOptions) -> tuple[list[Cell], list[Cell]]:
    """(every cell of the matrix, the cells this run renders: ``--only``, then ``--shard``)."""
    everything = expand(spec, registry, options.sets)
    cells = select(everything, options.only)
    if options.only and not cells:
        raise PasskitError(f"--only {' '.join(options.only)}: matches no cell of {spec.path}")
    if options.shard:
        cells = shard(cells, *options.shard)
    return everything, cells


def run(matrix: str | Path, options: RunOptions, *, registry: Registry | None = None, progress: Callable[[int, int], None] | None = None) -> RunResult:
    """Run the matrix file ``matrix``; exit code 0 when every cell has its expected outcome, else 1."""
    if options.rerun < 0:
        raise PasskitError(f"--rerun: expected a count >= 0, got {options.rerun}")
    registry = registry or build_registry()
    spec = load_matrix(matrix, registry)
    backend = make_backend(options)
    backend.start()  # the workers start up while the cells are planned and the references read
    try:
        everything, cells = plan(spec, registry, options)
        references.check_root(spec.references)
        out = Path(options.out)
        done = _prepare_dir(out, options.fingerprint(spec), options.resume)
    except BaseException:
        backend.close()
        raise
    start = time.perf_counter()
    finished = dict(done)
    complete = False
    try:
        with _sigterm_interrupts():
            _render(spec, options, backend, [c for c in cells if c.id not in done], out, finished, progress, len(cells))
            complete = True
    finally:
        backend.close()
        results = [finished[c.id] for c in cells if c.id in finished]
        extra = {"complete": complete, "wall_s": time.perf_counter() - start, "backend": backend.name, "workers": backend.workers}
        if not (options.only or options.shard):
            extra["unused_references"] = _unused(spec, everything, out, warn=complete)
        summary = write_outputs(out, spec, results, extra)
    code = 0 if complete and all(r.expected for r in results) else 1
    return RunResult(code, results, summary, out)


def _render(spec, options, backend, todo: list[Cell], out: Path, finished: dict[str, CellResult], progress, total: int) -> None:
    """Render ``todo`` on ``backend``, recording each cell (atomically) into ``finished`` and ``out/cells``."""
    by_id = {c.id: c for c in todo}
    tasks, refs = [], {}
    for cell in todo:
        task, refs[cell.id] = task_for(cell, spec, options.rerun)
        tasks.append(task)
    if progress:
        progress(len(finished), total)
    for outputs in backend.run(groups_of(tasks)) if tasks else ():
        for output in outputs:
            record = cell_result(by_id[output.id], output, out, refs[output.id])
            path = out / "cells" / f"{record.id}.json"
            path.parent.mkdir(parents=True, exist_ok=True)
            image.write_text_atomic(str(path), json.dumps(record.as_dict(), indent=1))
            finished[record.id] = record
        if progress:
            progress(len(finished), total)


def _unused(spec: MatrixSpec, everything: list[Cell], out: Path, *, warn: bool) -> list[str]:
    """The reference files no cell of the whole matrix uses (one warning line naming a few), relative to ``out``."""
    stale = references.unused(spec.references, everything)
    if stale and warn:
        shown = ", ".join(str(p.relative_to(spec.references)) for p in stale[:5]) + (" ..." if len(stale) > 5 else "")
        log.warning("%s: %d reference file%s no cell uses (delete them): %s", spec.references, len(stale), "s" * (len(stale) != 1), shown)
    return [rel(p, out) for p in stale]


def write_outputs(out: Path, spec: MatrixSpec | None, results: list[CellResult], extra: dict[str, Any], *, title: str | None = None, meta: dict[str, Any] | None = None) -> dict[str, Any]:
    """``results.json``, ``junit.xml`` and ``report.html`` of ``results`` (paths relative to ``out``)."""
    summary = summarize(results, **extra)
    header = meta or {"matrix": str(spec.path), "references": rel(spec.references, out), "name": spec.name}
    image.write_text_atomic(str(out / RESULTS_FILE), json.dumps({**header, "cells": [r.as_dict() for r in results], "summary": summary}, indent=1))
    name = title or header.get("name") or "passkit matrix"
    report.write_junit(out / "junit.xml", results, summary, name=name)
    report.write_report(out, results, summary, title=name)
    return summary


def load_run(run_dir: Path) -> tuple[dict[str, Any], list[CellResult]]:
    """(header, cells) of a run folder's ``results.json``."""
    path = Path(run_dir) / RESULTS_FILE
    try:
        data = json.loads(path.read_text())
        cells = [CellResult.from_dict(c) for c in data["cells"]]
    except FileNotFoundError:
        raise PasskitError(f"{path}: no such file (is {run_dir} a matrix run folder?)") from None
    except (OSError, ValueError, KeyError, TypeError) as err:
        raise PasskitError(f"{path}: not a matrix results file ({err})") from None
    return data, cells


def merge(run_dirs: Iterable[Path], out: Path) -> RunResult:
    """One report of several runs (shards): ``passkit matrix report``. Paths are rewritten relative to ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    merged: dict[str, CellResult] = {}
    header: dict[str, Any] = {}
    extra = {"complete": True, "wall_s": 0.0, "backend": "merged", "workers": 0, "runs": []}
    for run_dir in run_dirs:
        data, cells = load_run(run_dir)
        header = header or {k: data.get(k) for k in ("matrix", "name")}
        summary = data.get("summary", {})
        extra["complete"] = extra["complete"] and bool(summary.get("complete", True))
        extra["wall_s"] += float(summary.get("wall_s", 0.0))
        extra["runs"].append(str(run_dir))
        for cell in cells:
            for attr in ("image", "heatmap", "diff", "reference"):
                value = getattr(cell, attr)
                if value is not None:
                    setattr(cell, attr, rel((Path(run_dir) / value).resolve(), out.resolve()))
            if cell.id in merged:
                raise PasskitError(f"{run_dir}: cell {cell.id} is also in another of the runs merged (shards of one matrix do not overlap)")
            merged[cell.id] = cell
    results = sorted(merged.values(), key=lambda c: c.index)
    summary = write_outputs(out, None, results, extra, title=header.get("name"), meta=header)
    code = 0 if extra["complete"] and all(r.expected for r in results) else 1
    return RunResult(code, results, summary, out)


def accept(run_dir: Path, only: list[str], promote: bool, *, registry: Registry | None = None) -> list[str]:
    """``passkit matrix accept``: the run's images of ``new`` and ``fail`` cells become references.

    With ``only`` globs, the cells whose ids match (any outcome but ``pass``,
    whose image already agrees). With ``promote``, references then move up
    to ancestors where every descendant's image agrees. One line per action.
    """
    from fnmatch import fnmatchcase

    header, results = load_run(run_dir)
    if not header.get("matrix"):
        raise PasskitError(f"{run_dir}: a merged report cannot be accepted; accept each shard's run folder")
    registry = registry or build_registry()
    spec = load_matrix(header["matrix"], registry)
    by_id = {c.id: c for c in expand(spec, registry)}
    run: list[references.Candidate] = []
    picked: list[references.Candidate] = []
    for record in results:
        cell = by_id.get(record.id)
        if cell is None or record.image is None:
            continue
        candidate = references.Candidate(cell, Path(run_dir) / record.image)
        if not candidate.image.is_file():
            raise PasskitError(f"{candidate.image}: the run's image of {record.id} is missing")
        run.append(candidate)
        wanted = any(fnmatchcase(record.id, p) for p in only) and record.outcome != "pass" if only else record.outcome in ("new", "fail")
        if wanted:
            picked.append(candidate)
    if only and not picked:
        raise PasskitError(f"--only {' '.join(only)}: matches no cell of {run_dir} with an image to accept")
    lines = references.accept(spec.references, picked)
    if promote:
        lines += references.promote(spec.references, run)
    return lines
