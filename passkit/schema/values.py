"""Reading passkit schema properties: the one place passkit reads a ``passkit:`` property of a prim.

:func:`value` returns the authored value when its type is one the schema
reads (:func:`accepts`), else the schema's fallback from OpenUSD's registry
(None where the schema declares none). It reads the same whether the API
schema is applied or the attribute is a raw one of a stage authored before
the schemas existed, so both render identically. An authored value of a
type passkit does not read warns once (through ``warn``) naming the prim and
reads as the fallback.
"""

from __future__ import annotations

import logging

from pxr import Sdf, Usd

from passkit.schema import SchemaProperty, fallback, properties

__all__ = ["readable", "targets", "value"]

log = logging.getLogger("passkit")

#: Value types read the same way as each other (any precision of one kind).
_KINDS = (
    frozenset({"float", "double", "half", "int"}),
    frozenset({"string", "token"}),
    frozenset({"string[]", "token[]"}),
    frozenset({"float3[]", "double3[]", "half3[]"}),
)
_warned: set = set()


def warn_once(key, msg, *args) -> None:
    """The default ``warn``: one ``passkit`` warning per key for this process."""
    if key not in _warned:
        _warned.add(key)
        log.warning(msg, *args)


def accepts(prop: SchemaProperty, type_name: str) -> bool:
    """Whether passkit reads a value authored as Sdf type ``type_name`` (roles ignored: ``color3f[]`` is ``float3[]``)."""
    authored = Sdf.ValueTypeNames.Find(type_name)
    if not authored or prop.is_relationship:
        return False
    if type_name in prop.also_accepts:
        return True
    same_kind = next((kind for kind in _KINDS if prop.type_name in kind), frozenset({prop.type_name}))
    return authored.type in {Sdf.ValueTypeNames.Find(n).type for n in same_kind}


def authored_type(attr: Usd.Attribute) -> str:
    """The type name the strongest opinion authors (with the API applied, ``GetTypeName`` is the schema's)."""
    stack = attr.GetPropertyStack(Usd.TimeCode.Default())
    return str(stack[0].typeName) if stack else str(attr.GetTypeName())


def readable(prim: Usd.Prim, name: str, warn=warn_once) -> Usd.Attribute | None:
    """``prim``'s attribute ``name`` when it has an authored value of a type passkit reads, else None."""
    attr = prim.GetAttribute(name)
    if not (attr and attr.HasAuthoredValue()):
        return None
    prop = properties()[name]
    type_name = authored_type(attr)
    if accepts(prop, type_name):
        return attr
    warn(("schema-type", str(prim.GetPath()), name), "%s: %s is authored as %s, not %s (%s); read as its fallback",
         prim.GetPath(), name, type_name, prop.type_name, prop.api)
    return None


def value(prim: Usd.Prim, name: str, time=Usd.TimeCode.Default(), warn=warn_once):
    """The value of ``passkit:`` attribute ``name`` on ``prim`` at ``time``, read through its schema (see the module doc)."""
    attr = readable(prim, name, warn)
    if attr is not None:
        v = attr.Get(time)
        if v is not None:
            return v
    return fallback(name)


def targets(prim: Usd.Prim, name: str) -> list[Sdf.Path]:
    """The forwarded targets of relationship ``name`` (``passkit:shadowProxy``); empty when unauthored."""
    rel = prim.GetRelationship(name)
    return list(rel.GetForwardedTargets()) if rel else []
