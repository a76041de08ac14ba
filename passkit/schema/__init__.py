"""passkit's scene vocabulary as codeless applied API schemas (``docs/attributes.md`` section 1).

One definition, ``schema.usda`` beside this file (usdGenSchema's input form),
declares six single-apply API schemas: ``PasskitLightAPI``,
``PasskitShadowCasterAPI``, ``PasskitTerrainAPI``, ``PasskitFootIKAPI``,
``PasskitSHAPI`` and ``PasskitRenderSettingsAPI``. OpenUSD's usdGenSchema turns
it into the USD plugin in ``resources/`` (``generatedSchema.usda`` and
``plugInfo.json``; ``python -m passkit.schema.generate``), which
:func:`register_schemas` registers when ``passkit`` is imported, so
``prim.ApplyAPI("PasskitLightAPI")`` works and the attributes get their
fallbacks and documentation from OpenUSD's schema registry. Other USD tools
load the same plugin with ``PXR_PLUGINPATH_NAME`` set to :data:`PLUGIN_DIR`
(``passkit schema path``).

:func:`schemas` is the parsed definition (documentation, restrictions and the
checking metadata of ``schema.usda``); fallbacks come from the registry
(:func:`fallback`). Reading goes through :mod:`passkit.schema.values`, checking
through :mod:`passkit.schema.check`, authoring through :func:`apply_api`.
"""

from __future__ import annotations

import functools
import logging
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from pxr import Plug, Sdf, Usd

from passkit.errors import PasskitError

log = logging.getLogger("passkit")

HERE = Path(__file__).resolve().parent
#: The schema definition: the one source of truth.
SOURCE = HERE / "schema.usda"
#: The USD plugin (``plugInfo.json`` + ``generatedSchema.usda``) generated from :data:`SOURCE`.
PLUGIN_DIR = HERE / "resources"
#: The plugin's name in ``Plug.Registry`` (``libraryName`` of :data:`SOURCE`).
PLUGIN_NAME = "passkit"
RELATIONSHIP = "rel"


class SchemaRegistrationError(PasskitError):
    """OpenUSD's schema registry was built before passkit's schemas were registered."""


@dataclass(frozen=True)
class SchemaProperty:
    """One attribute or relationship of a passkit API schema, as ``schema.usda`` declares it.

    ``type_name``: the Sdf value type (``"float"``, ``"token[]"``) or ``"rel"``.
    ``default``: the fallback authored in the source (None: none; the registry's
    fallback is :func:`fallback`). ``minimum`` / ``maximum``: the documented
    range (inclusive unless ``minimum_exclusive``), None where unbounded.
    ``also_accepts``: value types read besides ``type_name``. ``without_fallback``:
    what passkit does when a property without fallback is not authored.
    """

    api: str
    name: str
    type_name: str
    uniform: bool
    default: object
    doc: str
    minimum: float | None = None
    maximum: float | None = None
    minimum_exclusive: bool = False
    also_accepts: tuple[str, ...] = ()
    without_fallback: str = ""

    @property
    def is_relationship(self) -> bool:
        return self.type_name == RELATIONSHIP

    def valid_range(self) -> str:
        """The documented range as text (``"> 0"``, ``"0 to 64"``), ``""`` when unbounded."""
        lo, hi = self.minimum, self.maximum
        if lo is not None and hi is not None:
            return f"{lo:g} to {hi:g}"
        if lo is not None:
            return f"{'>' if self.minimum_exclusive else '>='} {lo:g}"
        return f"<= {hi:g}" if hi is not None else ""

    def in_range(self, value: float) -> bool:
        lo, hi = self.minimum, self.maximum
        if value != value:  # NaN
            return lo is None and hi is None
        if lo is not None and (value < lo or (self.minimum_exclusive and value == lo)):
            return False
        return hi is None or value <= hi


@dataclass(frozen=True)
class Schema:
    """One passkit API schema: ``applies_to`` are the prim types of ``apiSchemaCanOnlyApplyTo`` (empty: any prim)."""

    name: str
    doc: str
    applies_to: tuple[str, ...]
    properties: tuple[SchemaProperty, ...]
    example: str

    def property_named(self, name: str) -> SchemaProperty:
        for prop in self.properties:
            if prop.name == name:
                return prop
        raise PasskitError(f"{self.name} has no property {name} (it has {', '.join(p.name for p in self.properties)})")


