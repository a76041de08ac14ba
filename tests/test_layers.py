"""The layering of ``passkit.core`` (its package docstring's table) and the plugin API's independence from it.

Read from the source (``ast``), so a wrong import fails here before it can
make a cycle: each layer imports only the layers of its column, none imports
the modules that compose the layers (``renderer``, ``registry``, ``capture``,
``bench``), a function-level import never crosses a layer, and the public
modules plugins import (``passkit/*.py``) never import ``passkit.core``.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "passkit"
CORE = PACKAGE / "core"

#: layer -> the layers it may import (itself included)
ALLOWED = {
    "config": {"config"},
    "scene": {"config", "scene"},
    "shader": {"config", "shader"},
    "graph": {"config", "shader", "graph"},
    "output": {"config", "output"},
    "gpu": {"config", "scene", "shader", "graph", "output", "gpu"},
}
#: modules of passkit/ that are the application around the library, not the plugin API: they drive the core
APPLICATION = {"__init__", "__main__", "cli", "scaffold", "testing"}


def imports(path: Path) -> list[tuple[str, bool, int]]:
    """(module imported, whether inside a function, line) for every import of ``path``, relative ones resolved."""
    tree = ast.parse(path.read_text(), str(path))
    parts = path.with_suffix("").parts
    package = ".".join(parts[len(parts) - 1 - parts[::-1].index("passkit"): -1])
    found = []

    def visit(node, in_function):
        for child in ast.iter_child_nodes(node):
            nested = in_function or isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda))
            if isinstance(child, ast.Import):
                found.extend((alias.name, in_function, child.lineno) for alias in child.names)
            elif isinstance(child, ast.ImportFrom):
                base = child.module or ""
                if child.level:
                    parts = package.split(".")[: len(package.split(".")) - child.level + 1]
                    base = ".".join([*parts, base] if base else parts)
                names = [f"{base}.{alias.name}" for alias in child.names] if not child.module or child.level else [base]
                found.extend((name, in_function, child.lineno) for name in names)
            visit(child, nested)

    visit(tree, False)
    return found


def layer_of(module: str) -> str | None:
    """The core layer of a dotted module name, ``"top"`` for the composing modules, None outside the core."""
    parts = module.split(".")
    if parts[:2] != ["passkit", "core"] or len(parts) < 3:
        return None
    return parts[2] if parts[2] in ALLOWED else "top"


def core_modules():
    return sorted(p for p in CORE.rglob("*.py") if p.relative_to(CORE).parts[0] in ALLOWED)


def public_modules():
    return sorted(p for p in PACKAGE.glob("*.py") if p.stem not in APPLICATION)


def test_every_core_module_is_in_a_layer_or_composes_them():
    loose = sorted(p.name for p in CORE.glob("*.py") if p.stem != "__init__")
    assert loose == ["bench.py", "capture.py", "registry.py", "renderer.py"]
    assert {p.name for p in CORE.iterdir() if p.is_dir() and p.name != "__pycache__"} == set(ALLOWED)


def check_layer(path: Path, own: str) -> None:
    """Fail naming every import of ``path`` (a module of layer ``own``) outside its column."""
    wrong = []
    for module, in_function, line in imports(path):
        layer = layer_of(module)
        if layer is None:
            continue
        if layer not in ALLOWED[own] or (in_function and layer != own):
            wrong.append(f"{path.name}:{line} imports {module} ({'lazily, ' if in_function else ''}layer {layer})")
    assert not wrong, f"layer {own} may import {sorted(ALLOWED[own])}:\n" + "\n".join(wrong)


@pytest.mark.parametrize("path", core_modules(), ids=lambda p: str(p.relative_to(CORE)))
def test_layer_imports_only_its_column(path):
    check_layer(path, path.relative_to(CORE).parts[0])


@pytest.mark.parametrize("path", public_modules(), ids=lambda p: p.name)
def test_plugin_api_never_imports_the_core(path):
    wrong = [f"{path.name}:{line} imports {module}" for module, _, line in imports(path) if module.startswith("passkit.core")]
    assert not wrong, "\n".join(wrong)


def test_the_check_fails_on_a_wrong_import(tmp_path):
    """The scan itself: a graph module importing the GPU layer, and a lazy cross-layer import, are both caught."""
    bad = tmp_path / "passkit" / "core" / "graph" / "probe.py"
    bad.parent.mkdir(parents=True)
    bad.write_text("from passkit.core.gpu.device import Device\n\ndef f():\n    from passkit.core.scene import stage_file\n")
    with pytest.raises(AssertionError) as failure:
        check_layer(bad, "graph")
    assert "probe.py:1 imports passkit.core.gpu.device (layer gpu)" in str(failure.value)
    assert "probe.py:4 imports passkit.core.scene (lazily, layer scene)" in str(failure.value)
