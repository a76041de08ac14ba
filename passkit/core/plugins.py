"""Plugin discovery and the registries built from the hooks.

Discovery is pluggy's ``load_setuptools_entrypoints("passkit")``, called once
per entry point so a plugin that fails to import is named in the error.
Hooks are called implementation by implementation for the same reason: an
exception inside a plugin's hook becomes a one-line error naming it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import Any

import pluggy

from passkit import hookspecs
from passkit.core.loadstore import SETTINGS as LOADSTORE_SETTINGS
from passkit.core.profile import ProfileRegistry
from passkit.core.scene.default_light import SETTINGS as DEFAULT_LIGHT_SETTINGS
from passkit.errors import PasskitError
from passkit.modifiers import StageModifier
from passkit.passes import Pass, Pipeline, Setting

GROUP = "passkit"


class CoreSettings:
    """The settings passkit itself declares (scene extraction, graph execution), listed beside the passes' own."""

    name = "scene"
    description = "Scene extraction and graph execution (passkit core)."
    settings = (*DEFAULT_LIGHT_SETTINGS, *LOADSTORE_SETTINGS)


@dataclass
class Registry:
    """Everything the installed plugins provide, with the plugin that provided it."""

    passes: dict[str, type[Pass]] = field(default_factory=dict)
    pipelines: dict[str, Pipeline] = field(default_factory=dict)
    modifiers: dict[str, StageModifier] = field(default_factory=dict)
    profiles: ProfileRegistry = field(default_factory=ProfileRegistry)
    provider: dict[str, str] = field(default_factory=dict)  # "pass:forward.shade" -> plugin name
    plugins: dict[str, str] = field(default_factory=dict)  # plugin name -> distribution/module

    def declared_settings(self) -> dict[str, Setting]:
        """Every setting passkit's scene extraction, any pass or any modifier declares, by key."""
        out: dict[str, Setting] = {}
        owners = [CoreSettings, *self.passes.values(), *self.modifiers.values()]
        for owner in owners:
            for s in owner.settings:
                if s.key in out and out[s.key] != s:
                    raise PasskitError(f"setting '{s.key}' is declared twice with different definitions ({owner.name})")
                out[s.key] = s
        return out

    def pipeline(self, name: str) -> Pipeline:
        try:
            return self.pipelines[name]
        except KeyError:
            raise PasskitError(f"unknown pipeline '{name}' (installed: {', '.join(sorted(self.pipelines)) or 'none'})") from None


def plugin_manager() -> pluggy.PluginManager:
    pm = pluggy.PluginManager(GROUP)
    pm.add_hookspecs(hookspecs)
    return pm


def discover(pm: pluggy.PluginManager | None = None) -> tuple[pluggy.PluginManager, dict[str, str]]:
    """Load every ``passkit`` entry point; returns the manager and plugin name -> distribution."""
    pm = pm or plugin_manager()
    found: dict[str, str] = {}
    for ep in sorted(metadata.entry_points(group=GROUP), key=lambda e: e.name):
        if pm.has_plugin(ep.name):
            continue
        try:
            pm.load_setuptools_entrypoints(GROUP, name=ep.name)
        except Exception as err:
            raise PasskitError(f"plugin '{ep.name}' ({ep.value}) failed to load: {type(err).__name__}: {err}") from err
        dist = ep.dist.name if ep.dist else "?"
        found[ep.name] = f"{ep.value} ({dist})"
    return pm, found


def _call(pm: pluggy.PluginManager, hook: str) -> list[tuple[str, Any]]:
    """(plugin name, item) for every item every implementation of ``hook`` returns."""
    out = []
    for impl in getattr(pm.hook, hook).get_hookimpls():  # registration order
        try:
            result = impl.function()
        except Exception as err:
            raise PasskitError(f"plugin '{impl.plugin_name}' raised in hook {hook}: {type(err).__name__}: {err}") from err
        if result is None:
            continue
        if not isinstance(result, (list, tuple)):
            raise PasskitError(f"plugin '{impl.plugin_name}': hook {hook} must return a list, got {type(result).__name__}")
        out.extend((impl.plugin_name, item) for item in result)
    return out


def build_registry(pm: pluggy.PluginManager | None = None, plugins: dict[str, str] | None = None) -> Registry:
    """Discover plugins (unless ``pm`` is given) and collect what they provide."""
    if pm is None:
        pm, plugins = discover()
    reg = Registry(plugins=dict(plugins or {}))
    for plugin, cls in _call(pm, "passkit_passes"):
        if not (isinstance(cls, type) and issubclass(cls, Pass) and cls.name):
            raise PasskitError(f"plugin '{plugin}': passkit_passes returned {cls!r}, not a named Pass subclass")
        _claim(reg, "pass", cls.name, plugin)
        reg.passes[cls.name] = cls
    for plugin, pipe in _call(pm, "passkit_pipelines"):
        if not isinstance(pipe, Pipeline):
            raise PasskitError(f"plugin '{plugin}': passkit_pipelines returned {pipe!r}, not a Pipeline")
        _claim(reg, "pipeline", pipe.name, plugin)
        reg.pipelines[pipe.name] = pipe
    for plugin, path in _call(pm, "passkit_profiles"):
        path = Path(path)
        if not path.is_file():
            raise PasskitError(f"plugin '{plugin}': profile file not found: {path}")
        _claim(reg, "profile", path.stem, plugin)
        reg.profiles.add(path)
    for plugin, mod in _call(pm, "passkit_stage_modifiers"):
        if not (isinstance(mod, StageModifier) and mod.name):
            raise PasskitError(f"plugin '{plugin}': passkit_stage_modifiers returned {mod!r}, not a named StageModifier instance")
        _claim(reg, "modifier", mod.name, plugin)
        reg.modifiers[mod.name] = mod
    return reg


def _claim(reg: Registry, kind: str, name: str, plugin: str) -> None:
    key = f"{kind}:{name}"
    if key in reg.provider:
        raise PasskitError(f"{kind} '{name}' is registered by both plugin '{reg.provider[key]}' and plugin '{plugin}'")
    reg.provider[key] = plugin
