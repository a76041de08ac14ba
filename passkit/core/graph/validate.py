"""``passkit check``: every program of a compiled graph against the profile's shading language and limits."""

from __future__ import annotations

from passkit.core.graph.programs import has_variants, program_source, skinned_defines, variant_program_source
from passkit.core.graph.compile import CompiledGraph
from passkit.model import Scene
from passkit.core.shader.check import check_program, fragment_samplers, raise_for
from passkit.core.shader.variants import scene_variants


def validate_programs(graph: CompiledGraph, scene: Scene | None = None) -> tuple[int, int]:
    """Validate each program with glslangValidator; raises the first problem as a CapabilityError.

    Programs whose vertex shader is ``mesh`` are checked with their ``SKINNED``
    variant as well (reported as pass ``'<pass> (SKINNED)'``), and, given the
    ``scene`` to draw, with every variant its materials and meshes need
    (:func:`passkit.core.shader.variants.scene_variants`, reported as ``'<pass> (variant)'``):
    the same texture-unit rule as drawing, so what ``check`` accepts the device runs.
    Returns (declared programs, variants checked beyond them).
    """
    diagnostics = []
    count = variants = 0
    caps = graph.profile.caps
    for node in graph.passes:
        for name in node.programs:
            base = program_source(node, name)
            diagnostics.extend(check_program(base, graph.profile, node.name))
            count += 1
            if not has_variants(node, name):
                continue
            needed = [skinned_defines(caps)]  # its SKINNED variant always
            if scene is not None:
                units = int(caps["max_texture_units"]) - fragment_samplers(base, graph.profile)
                needed += [d for d in scene_variants(scene, units, caps) if d != needed[0]]
            for defines in needed:
                label = "SKINNED" if defines == needed[0] else "variant " + ", ".join(f"{k}" if v == 1 else f"{k}={v}" for k, v in sorted(defines.items()))
                diagnostics.extend(check_program(variant_program_source(node, name, defines), graph.profile, f"{node.name} ({label})"))
                variants += 1
    raise_for(diagnostics)
    return count, variants
