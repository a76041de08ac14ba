"""Settings resolution: one precedence rule for every plugin.

From weakest to strongest::

    pass default  <  pipeline default  <  profile [settings]  <  stage  <  --set

"stage" means ``passkit:<ns>:<name>`` attributes on the stage's
UsdRender.Settings prim (``passkit:post:exposure`` is ``post.exposure``).
Every key must be declared by a registered pass; an unknown key from any
source is an error naming the source and listing near matches.
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable, Mapping
from typing import Any

from passkit.errors import PasskitError
from passkit.passes import Setting


class Settings(Mapping[str, Any]):
    """Resolved, typed settings; ``origin(key)`` tells where each value came from."""

    def __init__(self, values: dict[str, Any], origins: dict[str, str]):
        self._values = values
        self._origins = origins

    def __getitem__(self, key: str) -> Any:
        try:
            return self._values[key]
        except KeyError:
            raise KeyError(f"setting '{key}' is not declared by any registered pass") from None

    def __iter__(self):
        return iter(self._values)

    def __len__(self) -> int:
        return len(self._values)

    def origin(self, key: str) -> str:
        return self._origins[key]


def parse_assignments(items: Iterable[str]) -> dict[str, str]:
    """``["a.b=1", ...]`` from ``--set`` -> ``{"a.b": "1"}``."""
    out: dict[str, str] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise PasskitError(f"--set: expected KEY=VALUE, got {item!r}")
        out[key.strip()] = value.strip()
    return out


def resolve_settings(
    declared: Mapping[str, Setting],
    layers: Iterable[tuple[str, Mapping[str, Any]]],
) -> Settings:
    """Apply ``layers`` (``(origin, values)``, weakest first) over the declared defaults."""
    values = {key: s.default for key, s in declared.items()}
    origins = {key: "default" for key in declared}
    for origin, layer in layers:
        for key, raw in layer.items():
            setting = declared.get(key)
            if setting is None:
                near = difflib.get_close_matches(key, declared, n=3)
                hint = f" (did you mean {', '.join(near)}?)" if near else ""
                raise PasskitError(f"{origin}: unknown setting '{key}'{hint}")
            values[key] = setting.coerce(raw, origin)
            origins[key] = origin
    return Settings(values, origins)
