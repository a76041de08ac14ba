"""Plugin discovery and the registries built from the hooks.

Discovery loads the ``passkit`` entry points one at a time, so a plugin that
fails to import is named in the error. Before a plugin is registered its
declared plugin API version (the ``PASSKIT_API`` attribute of the object its
entry point names, normally its module) is checked against
:data:`passkit.API_VERSION`; after all are registered, pluggy's
``check_pending()`` refuses a hook implementation no hook specification
matches (a misspelt hook), naming the closest real hook. Hooks are called
implementation by implementation: an exception inside a plugin's hook becomes
a one-line error naming it. Pipelines that extend another pipeline are
resolved to their full pass lists once every plugin's pipelines are collected
(:func:`resolve_pipelines`). docs/plugins.md describes the rules.
"""

from __future__ import annotations

import difflib
import re
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import Any

import pluggy

from passkit import hookspecs
from passkit.hookspecs import API_VERSION
from passkit.core.graph.loadstore import SETTINGS as LOADSTORE_SETTINGS
from passkit.core.config.profile import ProfileRegistry
from passkit.core.scene.default_light import SETTINGS as DEFAULT_LIGHT_SETTINGS
from passkit.core.scene.gprims import SETTINGS as TESSELLATION_SETTINGS
from passkit.core.scene.sides import SETTINGS as SIDES_SETTINGS
from passkit.core.scene.culling import SETTINGS as CULLING_SETTINGS
from passkit.errors import PasskitError
from passkit.modifiers import StageModifier
from passkit.passes import Pass, Pipeline, Setting

GROUP = "passkit"
API_ATTRIBUTE = "PASSKIT_API"  # the plugin API version a plugin declares, "MAJOR.MINOR"


class CoreSettings:
    """The settings passkit itself declares (scene extraction, graph execution), listed beside the passes' own."""

    name = "scene"
    description = "Scene extraction and graph execution (passkit core)."
    settings = (*DEFAULT_LIGHT_SETTINGS, *SIDES_SETTINGS, *CULLING_SETTINGS, *TESSELLATION_SETTINGS, *LOADSTORE_SETTINGS)


@dataclass
class Registry:
    """Everything the installed plugins provide, with the plugin that provided it."""

    passes: dict[str, type[Pass]] = field(default_factory=dict)
    pipelines: dict[str, Pipeline] = field(default_factory=dict)
    modifiers: dict[str, StageModifier] = field(default_factory=dict)
    profiles: ProfileRegistry = field(default_factory=ProfileRegistry)
    provider: dict[str, str] = field(default_factory=dict)  # "pass:forward.shade" -> plugin name
    plugins: dict[str, str] = field(default_factory=dict)  # plugin name -> distribution/module
    #: passes whose plugin declares plugin API 1.2 or later: ``setup`` returns the pass's data, ``execute(ctx, data)``
    typed: set[str] = field(default_factory=set)
    extends: dict[str, str] = field(default_factory=dict)  # extending pipeline -> the pipeline it extends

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
        """The resolved pipeline ``name`` (one stored unresolved after the build, as tests do, is resolved here)."""
        try:
            pipe = self.pipelines[name]
        except KeyError:
            raise PasskitError(f"unknown pipeline '{name}' (installed: {', '.join(sorted(self.pipelines)) or 'none'})") from None
        if pipe.extends is not None:
            resolve_pipelines(self)
            pipe = self.pipelines[name]
        return pipe


def plugin_manager() -> pluggy.PluginManager:
    pm = pluggy.PluginManager(GROUP)
    pm.add_hookspecs(hookspecs)
    return pm


def discover(pm: pluggy.PluginManager | None = None) -> tuple[pluggy.PluginManager, dict[str, str]]:
    """Load every ``passkit`` entry point; returns the manager and plugin name -> distribution.

    Each plugin's API version is checked before it is registered, and every
    hook implementation against the hook specifications once all are.
    """
    pm = pm or plugin_manager()
    found: dict[str, str] = {}
    origin: dict[str, str] = {}  # for the messages
    for ep in sorted(metadata.entry_points(group=GROUP), key=lambda e: e.name):
        if pm.has_plugin(ep.name):
            continue
        dist = ep.dist.name if ep.dist else "?"
        origin[ep.name] = f"{ep.value}, distribution {dist}"
        try:
            plugin = ep.load()
        except Exception as err:
            raise PasskitError(f"plugin '{ep.name}' ({ep.value}) failed to load: {type(err).__name__}: {_one_line(err)}") from err
        check_api_version(plugin, ep.name, origin[ep.name])
        try:
            pm.register(plugin, name=ep.name)
        except pluggy.PluginValidationError as err:  # a hook implementation whose arguments its spec lacks, ...
            raise PasskitError(f"plugin '{ep.name}' ({origin[ep.name]}): {_one_line(err)}") from None
        found[ep.name] = f"{ep.value} ({dist})"
    check_hooks(pm, origin)
    return pm, found


