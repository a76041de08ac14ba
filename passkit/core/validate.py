"""``passkit check``: every program of a compiled graph against the profile's shading language and limits."""

from __future__ import annotations

from passkit.core.frame import has_variants, program_source, skinned_defines, variant_program_source
from passkit.core.graph import CompiledGraph
from passkit.core.shadercheck import check_program, raise_for


def validate_programs(graph: CompiledGraph) -> int:
    """Validate each program with glslangValidator; raises the first problem as a CapabilityError.

    Programs whose vertex shader is ``mesh`` are checked with their ``SKINNED``
    variant as well (reported as pass ``'<pass> (SKINNED)'``). Returns the
    number of declared programs checked.
    """
    diagnostics = []
    count = 0
    for node in graph.passes:
        for name in node.programs:
            diagnostics.extend(check_program(program_source(node, name), graph.profile, node.name))
            if has_variants(node, name):  # its SKINNED variant too (not counted as a program)
                skinned = variant_program_source(node, name, skinned_defines(graph.profile.caps))
                diagnostics.extend(check_program(skinned, graph.profile, f"{node.name} (SKINNED)"))
            count += 1
    raise_for(diagnostics)
    return count
