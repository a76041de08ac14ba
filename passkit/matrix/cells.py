"""Cells: the matrix expanded, one (scene, profile, pipeline, variant, frame) each.

A cell's id is ``<scene stem>/<profile name>/<pipeline>/<variant>/<frame>``
(frame ``default`` for the scene's startTimeCode, 0 when none, as usdrecord). Expansion order is scenes
(as listed, globs sorted) x profiles x pipelines x variants x frames, so the
frames of one (scene, profile, pipeline, variant) are neighbours and share
one prepared renderer in a worker. ``--only`` globs match ids; ``--shard I/N``
keeps every N-th cell from the I-th, a deterministic interleaved subset.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from fnmatch import fnmatchcase
from typing import Any, Iterable, Sequence

from passkit.core.registry import Registry
from passkit.core.config.profile import Profile
from passkit.core.scene.stage_file import RenderSettingsInfo, open_stage, read_render_settings
from passkit.errors import PasskitError
from passkit.matrix.spec import (
    Expectation,
    MatrixSpec,
    SceneEntry,
    Tolerance,
    frame_label,
)

log = logging.getLogger("passkit")

DEFAULT_PIPELINE = "forward"


@dataclass(frozen=True, eq=False)
class Cell:
    """One render of the matrix and what it is held to."""

    scene: SceneEntry
    profile: Profile
    pipeline: str
    variant: str
    time: float | None
    settings: dict[str, Any]
    size: tuple[int, int]  # the back buffer this cell renders at (the stage's resolution, else the profile's)
    tolerance: Tolerance
    expectation: Expectation | None
    sizes: dict[str, tuple[int, int]] = field(default_factory=dict)  # back buffer per profile of the lineage
    index: int = 0  # position in the whole matrix

    @property
    def frame(self) -> str:
        return frame_label(self.time)

    @property
    def id(self) -> str:
        return f"{self.scene.stem}/{self.profile.name}/{self.pipeline}/{self.variant}/{self.frame}"

    @property
    def key(self) -> str:
        """The id without the profile: what a reference is stored under, per profile."""
        return f"{self.scene.stem}/{self.pipeline}/{self.variant}/{self.frame}"

    @property
    def fields(self) -> dict[str, str]:
        return {"scene": self.scene.stem, "profile": self.profile.name, "pipeline": self.pipeline, "variant": self.variant, "frame": self.frame}

    @property
    def expected_outcome(self) -> str:
        return self.expectation.outcome if self.expectation else "pass"

    @property
    def session_key(self) -> tuple:
        """Cells with the same key share a stage, a compiled graph and GL resources in a worker."""
        return (str(self.scene.path), self.profile.name, self.profile.path, self.pipeline, self.variant, tuple(sorted((k, str(v)) for k, v in self.settings.items())))


def _stage_info(scene: SceneEntry) -> RenderSettingsInfo | None:
    """The stage's render settings, or None when it cannot be opened (its cells report why)."""
    logger = logging.getLogger("passkit")
    level = logger.level
    logger.setLevel(logging.ERROR)  # warnings about the stage come from the cells that render it
    try:
        return read_render_settings(open_stage(scene.path))
    except PasskitError:
        return None
    finally:
        logger.setLevel(level)


def _size(profile: Profile, info: RenderSettingsInfo | None) -> tuple[int, int]:
    return tuple(info.resolution) if info and info.resolution else profile.backbuffer  # type: ignore[return-value]


def expand(spec: MatrixSpec, registry: Registry, sets: dict[str, Any] | None = None) -> list[Cell]:
    """Every cell of ``spec``, with ``sets`` (``--set``) applied after each variant's settings."""
    sets = dict(sets or {})
    declared = registry.declared_settings()
    for key, value in sets.items():
        if key not in declared:
            raise PasskitError(f"--set: unknown setting '{key}' (see `passkit passes`)")
        declared[key].coerce(value, "--set")
    cells: list[Cell] = []
    for scene in spec.scenes:
        info = _stage_info(scene)
        for profile in spec.profiles:
            pipelines = spec.pipelines or [(info.pipeline if info else None) or profile.pipeline or DEFAULT_PIPELINE]
            sizes = {p.name: _size(p, info) for p in profile.lineage()}
            for pipeline in pipelines:
                for variant, settings in spec.variants.items():
                    for time in spec.frames:
                        probe = {"scene": scene.stem, "profile": profile.name, "pipeline": pipeline, "variant": variant, "frame": frame_label(time)}
                        cells.append(Cell(
                            scene=scene, profile=profile, pipeline=pipeline, variant=variant, time=time,
                            settings={**settings, **sets}, size=sizes[profile.name],
                            tolerance=spec.tolerance_for(probe), expectation=spec.expectation_for(probe), sizes=sizes,
                            index=len(cells),
                        ))
    _check_selectors(spec, cells)
    return cells


def _check_selectors(spec: MatrixSpec, cells: list[Cell]) -> None:
    """An ``[[expect]]`` or ``[[tolerance.override]]`` entry that selects no cell is a typo: say which."""
    for selector in [e.selector for e in spec.expectations] + [o.selector for o in spec.overrides]:
        if not any(selector.matches(c.fields) for c in cells):
            shown = ", ".join(f"{k} = {v!r}" for k, v in selector.patterns.items()) or "(no fields)"
            raise PasskitError(f"{spec.path}: key '{selector.where}': {shown} matches no cell of the matrix")


def select(cells: Sequence[Cell], only: Iterable[str] = ()) -> list[Cell]:
    """The cells whose id matches any of the ``only`` globs (all cells without globs)."""
    patterns = list(only)
    if not patterns:
        return list(cells)
    return [c for c in cells if any(fnmatchcase(c.id, p) for p in patterns)]


def parse_shard(text: str) -> tuple[int, int]:
    """``"2/4"`` -> ``(2, 4)``; 1-based."""
    index, sep, count = text.partition("/")
    try:
        i, n = int(index), int(count)
    except ValueError:
        i = n = 0
    if not sep or n < 1 or not 1 <= i <= n:
        raise PasskitError(f"--shard: expected I/N with 1 <= I <= N, got {text!r}")
    return i, n


def shard(cells: Sequence[Cell], index: int, count: int) -> list[Cell]:
    """Cells ``index - 1``, ``index - 1 + count``, ... (1-based ``index``): shards interleave, so each gets every kind of cell."""
    return list(cells[index - 1 :: count])

