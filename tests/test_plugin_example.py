"""The README's plugin example, run as written: it imports only ``passkit``, and through the scene
target's declared encoding reads the same radiance under iphone4 (rgba8, radiance / 4) as under
iphone4s (half float), each frame equal to its numpy twin."""

from __future__ import annotations

import ast
import importlib
import re
import sys
from pathlib import Path

import numpy as np
import pytest
from scenes import tiny_profile

from passkit import SCENE, Pipeline
from passkit.core.registry import build_registry, discover
from passkit.core.renderer import Session

ROOT = Path(__file__).resolve().parents[1]
BLOCK = re.compile(r"```(python|glsl)\n(?:#|//) (my_plugin/\S+)[^\n]*\n(.*?)```", re.S)


@pytest.fixture(scope="module")
def example(tmp_path_factory):
    """The README's code blocks written out as the package ``my_plugin``; the imported module."""
    folder = tmp_path_factory.mktemp("example")
    blocks = BLOCK.findall((ROOT / "README.md").read_text())
    assert {path for _, path, _ in blocks} == {"my_plugin/__init__.py", "my_plugin/shaders/grey.frag.glsl"}
    for _, path, body in blocks:
        (folder / path).parent.mkdir(parents=True, exist_ok=True)
        (folder / path).write_text(body)
    sys.path.insert(0, str(folder))
    try:
        yield importlib.import_module("my_plugin")
    finally:
        sys.path.remove(str(folder))
        sys.modules.pop("my_plugin", None)


def _render(example, profile: str):
    """(decoded scene radiance, decoded grey) of stages/basic.usda through lpp + my.grey."""
    pm, plugins = discover()
    pm.register(example, name="my")
    registry = build_registry(pm, {**plugins, "my": "my_plugin"})
    registry.pipelines["my.demo"] = Pipeline("my.demo", (*registry.pipelines["lpp"].passes, "my.grey"))
    session = Session(str(ROOT / "stages" / "basic.usda"), profile, "my.demo", registry=registry, overrides={"my.grey.gain": 0.5})
    graph = session.compile(("grey", SCENE))
    session.prepare(graph)
    try:
        session.draw(graph, session.scene_at(session.default_time()))
        decode = {name: 1.0 / graph.resources[name].decl.encoding.scale for name in ("grey", SCENE)}
        return session.read(SCENE)[..., :3] * decode[SCENE], session.read("grey")[..., 0] * decode["grey"]
    finally:
        session.close()


def test_example_imports_only_passkit(example):
    """Of passkit the example uses the public API only: ``passkit`` and its public modules, never ``passkit.core``
    (imported, from-imported or reached as an attribute); its other imports are the standard library and numpy."""
    tree = ast.parse(Path(example.__file__).read_text())
    modules = {alias.name for node in ast.walk(tree) if isinstance(node, ast.Import) for alias in node.names}
    froms = [node for node in ast.walk(tree) if isinstance(node, ast.ImportFrom)]
    assert all(node.level == 0 for node in froms)
    modules |= {node.module for node in froms}
    ours = {m for m in modules if m.split(".")[0] == "passkit"}
    assert "passkit" in ours
    for module in ours:
        assert module.split(".")[1:2] != ["core"] and not any(part.startswith("_") for part in module.split(".")), module
        importlib.import_module(module)
    assert not [alias.name for node in froms if node.module == "passkit" for alias in node.names if alias.name == "core"]
    assert not [node for node in ast.walk(tree) if isinstance(node, ast.Attribute) and node.attr == "core"
                and isinstance(node.value, ast.Name) and node.value.id == "passkit"]
    assert {m.split(".")[0] for m in modules - ours} <= set(sys.stdlib_module_names) | {"numpy"}


@pytest.mark.parametrize("inherits", ["iphone4s", "iphone4"])
def test_example_matches_its_numpy_twin(example, tmp_path, gl, inherits):
    scene, grey = _render(example, str(tiny_profile(tmp_path, inherits=inherits)))
    step = 4.0 / 255 if inherits == "iphone4" else 2e-3  # rgba8 range-encoded, or half-float rounding
    assert scene.max() > 0.1  # the stage is lit
    np.testing.assert_allclose(grey, example.grey(scene, 0.5), atol=step * 1.01 + 1e-3)


def test_example_reads_the_same_radiance_on_every_profile(example, tmp_path, gl):
    """Without the declared encoding, the iphone4 grey would be 4x too dark."""
    _, half = _render(example, str(tiny_profile(tmp_path, inherits="iphone4s")))
    _, rgba8 = _render(example, str(tiny_profile(tmp_path, inherits="iphone4")))
    assert half.mean() > 0.02
    assert abs(rgba8.mean() / half.mean() - 1.0) < 0.05


HELD_OUT_EXTRA = '''

PASSKIT_API = "1.0"


class Loop(passkit.Pass):
    """Samples the target its own framebuffer draws into: a feedback loop the graph must refuse."""

    name = "my.loop"

    def setup(self, builder, settings, profile):
        builder.create("echo", "rgba8", passkit.Size.internal())
        builder.read("echo")
        builder.framebuffer("fb", color=["echo"])
        builder.side_effect()


@passkit.hookimpl
def passkit_pipelines():
    return [passkit.Pipeline("my.demo", (*LPP, "my.grey")), passkit.Pipeline("my.loop", (*LPP, "my.loop"))]


_grey_passes = passkit_passes


@passkit.hookimpl
def passkit_passes():
    return [*_grey_passes(), Loop]
'''


@pytest.fixture(scope="module")
def held_out(tmp_path_factory):
    """The README's plugin installed as a distribution (a .dist-info with its entry point) plus two pipelines."""
    from test_plugin_hygiene import passkit_cli

    site = tmp_path_factory.mktemp("site")
    for _, path, body in BLOCK.findall((ROOT / "README.md").read_text()):
        (site / path).parent.mkdir(parents=True, exist_ok=True)
        (site / path).write_text(body)
    lpp = build_registry().pipelines["lpp"].passes
    init = site / "my_plugin" / "__init__.py"
    source = init.read_text().replace("@passkit.hookimpl\ndef passkit_passes", "def passkit_passes")
    init.write_text(f"LPP = {tuple(lpp)!r}\n" + source + HELD_OUT_EXTRA)
    info = site / "passkit_my-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: passkit-my\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[passkit]\nmy = my_plugin\n")
    return site, passkit_cli


@pytest.mark.gl
def test_held_out_plugin_installs_and_renders(held_out, tmp_path):
    site, cli = held_out
    out = tmp_path / "grey.png"
    proc = cli(site, "render", ROOT / "stages" / "basic.usda", "--pipeline", "my.demo", "--profile", "iphone4", "-o", out, "--aov", "grey")
    assert proc.returncode == 0, proc.stderr
    assert out.is_file() and (tmp_path / "grey.grey.png").is_file()


def test_held_out_feedback_loop_is_refused_in_one_line(held_out):
    from test_plugin_hygiene import one_error_line

    site, cli = held_out
    proc = cli(site, "check", ROOT / "stages" / "basic.usda", "--pipeline", "my.loop")
    one_error_line(proc, "pass 'my.loop'", "'echo'", "feedback loop")
