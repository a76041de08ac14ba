"""The matrix file: TOML naming scenes, profiles, pipelines, variants, frames, tolerances and expectations.

Paths in it are relative to the file. Every mistake is a
:class:`~passkit.errors.PasskitError` naming the file and the key (exit 2):
unknown keys, wrong types, a glob that matches nothing, an unknown profile,
pipeline or setting, two cells with the same id. A scene path without glob
characters that does not exist is *not* an error here: its cells become
``error`` cells naming the file, and the rest of the matrix runs. The format
is documented in ``docs/matrix.md``.
"""

from __future__ import annotations

import glob
import math
import tomllib
from dataclasses import dataclass, field, fields, replace
from fnmatch import fnmatchcase
from pathlib import Path
from typing import Any

from passkit.core.registry import Registry
from passkit.core.config.profile import Profile
from passkit.core.config.settings import resolve_settings
from passkit.errors import PasskitError

#: The glob fields ``[[expect]]`` and ``[[tolerance.override]]`` entries select cells by.
SELECTORS = ("scene", "profile", "pipeline", "variant", "frame")
#: Outcomes an ``[[expect]]`` entry may declare (``new`` is never expected).
EXPECTABLE = ("pass", "fail", "refused", "error", "flaky")
DEFAULT_FRAME = "default"
DEFAULT_VARIANT = "default"

_MATRIX_KEYS = {"name", "scenes", "profiles", "pipelines", "frames", "references"}
_TOP_KEYS = {"matrix", "variants", "tolerance", "expect"}
_GLOB_CHARS = set("*?[")


@dataclass(frozen=True)
class Tolerance:
    """How far a cell's display image may be from its reference and still pass.

    ``flip_mean`` and ``flip_p99`` bound the mean and the 99th percentile of
    the NVIDIA FLIP error map (0 = identical, 1 = maximal; LDR FLIP at 67
    pixels per degree). ``abs_threshold`` is a per-pixel bound on the largest
    channel difference of the 8-bit display images, as a fraction of full
    scale (0.05 is about 13/255); at most ``abs_fraction`` of the pixels may
    exceed it.
    """

    flip_mean: float = 0.01
    flip_p99: float = 0.2
    abs_threshold: float = 0.05
    abs_fraction: float = 0.01

    @classmethod
    def keys(cls) -> tuple[str, ...]:
        return tuple(f.name for f in fields(cls))


@dataclass(frozen=True)
class Selector:
    """Glob patterns over a cell's fields (absent = any); ``where`` names the entry for messages."""

    patterns: dict[str, str]
    where: str

    def matches(self, fields_: dict[str, str]) -> bool:
        return all(fnmatchcase(fields_[key], pattern) for key, pattern in self.patterns.items())


@dataclass(frozen=True)
class Expectation:
    selector: Selector
    outcome: str
    capability: str | None = None
    reason: str = ""


@dataclass(frozen=True)
class ToleranceOverride:
    selector: Selector
    values: dict[str, float]


@dataclass(frozen=True)
class SceneEntry:
    """One scene: its path (absolute) and ``stem``, the name cells use."""

    path: Path
    stem: str


@dataclass
class MatrixSpec:
    """A parsed, validated matrix file."""

    path: Path
    name: str
    scenes: list[SceneEntry]
    profiles: list[Profile]
    pipelines: list[str] | None  # None: each scene's own pipeline
    frames: list[float | None]  # None: the scene's startTimeCode (0 when none), as usdrecord
    references: Path
    variants: dict[str, dict[str, Any]]
    tolerance: Tolerance
    overrides: list[ToleranceOverride] = field(default_factory=list)
    expectations: list[Expectation] = field(default_factory=list)

    def tolerance_for(self, cell_fields: dict[str, str]) -> Tolerance:
        tol = self.tolerance
        for override in self.overrides:
            if override.selector.matches(cell_fields):
                tol = replace(tol, **override.values)
        return tol

    def expectation_for(self, cell_fields: dict[str, str]) -> Expectation | None:
        return next((e for e in self.expectations if e.selector.matches(cell_fields)), None)


def frame_label(time: float | None) -> str:
    """A cell's frame in its id: ``default`` or the time code (``12``, ``12.5``)."""
    return DEFAULT_FRAME if time is None else f"{time:g}"


def load_matrix(path: str | Path, registry: Registry) -> MatrixSpec:
    """Read and validate the matrix file ``path`` against the installed ``registry``."""
    path = Path(path)
    try:
        with open(path, "rb") as fh:
            raw = tomllib.load(fh)
    except FileNotFoundError:
        raise PasskitError(f"{path}: no such matrix file") from None
    except OSError as err:
        raise PasskitError(f"{path}: cannot read matrix file: {err.strerror}") from None
    except tomllib.TOMLDecodeError as err:
        raise PasskitError(f"{path}: malformed TOML: {err}") from None
    return _Parser(path.resolve(), registry).parse(raw)


