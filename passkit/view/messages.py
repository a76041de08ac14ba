"""What the viewer's page can change, and the validation of the page's messages.

A message from the page is one JSON object whose fields are a subset of
:data:`FIELDS`; each replaces the state's value (``orbit`` field by field,
``settings`` key by key, a setting of ``null`` dropping the page's override).
A message with an unknown field, a value of the wrong JSON type or a name the
viewer did not offer (profile, pipeline, AOV, camera, setting key) is refused
whole: :class:`BadMessage`, which the server logs and ignores. A setting value
of the right type that its setting refuses (out of range, not a choice) is a
:class:`~passkit.errors.PasskitError` the page shows. Numbers outside the
free camera's limits are clamped, times to the stage's range.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from passkit.core.scene.camera import DEFAULT_DIRECTION, framing_camera, orbit_direction
from passkit.model import Camera
from passkit.passes import Setting

FIELDS = ("profile", "pipeline", "aov", "camera", "orbit", "time", "settings")
ORBIT_FIELDS = ("azimuth", "elevation", "distance", "pan")
#: the default camera's direction (``DEFAULT_DIRECTION``) as orbit angles, degrees
DEFAULT_AZIMUTH = math.degrees(math.atan2(DEFAULT_DIRECTION[0], DEFAULT_DIRECTION[2]))
DEFAULT_ELEVATION = math.degrees(math.asin(DEFAULT_DIRECTION[1]))
ELEVATION_LIMIT = 89.0  # degrees: the view never looks straight along the up axis
DISTANCE_LIMITS = (0.02, 50.0)  # times the framing distance
PAN_LIMIT = 20.0  # bounding radii
#: JSON types a setting's value may arrive as, by the setting's kind (a JSON bool is never a number)
_JSON_KINDS = {bool: (bool,), int: (int,), float: (int, float), str: (str,)}


class BadMessage(ValueError):
    """A page message the viewer ignores (unknown field, wrong type, a name it did not offer)."""


@dataclass(frozen=True)
class Orbit:
    """The free camera: ``framing_camera`` about the scene bounds from these angles (degrees), ``distance``
    times the framing distance, the target moved by ``pan`` (right, up) bounding radii."""

    azimuth: float = DEFAULT_AZIMUTH  # from +Z towards +X about +Y, in [0, 360)
    elevation: float = DEFAULT_ELEVATION  # above the XZ plane, within +-ELEVATION_LIMIT
    distance: float = 1.0
    pan: tuple[float, float] = (0.0, 0.0)

    def camera(self, bounds: np.ndarray | None) -> Camera:
        return framing_camera(bounds, orbit_direction(self.azimuth, self.elevation), self.distance, self.pan)

    def as_dict(self) -> dict[str, Any]:
        return {"azimuth": self.azimuth, "elevation": self.elevation, "distance": self.distance, "pan": list(self.pan)}


@dataclass(frozen=True)
class ViewState:
    """Everything one frame of the viewer depends on; the page's messages make new ones."""

    profile: str  # a key of Choices.profiles
    pipeline: str
    aov: str = ""  # a graph resource shown instead of the back buffer; "" the back buffer
    camera: str = ""  # a stage camera's prim path; "" the free camera (orbit)
    orbit: Orbit = Orbit()
    time: float | None = None  # time code; None when the stage has no time range (its startTimeCode, 0)
    settings: tuple[tuple[str, Any], ...] = ()  # the page's setting overrides, sorted by key

    def overrides(self) -> dict[str, Any]:
        return dict(self.settings)

    def as_dict(self) -> dict[str, Any]:
        return {
            "profile": self.profile, "pipeline": self.pipeline, "aov": self.aov, "camera": self.camera,
            "orbit": self.orbit.as_dict(), "time": self.time, "settings": self.overrides(),
        }


@dataclass
class Choices:
    """What the page may pick: fixed at start, except ``aovs`` (the resources of the current pipeline and profile)."""

    profiles: dict[str, Any]  # menu name -> profile reference: a name, or the TOML path given on the command line
    pipelines: list[str]
    cameras: list[str]
    time_range: tuple[float, float] | None
    settings: dict[str, Setting]  # every declared setting, by key
    aovs: list[str] = field(default_factory=list)


