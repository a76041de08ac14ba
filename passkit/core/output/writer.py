"""Image files written on a thread while the next frame renders.

:class:`FrameWriter` runs write jobs (closures that encode and write one
frame's files, atomically, through :mod:`passkit.core.output.image`) on one thread,
in order. OpenImageIO releases the GIL while it encodes and compresses, so
a PNG sequence's encoding overlaps the next frame's extraction and drawing.
The queue is bounded (:data:`QUEUED_FRAMES`): a writer slower than the
renderer holds the render loop back instead of holding frames in memory.
A job's error is raised by the next :meth:`put` or by :meth:`close`, and no
job runs after one failed (so no later frame appears after an earlier one
could not be written).
"""

from __future__ import annotations

import queue
import threading
from typing import Callable

#: frames waiting to be written at most (each holds its pixels)
QUEUED_FRAMES = 2

_STOP = object()


class FrameWriter:
    """``put(job)`` frames' write jobs; ``close()`` waits for them (use it as a context manager)."""

    def __init__(self, queued: int = QUEUED_FRAMES):
        self._queue: queue.Queue = queue.Queue(maxsize=queued)
        self._error: BaseException | None = None
        self.written = 0  # jobs completed: frames whose files are all in place
        self._thread = threading.Thread(target=self._run, name="passkit-writer", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while True:
            job = self._queue.get()
            try:
                if job is _STOP:
                    return
                if self._error is None:
                    job()
                    self.written += 1
            except BaseException as err:  # handed to the render loop's thread
                self._error = err
            finally:
                self._queue.task_done()

    def _raise(self) -> None:
        if self._error is not None:
            err, self._error = self._error, None
            raise err

    def put(self, job: Callable[[], None]) -> None:
        """Queue one frame's write job (blocks while the queue is full)."""
        self._raise()
        self._queue.put(job)

    def close(self) -> None:
        """Wait for every queued job; raise the first error one of them had."""
        if self._thread.is_alive():
            self._queue.put(_STOP)
            self._thread.join()
        self._raise()

    def __enter__(self) -> "FrameWriter":
        return self

    def __exit__(self, kind, value, tb) -> None:
        if kind is None:
            self.close()
            return
        # the loop failed or was interrupted: let the queued jobs finish (each file is atomic), keep the loop's error
        if self._thread.is_alive():
            self._queue.put(_STOP)
            self._thread.join()
