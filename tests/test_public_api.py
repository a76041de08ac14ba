"""The plugin contract is public: plugins import only ``passkit``, public modules never load the core,
and the core's builder, context, settings and profile implement the public protocols."""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest
from pxr import Usd
from scenes import tiny_profile

import passkit
from passkit.contract import Builder, Context, ProfileView, SettingsView
from passkit.core.registry import build_registry
from passkit.core.renderer import Session

ROOT = Path(__file__).resolve().parents[1]
PLUGIN_SOURCES = [ROOT / "plugins", ROOT / "tests" / "testplugin" / "passkit_testplugin"]
PUBLIC_MODULES = [
    "passkit", "passkit.contract", "passkit.passes", "passkit.modifiers", "passkit.hookspecs", "passkit.errors",
    "passkit.resources", "passkit.hdr", "passkit.model", "passkit.lighting", "passkit.sh", "passkit.dome", "passkit.depth",
    "passkit.color", "passkit.packing", "passkit.stage", "passkit.display", "passkit.shadows", "passkit.terrain",
    "passkit.textures", "passkit.drawstate", "passkit.falloff", "passkit.scaffold", "passkit.meshes",
]


def _imported_modules(path: Path) -> list[tuple[int, str]]:
    """(line, module) of every import statement in a Python file, at any depth."""
    out = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            out += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.append((node.lineno, node.module))
            out += [(node.lineno, f"{node.module}.{alias.name}") for alias in node.names]
    return out


def test_plugins_import_nothing_from_the_core():
    offending = [
        f"{path.relative_to(ROOT)}:{line}: {module}"
        for folder in PLUGIN_SOURCES
        for path in sorted(folder.rglob("*.py"))
        for line, module in _imported_modules(path)
        if module == "passkit.core" or module.startswith("passkit.core.")
    ]
    assert not offending, "plugins import the core:\n" + "\n".join(offending)
    assert sum(1 for folder in PLUGIN_SOURCES for _ in folder.rglob("*.py")) > 15  # the scan saw the plugins


@pytest.mark.parametrize("module", PUBLIC_MODULES)
def test_public_module_alone_loads_no_core_module(module):
    """Each public module, imported first in a fresh interpreter, pulls in no ``passkit.core`` module: no circle."""
    code = f"import sys, json, {module}; print(json.dumps(sorted(m for m in sys.modules if m.startswith('passkit'))))"
    loaded = json.loads(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout)
    assert module in loaded
    assert not [m for m in loaded if m.startswith("passkit.core")], loaded


def test_the_contract_names_are_importable_from_passkit():
    for name in ("Pass", "Pipeline", "Setting", "StageModifier", "Size", "FORMATS", "BACKBUFFER", "SCENE", "hookimpl",
                 "PasskitError", "CapabilityError", "Builder", "Context", "SettingsView", "ProfileView", "scene_format"):
        assert hasattr(passkit, name), name
    assert set(passkit.__all__) <= set(dir(passkit))
    assert passkit.Size.internal().kind == "internal" and "rgba16f" in passkit.FORMATS


def test_the_core_implements_the_public_protocols(tmp_path, gl):
    """A pass records what setup and execute are handed; each object satisfies its protocol."""
    seen = {}

    class Probe(passkit.Pass):
        name = "probe.grey"
        description = "records its builder, settings, profile and context"

        def setup(self, builder, settings, profile):
            seen.update(builder=builder, settings=settings, profile=profile)
            builder.create("probe", "rgba8", passkit.Size.internal())
            builder.framebuffer("out", color=["probe"])
            builder.side_effect()

        def execute(self, ctx, scene):
            seen["ctx"] = ctx
            ctx.framebuffer("out").use()

    registry = build_registry()
    registry.passes[Probe.name] = Probe
    registry.pipelines["probe"] = passkit.Pipeline("probe", ("probe.grey",))
    stage = Usd.Stage.CreateNew(str(tmp_path / "empty.usda"))
    stage.GetRootLayer().Save()
    session = Session(str(tmp_path / "empty.usda"), str(tiny_profile(tmp_path)), "probe", registry=registry)
    try:
        graph = session.compile()
        session.prepare(graph)
        session.draw(graph, session.scene_at(session.default_time()))
    finally:
        session.close()
    assert isinstance(seen["builder"], Builder)
    assert isinstance(seen["settings"], SettingsView)
    assert isinstance(seen["profile"], ProfileView)
    assert isinstance(seen["ctx"], Context)
    assert not isinstance(object(), Builder)  # the check is not vacuous