def _number(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise BadMessage(f"{where}: expected a finite number, got {value!r}")
    return float(value)


def _name(value: Any, where: str, offered) -> str:
    if not isinstance(value, str):
        raise BadMessage(f"{where}: expected a string, got {value!r}")
    if value not in offered:
        raise BadMessage(f"{where}: {value!r} is not one the viewer offers")
    return value


def _orbit(orbit: Orbit, value: Any) -> Orbit:
    if not isinstance(value, dict):
        raise BadMessage(f"orbit: expected an object, got {value!r}")
    unknown = sorted(set(value) - set(ORBIT_FIELDS))
    if unknown:
        raise BadMessage(f"orbit: unknown field {unknown[0]!r} (known: {', '.join(ORBIT_FIELDS)})")
    changes: dict[str, Any] = {}
    if "azimuth" in value:
        changes["azimuth"] = _number(value["azimuth"], "orbit.azimuth") % 360.0
    if "elevation" in value:
        changes["elevation"] = min(max(_number(value["elevation"], "orbit.elevation"), -ELEVATION_LIMIT), ELEVATION_LIMIT)
    if "distance" in value:
        changes["distance"] = min(max(_number(value["distance"], "orbit.distance"), DISTANCE_LIMITS[0]), DISTANCE_LIMITS[1])
    if "pan" in value:
        pan = value["pan"]
        if not isinstance(pan, list) or len(pan) != 2:
            raise BadMessage(f"orbit.pan: expected [right, up], got {pan!r}")
        changes["pan"] = tuple(min(max(_number(v, "orbit.pan"), -PAN_LIMIT), PAN_LIMIT) for v in pan)
    return replace(orbit, **changes)


def _settings(current: dict[str, Any], value: Any, declared: dict[str, Setting]) -> tuple[tuple[str, Any], ...]:
    """The overrides after ``value`` (``{key: value | None}``); wrong JSON types are BadMessage, refused values PasskitError."""
    if not isinstance(value, dict):
        raise BadMessage(f"settings: expected an object, got {value!r}")
    out = dict(current)
    for key, raw in value.items():
        setting = declared.get(key)
        if setting is None:
            raise BadMessage(f"settings: unknown setting {key!r}")
        if raw is None:
            out.pop(key, None)
            continue
        kinds = (str,) if setting.parse is not None else _JSON_KINDS.get(setting.kind, (str,))  # a parsed setting: its text form
        if not isinstance(raw, kinds) or (setting.kind is not bool and isinstance(raw, bool)) or (isinstance(raw, float) and not math.isfinite(raw)):
            raise BadMessage(f"settings: {key}: expected a {setting.kind.__name__}, got {raw!r}")
        setting.coerce(raw, "the page")  # a refused value: PasskitError, shown on the page
        out[key] = raw
    return tuple(sorted(out.items()))


def apply_message(state: ViewState, message: Any, choices: Choices) -> ViewState:
    """The state after one page message (see the module docstring for what is refused and how)."""
    if not isinstance(message, dict):
        raise BadMessage(f"expected a JSON object, got {type(message).__name__}")
    unknown = sorted(set(message) - set(FIELDS))
    if unknown:
        raise BadMessage(f"unknown field {unknown[0]!r} (known: {', '.join(FIELDS)})")
    changes: dict[str, Any] = {}
    if "profile" in message:
        changes["profile"] = _name(message["profile"], "profile", choices.profiles)
    if "pipeline" in message:
        changes["pipeline"] = _name(message["pipeline"], "pipeline", choices.pipelines)
    if "aov" in message:
        changes["aov"] = _name(message["aov"], "aov", ["", *choices.aovs])
    elif changes.get("profile", state.profile) != state.profile or changes.get("pipeline", state.pipeline) != state.pipeline:
        changes["aov"] = ""  # another pipeline or profile may not have it
    if "camera" in message:
        changes["camera"] = _name(message["camera"], "camera", ["", *choices.cameras])
    if "orbit" in message:
        changes["orbit"] = _orbit(state.orbit, message["orbit"])
    if "time" in message:
        if choices.time_range is None:
            raise BadMessage("time: the stage has no time range")
        start, end = choices.time_range
        changes["time"] = min(max(_number(message["time"], "time"), start), end)
    if "settings" in message:
        changes["settings"] = _settings(state.overrides(), message["settings"], choices.settings)
    return replace(state, **changes)

