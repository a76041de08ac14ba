"""Where cells render: in this process, in local worker processes, or (``distributed``) on a Dask cluster.

A backend takes groups of :class:`~passkit.matrix.worker.CellTask` (the
frames of one scene, profile, pipeline and variant, which share a prepared
renderer) and yields each group's outputs as it finishes, in any order.
"""

from __future__ import annotations

import multiprocessing
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Iterator

from passkit.matrix.worker import CellOutput, CellRenderer, CellTask, run_group, warm_up


class InProcess:
    """Every cell in this process, in order (``--workers 0``; the pytest plugin)."""

    name = "in-process"
    workers = 1

    def __init__(self, renderer: CellRenderer | None = None):
        self.renderer = renderer or CellRenderer()

    def start(self) -> None:
        pass

    def run(self, groups: list[list[CellTask]]) -> Iterator[list[CellOutput]]:
        for group in groups:
            yield [self.renderer.run(task) for task in group]

    def close(self) -> None:
        self.renderer.close()


class LocalProcesses:
    """``workers`` long-lived processes (spawned: a GL context is never inherited through fork).

    A worker that dies (a crash in a driver or a native library) takes its
    group with it: the groups that had not finished are retried once in a
    fresh pool, and a group that dies twice becomes ``error`` cells.
    """

    name = "processes"

    def __init__(self, workers: int):
        self.workers = workers
        self._executor: ProcessPoolExecutor | None = None

    def start(self) -> None:
        """Start the workers now (each imports passkit and opens its GL context) while the caller prepares tasks."""
        if self._executor is None:
            self._executor = ProcessPoolExecutor(self.workers, mp_context=multiprocessing.get_context("spawn"))
            for _ in range(self.workers):
                self._executor.submit(warm_up)

    def run(self, groups: list[list[CellTask]]) -> Iterator[list[CellOutput]]:
        pending = list(range(len(groups)))
        tries = dict.fromkeys(pending, 0)
        while pending:
            self.start()
            futures: dict[Future, int] = {self._executor.submit(run_group, groups[i]): i for i in pending}
            died = []
            while futures:
                done, _ = wait(futures, return_when=FIRST_COMPLETED)
                for fut in done:
                    index = futures.pop(fut)
                    try:
                        outputs = fut.result()
                    except BrokenProcessPool:
                        died.append(index)
                        continue
                    yield outputs
            self.close()
            pending = []
            for index in sorted(died):
                tries[index] += 1
                if tries[index] < 2:
                    pending.append(index)
                else:
                    yield [CellOutput(t.id, "error", message="the worker process died rendering this cell's group, twice (a crash in the GL driver or a native library)") for t in groups[index]]

    def close(self) -> None:
        if self._executor is None:
            return
        executor, self._executor = self._executor, None
        executor.shutdown(wait=False, cancel_futures=True)
        terminate = getattr(executor, "terminate_workers", None)  # Python 3.14
        if terminate is not None:
            terminate()
        else:
            for process in list((getattr(executor, "_processes", None) or {}).values()):
                process.terminate()
