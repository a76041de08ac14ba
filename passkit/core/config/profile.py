"""Device profiles: what a target device can do, loaded from TOML.

A profile file has top-level ``name``, ``description``, ``source`` (where its
numbers come from), optional ``inherits = "<profile name or path>"`` and
optional ``pipeline`` (the pipeline used when neither the command line nor
the stage names one), then
three tables:

``[caps]``
    capabilities the GPU layer enforces (see :data:`CAPS`);
``[resolution]``
    ``backbuffer = [w, h]`` and ``internal = [w, h]`` in pixels;
``[settings]``
    per-pass settings, either dotted keys (``"csm.cascades" = 4``) or
    sub-tables (``[settings.csm]`` / ``cascades = 4``).

Inheritance merges table by table, key by key (the child wins), as Unreal's
device profiles do. Unknown keys and wrong types are errors naming the file
and the key.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from passkit.errors import PasskitError

#: Capability name -> (type, meaning). The documentation table in the README is generated from this.
CAPS: dict[str, tuple[type, str]] = {
    "max_draw_buffers": (int, "colour attachments one framebuffer may have (1 = no MRT)"),
    "color_half_float": (bool, "rgba16f colour render targets (EXT_color_buffer_half_float)"),
    "color_float": (bool, "rgba32f colour render targets"),
    "depth_texture": (bool, "depth attachments that can be sampled (OES_depth_texture)"),
    "shadow_samplers": (bool, "depth-compare samplers, sampler2DShadow (EXT_shadow_samplers)"),
    "max_texture_size": (int, "largest texture or render-target side, pixels"),
    "stencil_bits": (int, "stencil bits of a depth-stencil attachment (8 for stencil use)"),
    "shading_language": (str, "glsl_es_100 or glsl_330: the language shaders are validated as"),
    "max_vertex_uniform_vectors": (int, "vec4 uniform slots in a vertex shader"),
    "max_fragment_uniform_vectors": (int, "vec4 uniform slots in a fragment shader"),
    "max_varying_vectors": (int, "vec4 varying slots between the stages"),
    "max_vertex_texture_units": (int, "texture units a vertex shader may sample (0: no vertex fetch)"),
    "max_texture_units": (int, "texture units a fragment shader may sample"),
    "instancing": (bool, "instanced draws (EXT_instanced_arrays / GL 3.3)"),
}

SHADING_LANGUAGES = ("glsl_es_100", "glsl_330")
_TOP_KEYS = {"name", "description", "source", "inherits", "pipeline", "caps", "resolution", "settings"}
_RESOLUTION_KEYS = ("backbuffer", "internal")
_BUILTIN_DIR = "profiles"


@dataclass(frozen=True)
class Profile:
    """A resolved device profile (inheritance applied, every capability present)."""

    name: str
    description: str
    source: str
    caps: dict[str, Any]
    backbuffer: tuple[int, int]
    internal: tuple[int, int]
    settings: dict[str, Any] = field(default_factory=dict)
    path: str = ""  # the file it came from
    pipeline: str | None = None  # the pipeline this device renders with unless told otherwise
    parent: "Profile | None" = field(default=None, compare=False, repr=False)  # the profile it inherits, resolved

    def lineage(self) -> list["Profile"]:
        """This profile, then each profile it inherits from, nearest first."""
        chain, here = [], self
        while here is not None:
            chain.append(here)
            here = here.parent
        return chain

    def with_resolution(self, backbuffer: tuple[int, int], internal: tuple[int, int] | None = None) -> "Profile":
        """The same device rendering at another size (``internal`` defaults to ``backbuffer``)."""
        from dataclasses import replace

        return replace(self, backbuffer=backbuffer, internal=internal or backbuffer)

    def as_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "description": self.description,
            "source": self.source,
            "path": self.path,
            "caps": dict(self.caps),
            "resolution": {"backbuffer": list(self.backbuffer), "internal": list(self.internal)},
            "settings": dict(self.settings),
            "pipeline": self.pipeline,
            "inherits": self.parent.name if self.parent else None,
        }


def builtin_profile_paths() -> dict[str, Path]:
    """Name -> path of the profiles shipped in ``passkit/core/config/profiles``."""
    folder = resources.files("passkit.core.config") / _BUILTIN_DIR
    return {Path(str(p)).stem: Path(str(p)) for p in folder.iterdir() if str(p).endswith(".toml")}


class ProfileRegistry:
    """Profiles by name: the built-ins plus those plugins register."""

    def __init__(self, paths: dict[str, Path] | None = None):
        self._paths: dict[str, Path] = dict(builtin_profile_paths() if paths is None else paths)

    def add(self, path: Path) -> None:
        self._paths[Path(path).stem] = Path(path)

    def names(self) -> list[str]:
        return sorted(self._paths)

    def resolve(self, name_or_path: str | Path) -> Profile:
        """A profile by built-in/plugin name or by path to a TOML file."""
        return self._load(str(name_or_path), ())

    def _locate(self, ref: str, relative_to: Path | None) -> Path:
        if ref in self._paths:
            return self._paths[ref]
        candidate = Path(ref)
        if relative_to is not None and not candidate.is_absolute():
            candidate = relative_to.parent / candidate
        if candidate.suffix == ".toml" or candidate.exists():
            if not candidate.is_file():
                raise PasskitError(f"profile file not found: {candidate}")
            return candidate
        raise PasskitError(f"unknown profile '{ref}' (known: {', '.join(self.names())}; or give a path to a .toml file)")

    def _load(self, ref: str, chain: tuple[Path, ...], relative_to: Path | None = None) -> Profile:
        path = self._locate(ref, relative_to).resolve()
        if path in chain:
            cycle = " -> ".join(str(p) for p in (*chain, path))
            raise PasskitError(f"{path}: profile inheritance cycle: {cycle}")
        raw = _read_toml(path)
        _check_keys(path, raw)
        parent = self._load(raw["inherits"], (*chain, path), path) if "inherits" in raw else None
        return _merge(path, raw, parent)


def _read_toml(path: Path) -> dict[str, Any]:
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except OSError as err:
        raise PasskitError(f"{path}: cannot read profile: {err.strerror}") from None
    except tomllib.TOMLDecodeError as err:
        raise PasskitError(f"{path}: malformed TOML: {err}") from None


def _type_name(t: type) -> str:
    return {int: "integer", bool: "boolean", str: "string"}[t]


def _check_type(path: Path, key: str, value: Any, expected: type) -> None:
    ok = isinstance(value, expected) and not (expected is int and isinstance(value, bool))
    if not ok:
        raise PasskitError(f"{path}: key '{key}' must be a {_type_name(expected)}, got {value!r}")


def _check_keys(path: Path, raw: dict[str, Any]) -> None:
    for key in raw:
        if key not in _TOP_KEYS:
            raise PasskitError(f"{path}: unknown key '{key}' (expected one of {', '.join(sorted(_TOP_KEYS))})")
    for key in ("name", "description", "source", "inherits", "pipeline"):
        if key in raw:
            _check_type(path, key, raw[key], str)
    for table in ("caps", "resolution", "settings"):
        if table in raw and not isinstance(raw[table], dict):
            raise PasskitError(f"{path}: key '{table}' must be a table")
    for key, value in raw.get("caps", {}).items():
        if key not in CAPS:
            raise PasskitError(f"{path}: unknown key 'caps.{key}' (known capabilities: {', '.join(CAPS)})")
        _check_type(path, f"caps.{key}", value, CAPS[key][0])
        if key == "shading_language" and value not in SHADING_LANGUAGES:
            raise PasskitError(f"{path}: key 'caps.shading_language' must be one of {', '.join(SHADING_LANGUAGES)}, got {value!r}")
        if CAPS[key][0] is int and value < 0:
            raise PasskitError(f"{path}: key 'caps.{key}' must be >= 0, got {value}")
    for key, value in raw.get("resolution", {}).items():
        if key not in _RESOLUTION_KEYS:
            raise PasskitError(f"{path}: unknown key 'resolution.{key}' (expected backbuffer, internal)")
        if not (isinstance(value, list) and len(value) == 2 and all(isinstance(v, int) and not isinstance(v, bool) and v > 0 for v in value)):
            raise PasskitError(f"{path}: key 'resolution.{key}' must be [width, height] in positive integers, got {value!r}")


def flatten_settings(table: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """``{"csm": {"cascades": 4}}`` -> ``{"csm.cascades": 4}``; dotted keys pass through."""
    flat: dict[str, Any] = {}
    for key, value in table.items():
        full = f"{prefix}{key}"
        if isinstance(value, dict):
            flat.update(flatten_settings(value, full + "."))
        else:
            flat[full] = value
    return flat


def _merge(path: Path, raw: dict[str, Any], parent: Profile | None) -> Profile:
    caps = dict(parent.caps) if parent else {}
    caps.update(raw.get("caps", {}))
    missing = [c for c in CAPS if c not in caps]
    if missing:
        raise PasskitError(f"{path}: missing capabilities {', '.join('caps.' + m for m in missing)} (declare them or inherit a profile that does)")
    res = raw.get("resolution", {})
    if parent is None and "backbuffer" not in res:
        raise PasskitError(f"{path}: missing key 'resolution.backbuffer'")
    backbuffer = tuple(res["backbuffer"]) if "backbuffer" in res else parent.backbuffer
    internal = tuple(res["internal"]) if "internal" in res else (parent.internal if parent and "backbuffer" not in res else backbuffer)
    settings = dict(parent.settings) if parent else {}
    settings.update(flatten_settings(raw.get("settings", {})))
    for side in (*backbuffer, *internal):
        if side > caps["max_texture_size"]:
            raise PasskitError(f"{path}: resolution side {side} exceeds caps.max_texture_size = {caps['max_texture_size']}")
    return Profile(
        name=raw.get("name", path.stem),
        description=raw.get("description", parent.description if parent else ""),
        source=raw.get("source", parent.source if parent else ""),
        caps=caps,
        backbuffer=backbuffer,  # type: ignore[arg-type]
        internal=internal,  # type: ignore[arg-type]
        settings=settings,
        path=str(path),
        pipeline=raw.get("pipeline", parent.pipeline if parent else None),
        parent=parent,
    )