def _one_line(err: Exception) -> str:
    """An exception's message on one line (pluggy's validation messages span several)."""
    return "; ".join(line.strip() for line in str(err).splitlines() if line.strip())


def parse_api_version(text: object) -> tuple[int, int]:
    """``"MAJOR.MINOR"`` -> (major, minor); ValueError for anything else."""
    match = re.fullmatch(r"(\d+)\.(\d+)", text, re.ASCII) if isinstance(text, str) else None
    if match is None:
        raise ValueError(f"expected a 'MAJOR.MINOR' string such as {API_VERSION!r}, got {text!r}")
    return int(match[1]), int(match[2])


def api_compatible(declared: str, provided: str = API_VERSION) -> bool:
    """A plugin written for API ``declared`` runs on ``provided``: same major, declared minor <= provided minor."""
    (major, minor), (have_major, have_minor) = parse_api_version(declared), parse_api_version(provided)
    return major == have_major and minor <= have_minor


def check_api_version(plugin: object, name: str, where: str | None = None) -> None:
    """Refuse ``plugin`` if its ``PASSKIT_API`` is malformed or incompatible; undeclared is accepted.

    ``where``: the entry point's module and distribution, for the message.
    """
    declared = getattr(plugin, API_ATTRIBUTE, None)
    if declared is None:
        return
    plugin_text = f"plugin '{name}'" + (f" ({where})" if where else "")
    try:
        ok = api_compatible(declared)
    except ValueError as err:
        raise PasskitError(f"{plugin_text}: {API_ATTRIBUTE}: {err}") from None
    if not ok:
        major, minor = parse_api_version(API_VERSION)
        accepted = f"{major}.0" if minor == 0 else f"{major}.0 to {API_VERSION}"
        raise PasskitError(
            f"{plugin_text} is written for passkit plugin API {declared}; this passkit provides "
            f"API {API_VERSION} and loads plugins written for {accepted} (or declaring none)"
        )


#: the first plugin API whose passes return their data from ``setup`` and receive it in ``execute``
TYPED_DATA_SINCE = (1, 2)


def passes_data(plugin: object) -> bool:
    """Whether ``plugin`` (already checked) declares an API of at least :data:`TYPED_DATA_SINCE`: its passes'
    ``execute`` receives what their ``setup`` returned; undeclared and older plugins' receives the scene."""
    declared = getattr(plugin, API_ATTRIBUTE, None)
    return declared is not None and parse_api_version(declared) >= TYPED_DATA_SINCE


def check_plugins(pm: pluggy.PluginManager, where: dict[str, str] | None = None) -> None:
    """Both checks for plugins already registered on ``pm`` (in-process plugins, tests)."""
    for name, plugin in pm.list_name_plugin():
        check_api_version(plugin, name, (where or {}).get(name))
    check_hooks(pm, where)


def check_hooks(pm: pluggy.PluginManager, where: dict[str, str] | None = None) -> None:
    """pluggy's ``check_pending()``, its error named: the plugin, its unknown hooks, the closest real hook.

    ``where``: plugin name -> its entry point's module and distribution, for the message.
    """
    try:
        pm.check_pending()
    except pluggy.PluginValidationError as err:
        name = pm.get_name(err.plugin) or repr(err.plugin)
        known = sorted(n for n, caller in vars(pm.hook).items() if not n.startswith("_") and caller.has_spec())
        unknown = sorted(
            caller.name
            for caller in pm.get_hookcallers(err.plugin) or []
            if not caller.has_spec() and any(not impl.optionalhook for impl in caller.get_hookimpls() if impl.plugin is err.plugin)
        )
        origin = f" ({where[name]})" if where and name in where else ""
        closest = {hook: difflib.get_close_matches(hook, known, n=1) for hook in unknown}
        hooks = ", ".join(f"'{hook}'" + (f" (did you mean '{close[0]}'?)" if close else "") for hook, close in closest.items())
        listing = "" if all(closest.values()) else f"; the passkit hooks are {', '.join(known)}"
        plural = "s" if len(unknown) > 1 else ""
        raise PasskitError(f"plugin '{name}'{origin} implements unknown hook{plural} {hooks}{listing}") from None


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
    else:
        check_plugins(pm, plugins)
    reg = Registry(plugins=dict(plugins or {}))
    for plugin, cls in _call(pm, "passkit_passes"):
        if not (isinstance(cls, type) and issubclass(cls, Pass) and cls.name):
            raise PasskitError(f"plugin '{plugin}': passkit_passes returned {cls!r}, not a named Pass subclass")
        _claim(reg, "pass", cls.name, plugin)
        reg.passes[cls.name] = cls
        if passes_data(pm.get_plugin(plugin)):
            reg.typed.add(cls.name)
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
    resolve_pipelines(reg)
    return reg


