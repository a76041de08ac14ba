"""The programs a compiled pass declared, as shader sources: its search path and its mesh variants.

A pass's own ``shaders/`` folder comes first, then the core GLSL
(:data:`passkit.core.shader.dialect.CORE_SHADER_DIR`). Programs whose vertex
shader is the shared ``mesh`` path are compiled in variants (``SKINNED``,
``INSTANCED``, ``MAT_*``); the device compiles them, ``passkit check``
validates them, both from these sources.
"""

from __future__ import annotations

from pathlib import Path

from passkit.core.graph.compile import PassNode
from passkit.core.shader.dialect import CORE_SHADER_DIR, load_program
from passkit.core.shader.variants import palette_joints


def shader_search_path(node: PassNode) -> list[Path]:
    own = [Path(node.instance.shader_dir)] if node.instance.shader_dir else []
    return [*own, CORE_SHADER_DIR]


def program_source(node: PassNode, name: str):
    decl = node.programs[name]
    return load_program(decl.vertex, decl.fragment, shader_search_path(node), decl.defines)


def has_variants(node: PassNode, name: str) -> bool:
    """Programs whose vertex shader is the shared ``mesh`` path are compiled in variants (skinning, instancing, materials)."""
    return node.programs[name].vertex in ("mesh", "mesh.vert.glsl")


def variant_program_source(node: PassNode, name: str, defines: dict):
    """A variant of a mesh program: the pass's defines plus ``defines`` (``SKINNED``, ``INSTANCED``, ``MAT_*``)."""
    decl = node.programs[name]
    return load_program(decl.vertex, decl.fragment, shader_search_path(node), {**decl.defines, **defines})


def skinned_defines(caps) -> dict:
    """The ``SKINNED`` variant's defines: the flag and ``MAX_JOINTS`` from the vertex uniform budget."""
    return {"SKINNED": 1, "MAX_JOINTS": palette_joints(caps["max_vertex_uniform_vectors"])}
