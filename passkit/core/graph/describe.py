"""Human-readable views of a compiled graph: the ``passkit graph`` text and Graphviz dot."""

from __future__ import annotations

from passkit.core.graph.compile import CompiledGraph
from passkit.display import describe


def _res(graph: CompiledGraph, name: str) -> str:
    r = graph.resources[name]
    return f"{name} ({r.decl.format} {r.size[0]}x{r.size[1]})"


def to_text(graph: CompiledGraph) -> str:
    lines = [f"pipeline {graph.pipeline.name} under profile {graph.profile.name} ({graph.profile.caps['shading_language']})", "passes, in execution order:"]
    plan = graph.load_store()
    for i, node in enumerate(graph.passes):
        lines.append(f"  {i}. {node.name}")
        for label, names in (("creates", node.creates), ("writes", node.writes), ("reads", list(node.reads)), ("tests", node.depth_tests)):
            if names:
                lines.append(f"       {label:8} {', '.join(_res(graph, n) for n in names)}")
        traffic = plan.of(node.name)
        for (fb, (color, depth)), actions in zip(node.framebuffers.items(), traffic.framebuffers):
            lines.append(f"       framebuffer {fb}: {len(color)} colour attachment(s) [{', '.join(color)}]" + (f", depth {depth}" if depth else ""))
            lines.append(f"         load/store {', '.join(f'{a.resource} {a.load}/{a.store}' for a in actions.attachments)}")
        if traffic.bytes_loaded or traffic.bytes_stored:
            lines.append(f"       traffic  {_kib(traffic.bytes_loaded)} loaded, {_kib(traffic.bytes_stored)} stored (tile model)")
    if graph.culled:
        lines.append(f"culled (outputs unused): {', '.join(graph.culled)}")
    lines.append("resources:")
    for r in sorted(graph.resources.values(), key=lambda r: (r.slot, r.first)):
        alias = [n for n in graph.slots[r.slot] if n != r.name]
        kind = "depth texture" if r.sampled and "depth" in r.decl.format else ("depth renderbuffer" if "depth" in r.decl.format else "texture")
        lines.append(
            f"  {r.name:16} {r.decl.format:16} {r.size[0]:>5}x{r.size[1]:<5} {str(r.decl.size):12} {kind:18} "
            f"passes {r.first}-{r.last}  slot {r.slot}{'  aliases ' + ', '.join(alias) if alias else ''}  {r.bytes / 1024:.0f} KiB  view {describe(r.decl.view)}"
        )
    lines.append(f"total render-target memory: {graph.total_bytes} bytes ({graph.total_bytes / 1024:.0f} KiB) in {len(graph.slots)} objects")
    loaded = sum(t.bytes_loaded for t in plan.passes)
    lines.append(f"memory traffic per frame (tile model, docs/loadstore.md): {plan.bytes_per_frame} bytes ({_kib(loaded)} loaded, {_kib(plan.bytes_per_frame - loaded)} stored)")
    return "\n".join(lines)


def _kib(n: int) -> str:
    return f"{n / 1024:.0f} KiB"


def to_dot(graph: CompiledGraph) -> str:
    out = ["digraph passkit {", "  rankdir=LR;", '  node [fontname="Helvetica"];']
    for r in graph.resources.values():
        out.append(f'  "res:{r.name}" [shape=note, label="{r.name}\\n{r.decl.format} {r.size[0]}x{r.size[1]}"];')
    for node in graph.passes:
        out.append(f'  "pass:{node.name}" [shape=box, style=filled, fillcolor="#dde8f7"];')
        for res in [*node.creates, *node.writes]:
            out.append(f'  "pass:{node.name}" -> "res:{res}";')
        for res in [*node.reads, *node.depth_tests]:
            out.append(f'  "res:{res}" -> "pass:{node.name}";')
    out.append("}")
    return "\n".join(out) + "\n"