class _Parser:
    def __init__(self, path: Path, registry: Registry):
        self.path = path
        self.base = path.parent
        self.registry = registry

    def error(self, key: str, message: str) -> PasskitError:
        return PasskitError(f"{self.path}: key '{key}': {message}")

    # -- generic checks ----------------------------------------------------------------
    def table(self, value: Any, key: str) -> dict[str, Any]:
        if not isinstance(value, dict):
            raise self.error(key, f"must be a table, got {value!r}")
        return value

    def known(self, table: dict[str, Any], allowed: set[str] | tuple[str, ...], prefix: str) -> None:
        for key in table:
            if key not in allowed:
                raise self.error(f"{prefix}{key}", f"unknown key (expected one of {', '.join(sorted(allowed))})")

    def strings(self, value: Any, key: str) -> list[str]:
        if not (isinstance(value, list) and value and all(isinstance(v, str) and v for v in value)):
            raise self.error(key, f"must be a non-empty list of strings, got {value!r}")
        return value

    def name(self, value: str, key: str) -> str:
        if "/" in value or "\\" in value or value.startswith(".") or not value.strip():
            raise self.error(key, f"{value!r} cannot name a folder (no '/', '\\' or leading '.')")
        return value

    # -- sections ----------------------------------------------------------------------
    def parse(self, raw: dict[str, Any]) -> MatrixSpec:
        self.known(raw, _TOP_KEYS, "")
        if "matrix" not in raw:
            raise self.error("matrix", "missing: the [matrix] table names scenes and profiles")
        matrix = self.table(raw["matrix"], "matrix")
        self.known(matrix, _MATRIX_KEYS, "matrix.")
        for required in ("scenes", "profiles"):
            if required not in matrix:
                raise self.error(f"matrix.{required}", "missing")
        name = matrix.get("name", self.path.stem)
        if not isinstance(name, str):
            raise self.error("matrix.name", f"must be a string, got {name!r}")
        references = matrix.get("references", "references")
        if not isinstance(references, str) or not references:
            raise self.error("matrix.references", f"must be a folder path, got {references!r}")
        spec = MatrixSpec(
            path=self.path,
            name=name,
            scenes=self.scenes(matrix["scenes"]),
            profiles=self.profiles(matrix["profiles"]),
            pipelines=self.pipelines(matrix["pipelines"]) if "pipelines" in matrix else None,
            frames=self.frames(matrix["frames"]) if "frames" in matrix else [None],
            references=(self.base / references).resolve(),
            variants=self.variants(raw.get("variants", {DEFAULT_VARIANT: {}})),
            tolerance=Tolerance(),
        )
        if "tolerance" in raw:
            spec.tolerance, spec.overrides = self.tolerance(raw["tolerance"])
        spec.expectations = [self.expectation(entry, i) for i, entry in enumerate(self.entries(raw.get("expect", []), "expect"))]
        return spec

    def scenes(self, value: Any) -> list[SceneEntry]:
        found: dict[Path, SceneEntry] = {}
        stems: dict[str, Path] = {}
        for i, pattern in enumerate(self.strings(value, "matrix.scenes")):
            key = f"matrix.scenes[{i}]"
            full = self.base / pattern
            if _GLOB_CHARS & set(pattern):
                paths = sorted(Path(p) for p in glob.glob(str(full), recursive=True))
                if not paths:
                    raise self.error(key, f"{pattern!r} matches no file")
            else:
                paths = [full]  # a missing file is an error cell naming it, not a bad matrix
            for p in paths:
                p = p.resolve()
                if p in found:
                    continue
                stem = p.stem
                if stem in stems:
                    raise self.error(key, f"two scenes named '{stem}' ({stems[stem]} and {p}): cell ids use the file stem")
                stems[stem] = p
                found[p] = SceneEntry(p, stem)
        return list(found.values())

    def profiles(self, value: Any) -> list[Profile]:
        out: dict[str, Profile] = {}
        for i, ref in enumerate(self.strings(value, "matrix.profiles")):
            key = f"matrix.profiles[{i}]"
            target = ref if ref in self.registry.profiles.names() else str(self.base / ref)
            try:
                profile = self.registry.profiles.resolve(target)
            except PasskitError as err:
                raise self.error(key, str(err)) from None
            self.name(profile.name, key)
            try:  # a profile's settings are checked here, once, not in every cell it renders
                resolve_settings(self.registry.declared_settings(), [(f"profile {profile.path or profile.name}", profile.settings)])
            except PasskitError as err:
                raise self.error(key, str(err)) from None
            if profile.name in out:
                raise self.error(key, f"profile '{profile.name}' is listed twice (cell ids use the profile name)")
            out[profile.name] = profile
        return list(out.values())

    def pipelines(self, value: Any) -> list[str]:
        names = self.strings(value, "matrix.pipelines")
        for i, name in enumerate(names):
            if name not in self.registry.pipelines:
                installed = ", ".join(sorted(self.registry.pipelines)) or "none"
                raise self.error(f"matrix.pipelines[{i}]", f"unknown pipeline '{name}' (installed: {installed})")
        if len(set(names)) != len(names):
            raise self.error("matrix.pipelines", "lists a pipeline twice")
        return names

    def frames(self, value: Any) -> list[float | None]:
        if not isinstance(value, list) or not value:
            raise self.error("matrix.frames", f"must be a non-empty list of time codes, got {value!r}")
        out: list[float | None] = []
        for i, item in enumerate(value):
            if item == DEFAULT_FRAME:
                out.append(None)
            elif isinstance(item, (int, float)) and not isinstance(item, bool) and math.isfinite(item):
                out.append(float(item))
            else:
                raise self.error(f"matrix.frames[{i}]", f"must be a time code (a number) or \"default\", got {item!r}")
        labels = [frame_label(t) for t in out]
        if len(set(labels)) != len(labels):
            raise self.error("matrix.frames", "lists a frame twice")
        return out

    def variants(self, value: Any) -> dict[str, dict[str, Any]]:
        table = self.table(value, "variants")
        if not table:
            raise self.error("variants", "is empty (leave it out for one variant 'default')")
        declared = self.registry.declared_settings()
        out = {}
        for name, settings in table.items():
            key = f"variants.{name}"
            self.name(name, key)
            settings = self.table(settings, key)
            for setting, raw in settings.items():
                if setting not in declared:
                    raise self.error(f"{key}.{setting}", "unknown setting (see `passkit passes`)")
                declared[setting].coerce(raw, f"{self.path}: key '{key}'")
            out[name] = dict(settings)
        return out

    def entries(self, value: Any, key: str) -> list[dict[str, Any]]:
        if not (isinstance(value, list) and all(isinstance(v, dict) for v in value)):
            raise self.error(key, "must be an array of tables ([[...]])")
        return value

    def selector(self, entry: dict[str, Any], where: str) -> Selector:
        patterns = {}
        for key in SELECTORS:
            if key in entry:
                if not isinstance(entry[key], str) or not entry[key]:
                    raise self.error(f"{where}.{key}", f"must be a glob string, got {entry[key]!r}")
                patterns[key] = entry[key]
        return Selector(patterns, where)

    def tolerance(self, value: Any) -> tuple[Tolerance, list[ToleranceOverride]]:
        table = self.table(value, "tolerance")
        self.known(table, {*Tolerance.keys(), "override"}, "tolerance.")
        base = Tolerance(**self.tolerance_values(table, "tolerance"))
        overrides = []
        for i, entry in enumerate(self.entries(table.get("override", []), "tolerance.override")):
            where = f"tolerance.override[{i}]"
            self.known(entry, {*SELECTORS, *Tolerance.keys()}, f"{where}.")
            values = self.tolerance_values(entry, where)
            if not values:
                raise self.error(where, f"sets no tolerance (one of {', '.join(Tolerance.keys())})")
            overrides.append(ToleranceOverride(self.selector(entry, where), values))
        return base, overrides

    def tolerance_values(self, table: dict[str, Any], where: str) -> dict[str, float]:
        out = {}
        for key in Tolerance.keys():
            if key in table:
                value = table[key]
                if isinstance(value, bool) or not isinstance(value, (int, float)) or not (0 <= value <= 1):
                    raise self.error(f"{where}.{key}", f"must be a number in [0, 1], got {value!r}")
                out[key] = float(value)
        return out

    def expectation(self, entry: dict[str, Any], index: int) -> Expectation:
        where = f"expect[{index}]"
        self.known(entry, {*SELECTORS, "outcome", "capability", "reason"}, f"{where}.")
        outcome = entry.get("outcome")
        if outcome not in EXPECTABLE:
            raise self.error(f"{where}.outcome", f"must be one of {', '.join(EXPECTABLE)}, got {outcome!r}")
        capability = entry.get("capability")
        if capability is not None:
            if outcome != "refused":
                raise self.error(f"{where}.capability", "only a 'refused' outcome names a capability")
            if not isinstance(capability, str) or not capability:
                raise self.error(f"{where}.capability", f"must be a capability name, got {capability!r}")
        reason = entry.get("reason", "")
        if not isinstance(reason, str):
            raise self.error(f"{where}.reason", f"must be a string, got {reason!r}")
        return Expectation(self.selector(entry, where), outcome, capability, reason)
