"""What a matrix run records: one :class:`CellResult` per cell, and the run's summary.

``results.json`` is ``{"matrix": ..., "references": ..., "cells": [CellResult.as_dict()],
"summary": summarize(cells)}``. Every path in it (``image``, ``reference``,
``heatmap``, ``diff``, ``references``) is relative to the folder that holds
``results.json``, with ``/`` separators, so a run folder can be moved or
served as it is.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import asdict, dataclass, field, fields
from typing import Any

#: Every outcome a cell can have, in the order reports list them.
OUTCOMES = ("fail", "error", "flaky", "new", "refused", "pass")


@dataclass
class CellResult:
    """One cell's outcome.

    ``expected`` is True when ``outcome`` is the one the matrix expects
    (``expected_outcome``: ``pass`` unless an ``[[expect]]`` entry says
    otherwise; a ``new`` cell is never expected). ``capability`` is the
    refused capability (``refused`` cells), ``message`` the one-line reason
    (empty for ``pass``). ``flip_mean`` / ``flip_p99`` are the mean and 99th
    percentile of the FLIP error map, ``abs_fraction`` the fraction of pixels
    whose largest channel difference exceeds the absolute threshold (all
    None without a comparison). ``ms`` is the render time: stage to image in
    memory, wall-clock milliseconds in the worker. ``index`` is the cell's
    position in the whole matrix (shards of one matrix merge back in order);
    ``warnings`` are the distinct passkit warnings its render logged.
    """

    id: str
    scene: str
    scene_path: str
    profile: str
    pipeline: str
    variant: str
    frame: str
    outcome: str
    expected: bool = False
    expected_outcome: str = "pass"
    capability: str | None = None
    message: str = ""
    reference: str | None = None
    reference_profile: str | None = None
    flip_mean: float | None = None
    flip_p99: float | None = None
    abs_fraction: float | None = None
    ms: float | None = None
    image: str | None = None
    heatmap: str | None = None
    diff: str | None = None
    size: list[int] | None = None
    settings: dict[str, Any] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)
    index: int = 0

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "CellResult":
        known = {f.name for f in fields(cls)}
        return cls(**{k: v for k, v in data.items() if k in known})

    @property
    def change(self) -> str | None:
        """How an unexpected outcome differs from the expected one, in words (None when expected)."""
        if self.expected:
            return None
        got = f"{self.outcome} ({self.capability})" if self.capability else self.outcome
        return f"{got}, expected {self.expected_outcome}"


def summarize(cells: list[CellResult], **extra: Any) -> dict[str, Any]:
    """Counts by outcome, the unexpected cells as changes, and ``extra`` (wall time, workers...)."""
    counts = Counter(c.outcome for c in cells)
    changes = [{"id": c.id, "outcome": c.outcome, "expected_outcome": c.expected_outcome, "capability": c.capability, "change": c.change, "message": c.message} for c in cells if not c.expected]
    return {
        "cells": len(cells),
        "outcomes": {o: counts.get(o, 0) for o in OUTCOMES},
        "unexpected": len(changes),
        "changes": changes,
        "render_ms": sum(c.ms or 0.0 for c in cells),
        **extra,
    }
