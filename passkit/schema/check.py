"""``passkit check`` for the passkit schema properties of a stage (``docs/attributes.md`` 1.3).

:func:`check_stage` returns one :class:`~passkit.core.scene.usdcheck.Finding` per problem, naming the prim (``site``: the property path, or
the prim path for a misapplied API schema):

* a schema property authored without its API schema applied;
* authored with a type passkit does not read (read as the fallback), or as an
  attribute where the schema declares a relationship (or the other way round);
* a value (default or any time sample) outside its documented range;
* an API schema applied to a prim it does not apply to (``PasskitLightAPI`` on a Mesh).

Problems of one property are one finding. Free-form settings on a
RenderSettings prim (``passkit:<ns>:<name>``) are not schema properties and
are not checked. :func:`merged` drops OpenUSD's own type-mismatch finding for a
property passkit reports, and :class:`AlreadyReported` keeps the extraction that ``passkit
check`` runs afterwards from saying a reported problem a second time.
"""

from __future__ import annotations

import logging

from pxr import Sdf, Usd, UsdRender

from passkit.core.scene.usdcheck import Finding
from passkit.schema import SchemaProperty, fallback, properties, schemas
from passkit.schema.reference import fallback_text
from passkit.schema.values import accepts, authored_type

VALIDATOR = "passkit:schema"
#: OpenUSD's finding for an applied schema's attribute of another type, which a passkit finding says with what passkit reads.
USD_TYPE_MISMATCH = "usdValidation:AttributeTypeMismatch"
RENDER_SETTINGS_API = "PasskitRenderSettingsAPI"


def check_stage(stage: Usd.Stage) -> list[Finding]:
    """Every problem with passkit schema properties and API schemas on ``stage``, in traversal order."""
    found: list[Finding] = []
    declared = properties()
    for prim in stage.Traverse():
        applied = [s.name for s in schemas() if prim.HasAPI(s.name)]
        for api in applied:
            allowed = prim.CanApplyAPI(api)
            if not allowed:
                found.append(Finding(VALIDATOR, str(prim.GetPath()), f"{api} is applied to a {prim.GetTypeName() or 'typeless prim'}, "
                                     f"which it does not apply to ({allowed.whyNot.rstrip('.')}); passkit does not read it there"))
        settings = prim.IsA(UsdRender.Settings)
        for prop in prim.GetAuthoredProperties():
            spec = declared.get(prop.GetName())
            if spec is None or (settings and spec.api != RENDER_SETTINGS_API):
                continue  # not a schema property, or a free-form setting of the render settings
            problems = _problems(prop, spec)
            if spec.api not in applied:
                problems.append(f"authored without {spec.api} applied (passkit.schema.apply_api, or prim.ApplyAPI(\"{spec.api}\"))")
            if problems:
                found.append(Finding(VALIDATOR, str(prop.GetPath()), "; ".join(problems)))
    return found


def _problems(prop: Usd.Property, spec: SchemaProperty) -> list[str]:
    if spec.is_relationship != isinstance(prop, Usd.Relationship):
        declared = "a relationship" if spec.is_relationship else f"a {spec.type_name} attribute"
        return [f"authored as {'a relationship' if isinstance(prop, Usd.Relationship) else 'an attribute'}; {spec.api} declares {declared}, so passkit ignores it"]
    if spec.is_relationship:
        return []
    type_name = authored_type(prop)
    if not accepts(spec, type_name):
        return [f"authored as {type_name}; {spec.api} declares {spec.type_name}, so passkit reads its fallback ({fallback_text(spec, fallback(spec.name))})"]
    if spec.minimum is None and spec.maximum is None:
        return []
    times = [Usd.TimeCode.Default()] + [Usd.TimeCode(t) for t in prop.GetTimeSamples()]
    for time in times:
        value = prop.Get(time)
        for v in (value if hasattr(value, "__len__") else [value]):  # an also-read array: each element
            if v is not None and not spec.in_range(float(v)):
                when = "" if time.IsDefault() else f" at time {time.GetValue():g}"
                return [f"{float(v):g}{when} is outside its documented range ({spec.valid_range()})"]
    return []


def merged(usd_findings: list[Finding], schema_findings: list[Finding]) -> list[Finding]:
    """OpenUSD's findings, less the type mismatches a passkit finding names too, then passkit's."""
    sites = {f.site for f in schema_findings}

    def restated(f: Finding) -> bool:
        return f.validator == USD_TYPE_MISMATCH and f.site.split(" in ")[0] in sites  # "PATH in LAYER": a layer's spec

    return [f for f in usd_findings if not restated(f)] + schema_findings


class AlreadyReported(logging.Filter):
    """Drops ``passkit`` warnings about a property a finding names (``PRIM: PROPERTY ...``): each problem is said once."""

    def __init__(self, findings: list[Finding]):
        super().__init__()
        paths = [Sdf.Path(f.site) for f in findings if f.validator == VALIDATOR]
        self.prefixes = tuple(f"{p.GetPrimPath()}: {p.name} " for p in paths if p.IsPropertyPath())

    def filter(self, record: logging.LogRecord) -> bool:
        return not record.getMessage().startswith(self.prefixes)
