"""Declared draw state: every pass starts from the default state whatever the last one declared, colour writes
and the rest apply as declared, bad declarations are refused, and no built-in pass sets GL state by hand."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from scenes import tiny_profile, y_up_stage

import passkit
from passkit.core.gpu.glext import gl as raw_gl
from passkit.core.registry import build_registry
from passkit.core.renderer import Session

ROOT = Path(__file__).resolve().parents[1]
GL_CULL_FACE, GL_DEPTH_TEST, GL_BLEND, GL_STENCIL_TEST = 0x0B44, 0x0B71, 0x0BE2, 0x0B90
GL_DEPTH_FUNC, GL_STENCIL_FUNC, GL_STENCIL_WRITEMASK, GL_COLOR_WRITEMASK = 0x0B74, 0x0B92, 0x0B98, 0x0C23
GL_LESS, GL_ALWAYS = 0x0201, 0x0207


def _gl_state() -> dict[str, int]:
    g = raw_gl()
    names = {"cull": GL_CULL_FACE, "depth_test": GL_DEPTH_TEST, "blend": GL_BLEND, "stencil_test": GL_STENCIL_TEST,
             "depth_func": GL_DEPTH_FUNC, "stencil_func": GL_STENCIL_FUNC, "stencil_writemask": GL_STENCIL_WRITEMASK,
             "color_writemask": GL_COLOR_WRITEMASK}
    return {key: g.get_int(pname) for key, pname in names.items()}


class Messy(passkit.Pass):
    """Declares everything away from the default, draws, and leaves it so."""

    name = "test.messy"

    def setup(self, builder, settings, profile):
        builder.create("target", "rgba8", passkit.Size.internal())
        builder.create("ds", "depth24_stencil8", passkit.Size.internal())
        builder.framebuffer("fb", color=["target"], depth="ds")
        builder.program("fill", "fullscreen", "solid")

    def execute(self, ctx, scene):
        fbo = ctx.framebuffer("fb")
        fbo.use()
        fbo.clear(0.25, 0.25, 0.25, 1.0, depth=1.0)
        ctx.state(depth_test=">=", blend=("one", "one"), cull="front", stencil_test=True, polygon_offset=(2.0, 3.0))
        ctx.stencil.func("==", 3, 0x0F)
        ctx.stencil.write_mask(0x0F)
        ctx.state(color_write=False)  # replaces the whole state: only colour writes off
        prog = ctx.program("fill")
        ctx.set(prog, "u_color", (1.0, 0.0, 0.0, 1.0))
        ctx.geometry.fullscreen(prog)  # no colour written
        Messy.masked = _gl_state()
        ctx.state(depth_test=">=", blend=("one", "one"), cull="front", stencil_test=True)


class Probe(passkit.Pass):
    """Records the GL state it starts with; copies the target so the test sees what Messy wrote."""

    name = "test.probe"

    def setup(self, builder, settings, profile):
        builder.read("target")
        builder.framebuffer("out", color=[passkit.BACKBUFFER])
        builder.program("copy", "fullscreen", "copy")

    def execute(self, ctx, scene):
        Probe.seen = _gl_state()
        ctx.framebuffer("out").use()
        prog = ctx.program("copy")
        ctx.bind(prog, "u_tex", "target", 0, filter="nearest")
        ctx.geometry.fullscreen(prog)


@pytest.fixture
def session(tmp_path, gl):
    reg = build_registry()
    for cls in (Messy, Probe):
        cls.shader_dir = ROOT / "tests" / "data" / "shaders"
        reg.passes[cls.name] = cls
    reg.pipelines["test.state"] = passkit.Pipeline("test.state", ("test.messy", "test.probe"))
    stage = y_up_stage(tmp_path, "")
    s = Session(str(stage), str(tiny_profile(tmp_path, 32, 16)), "test.state", camera="/Cam", registry=reg)
    graph = s.compile()
    s.prepare(graph)
    s.draw(graph, s.scene_at(s.default_time()))
    yield s
    s.close()


@pytest.mark.gl
def test_every_pass_starts_from_the_default_state(session):
    seen = Probe.seen
    assert seen["cull"] == 0 and seen["depth_test"] == 0 and seen["blend"] == 0 and seen["stencil_test"] == 0
    assert seen["depth_func"] == GL_LESS and seen["stencil_func"] == GL_ALWAYS
    assert seen["stencil_writemask"] & 0xFF == 0xFF and seen["color_writemask"] == 1


@pytest.mark.gl
def test_declared_state_reaches_gl(session):
    masked = Messy.masked
    assert masked["color_writemask"] == 0  # colour writes off, as declared
    assert masked["depth_test"] == 0 and masked["blend"] == 0 and masked["cull"] == 0  # the second declaration replaced the first
    # nothing was written while colour writes were off: the clear colour remains
    np.testing.assert_allclose(session.read(passkit.BACKBUFFER)[..., :3], 0.25, atol=1.5 / 255)


@pytest.mark.parametrize("fields, message", [
    ({"depth_test": "<<"}, "unknown depth test"),
    ({"blend": ("one", "two")}, "blend must be"),
    ({"cull": "sideways"}, "unknown cull"),
])
def test_bad_declarations_are_refused(fields, message):
    with pytest.raises(passkit.PasskitError, match=message):
        passkit.DrawState(**fields)


def test_no_builtin_pass_sets_gl_state_by_hand():
    by_hand = re.compile(r"\.(enable|disable)\(moderngl|\.(blend_func|depth_func|cull_face|depth_mask|color_mask|polygon_offset)\s*=")
    found = [f"{path.relative_to(ROOT)}:{n}: {line.strip()}"
             for path in sorted((ROOT / "plugins").rglob("*.py"))
             for n, line in enumerate(path.read_text().splitlines(), 1) if by_hand.search(line)]
    assert not found, "\n".join(found)