def _property(api: str, spec: Sdf.PropertySpec) -> SchemaProperty:
    data = dict(spec.customData)
    if isinstance(spec, Sdf.RelationshipSpec):
        type_name, default = RELATIONSHIP, None
    else:
        type_name = str(spec.typeName)
        default = spec.default if spec.HasDefaultValue() else None
    return SchemaProperty(
        api=api, name=spec.name, type_name=type_name, uniform=spec.variability == Sdf.VariabilityUniform,
        default=default, doc=" ".join(spec.documentation.split()),
        minimum=data.get("passkitMinimum"), maximum=data.get("passkitMaximum"),
        minimum_exclusive=bool(data.get("passkitMinimumExclusive", False)),
        also_accepts=tuple(data.get("passkitAlsoAccepts", ())), without_fallback=data.get("passkitDefault", ""),
    )


@functools.cache
def schemas() -> tuple[Schema, ...]:
    """Every passkit API schema of :data:`SOURCE`, in its order."""
    layer = Sdf.Layer.OpenAsAnonymous(str(SOURCE))
    out = []
    for spec in layer.rootPrims:
        if spec.name == "GLOBAL":
            continue
        data = dict(spec.customData)
        props = tuple(_property(spec.name, p) for p in spec.properties)
        out.append(Schema(spec.name, " ".join(spec.documentation.split()), tuple(data.get("apiSchemaCanOnlyApplyTo", ())), props,
                          data.get("passkitExample", "").strip("\n")))
    return tuple(out)


@functools.cache
def properties() -> dict[str, SchemaProperty]:
    """Every passkit schema property by name (``passkit:range`` -> its :class:`SchemaProperty`)."""
    return {p.name: p for s in schemas() for p in s.properties}


def schema(name: str) -> Schema:
    """The passkit API schema called ``name``; a :class:`PasskitError` listing them otherwise."""
    for s in schemas():
        if s.name == name:
            return s
    raise PasskitError(f"no passkit API schema {name!r} (there are {', '.join(s.name for s in schemas())})")


@functools.cache
def fallback(name: str):
    """The fallback OpenUSD's schema registry gives attribute ``name`` (None where the schema declares none)."""
    prop = properties()[name]
    definition = Usd.SchemaRegistry().FindAppliedAPIPrimDefinition(prop.api)
    return None if definition is None else definition.GetAttributeFallbackValue(name)


def register_schemas() -> None:
    """Register :data:`PLUGIN_DIR` with OpenUSD (once; ``passkit`` does this on import).

    Raises :class:`SchemaRegistrationError` when the schema registry was already
    built without passkit's schemas (a stage was opened before ``import passkit``).
    """
    plug = Plug.Registry()
    plugin = plug.GetPluginWithName(PLUGIN_NAME)
    if plugin is None:
        plug.RegisterPlugins(str(PLUGIN_DIR))
    elif Path(plugin.path).resolve() != PLUGIN_DIR:
        log.warning("the USD plugin %r at %s is registered (PXR_PLUGINPATH_NAME?), not this passkit's %s",
                    PLUGIN_NAME, plugin.path, PLUGIN_DIR)
    generated = PLUGIN_DIR / "generatedSchema.usda"  # what the plugin declares (the source may be ahead of it while editing)
    layer = Sdf.Layer.OpenAsAnonymous(str(generated)) if generated.exists() else None
    names = [spec.name for spec in layer.rootPrims] if layer else []
    registry = Usd.SchemaRegistry()
    missing = [name for name in names if registry.FindAppliedAPIPrimDefinition(name) is None]
    if missing:
        raise SchemaRegistrationError(
            f"OpenUSD's schema registry was built before passkit registered its schemas ({', '.join(missing)} unknown): "
            f"import passkit before opening any stage, or set PXR_PLUGINPATH_NAME={PLUGIN_DIR}"
        )


def apply_api(prim: Usd.Prim, api: str, values: Mapping[str, object] | None = None) -> Usd.Prim:
    """Apply passkit API schema ``api`` to ``prim`` and author ``values`` (property name -> value) on the edit target.

    Values take the schema's types (``passkit:range`` a float, a relationship a
    list of target paths). A prim the schema does not apply to, or a property
    it does not declare, is a :class:`PasskitError` naming the prim. Returns ``prim``.
    """
    declared = schema(api)
    allowed = prim.CanApplyAPI(api)
    if not allowed:
        raise PasskitError(f"{prim.GetPath()}: {allowed.whyNot}")
    props = [declared.property_named(name) for name in (values or {})]
    prim.ApplyAPI(api)
    for prop in props:
        value = values[prop.name]
        if prop.is_relationship:
            prim.GetRelationship(prop.name).SetTargets([Sdf.Path(str(p)) for p in value])
        else:
            prim.GetAttribute(prop.name).Set(value)
    return prim