def resolve_pipelines(reg: Registry) -> None:
    """Replace every extending pipeline of ``reg`` by its full pass list (:class:`Pipeline` states the rule).

    Extensions resolve base first, whatever order the plugins registered them in;
    ``reg.extends`` records each one's base. An unknown base, an unknown anchor
    pass, a cycle or a pass listed twice is a :class:`PasskitError` naming the
    pipeline, its plugin and the missing name.
    """
    declared = dict(reg.pipelines)
    resolving: list[str] = []  # the chain being resolved, for the cycle message

    def named(name: str, kind: str = "pipeline ") -> str:
        plugin = reg.provider.get(f"pipeline:{name}")  # none for one stored after the build
        return f"{kind}'{name}'" + (f" (plugin '{plugin}')" if plugin else "")

    def resolve(name: str) -> Pipeline:
        pipe = reg.pipelines[name]
        if pipe.extends is None:
            return pipe
        if name in resolving:
            cycle = resolving[resolving.index(name):]
            others = [named(n, kind="") for n in cycle[1:]]
            through = " through a cycle: " + " -> ".join([f"'{name}'", *others, f"'{name}'"]) if others else ""
            raise PasskitError(f"{named(name)} extends itself{through}")
        if pipe.extends not in declared:
            close = difflib.get_close_matches(pipe.extends, list(declared), n=1)
            hint = f"did you mean '{close[0]}'?" if close else f"installed: {', '.join(sorted(declared))}"
            raise PasskitError(f"{named(name)} extends pipeline '{pipe.extends}', which no installed plugin registers ({hint})")
        resolving.append(name)
        base = resolve(pipe.extends)
        resolving.pop()
        reg.pipelines[name] = extend(pipe, base, named(name))
        reg.extends[name] = pipe.extends
        return reg.pipelines[name]

    for name in declared:
        resolve(name)


def extend(pipe: Pipeline, base: Pipeline, who: str | None = None) -> Pipeline:
    """``pipe``'s edits applied to the resolved ``base``: a list-form :class:`Pipeline`.

    ``who`` names ``pipe`` in errors (default: ``pipeline 'NAME'``).
    """
    who = who or f"pipeline '{pipe.name}'"
    anchors = [("inserts before", pipe.before), ("inserts after", pipe.after), ("replaces", pipe.replace), ("removes", dict.fromkeys(pipe.remove))]
    for verb, edits in anchors:
        for anchor in edits:
            if anchor not in base.passes:
                close = difflib.get_close_matches(anchor, base.passes, n=1)
                hint = f" (did you mean '{close[0]}'?)" if close else f" (it lists {', '.join(base.passes)})"
                raise PasskitError(f"{who} {verb} pass '{anchor}', which its base pipeline '{base.name}' does not list{hint}")
    out: list[str] = []
    for name in base.passes:
        out += pipe.before.get(name, ())
        if name not in pipe.remove:
            out += pipe.replace.get(name, (name,))
        out += pipe.after.get(name, ())
    out += pipe.passes
    seen: set[str] = set()
    for name in out:
        if name in seen:
            raise PasskitError(f"{who} lists pass '{name}' twice once it extends pipeline '{base.name}'")
        seen.add(name)
    return Pipeline(pipe.name, tuple(out), pipe.description or base.description, {**base.settings, **pipe.settings})


def _claim(reg: Registry, kind: str, name: str, plugin: str) -> None:
    key = f"{kind}:{name}"
    if key in reg.provider:
        raise PasskitError(f"{kind} '{name}' is registered by both plugin '{reg.provider[key]}' and plugin '{plugin}'")
    reg.provider[key] = plugin
