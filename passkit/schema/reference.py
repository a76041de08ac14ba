"""The passkit API schemas as text: the Markdown reference of ``docs/attributes.md`` and ``passkit schema show``.

Both are made from :func:`passkit.schema.schemas` (``schema.usda``); ``show``
takes types and fallbacks from OpenUSD's schema registry, which the drift test
holds equal to the source.
"""

from __future__ import annotations

from pxr import Usd

from passkit.schema import SchemaProperty, fallback, schemas

#: The lines around the generated block of ``docs/attributes.md``.
BEGIN = "<!-- BEGIN passkit schema reference: generated from passkit/schema/schema.usda by `python -m passkit.schema.generate` -->"
END = "<!-- END passkit schema reference -->"


def value_text(value) -> str:
    """A fallback as the reference writes it: ``true``, ``1``, ``"srgb"``."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return f"{value:g}"
    return repr(value) if isinstance(value, str) else str(value)


def type_text(prop: SchemaProperty) -> str:
    return prop.type_name if prop.is_relationship else ("uniform " if prop.uniform else "") + prop.type_name


def fallback_text(prop: SchemaProperty, value) -> str:
    if value is not None:
        return value_text(value)
    return "none" + (f": {prop.without_fallback}" if prop.without_fallback else "")


def applies_text(applies_to: tuple[str, ...]) -> str:
    return ", ".join(applies_to) + " (and their subtypes)" if applies_to else "any prim"


def markdown() -> str:
    """The generated block: per schema its prims, documentation, property table and a Python example."""
    out = [BEGIN, ""]
    for s in schemas():
        out += [f"#### `{s.name}`", "", f"Applies to: {applies_text(tuple(f'`{t}`' for t in s.applies_to))}. {s.doc}", ""]
        out += ["| property | type | fallback | valid | meaning |", "|---|---|---|---|---|"]
        for p in s.properties:
            default = fallback_text(p, p.default)
            accepts = f" (also read: {', '.join(f'`{t}`' for t in p.also_accepts)})" if p.also_accepts else ""
            out.append(f"| `{p.name}` | `{type_text(p)}`{accepts} | {default} | {p.valid_range() or '-'} | {p.doc} |")
        out += ["", "```python", s.example, "```", ""]
    out.append(END)
    return "\n".join(out) + "\n"


def text(names: list[str] | None = None) -> str:
    """``passkit schema show``: each schema (or those named), its properties with type, fallback, range and documentation."""
    from passkit.schema import schema

    chosen = [schema(n) for n in names] if names else list(schemas())
    registry = Usd.SchemaRegistry()
    lines = []
    for s in chosen:
        definition = registry.FindAppliedAPIPrimDefinition(s.name)
        lines += [f"{s.name} (applies to {applies_text(s.applies_to)})", f"    {s.doc}"]
        for p in s.properties:
            kind = "rel" if p.is_relationship else ("uniform " if p.uniform else "") + str(definition.GetAttributeDefinition(p.name).GetTypeName())
            facts = [kind, f"fallback {fallback_text(p, None if p.is_relationship else fallback(p.name))}"]
            if p.valid_range():
                facts.append(f"valid {p.valid_range()}")
            if p.also_accepts:
                facts.append(f"also read as {', '.join(p.also_accepts)}")
            lines += [f"  {p.name}: {'; '.join(facts)}", f"      {p.doc}"]
        lines.append("")
    return "\n".join(lines).rstrip("\n") + "\n"
