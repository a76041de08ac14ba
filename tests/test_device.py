"""The GPU device: capabilities enforced at allocation, the headless context, the per-draw instancing path."""

from __future__ import annotations

from pathlib import Path

import moderngl
import numpy as np
import pytest

from passkit.core.gpu.device import Device, gl_context, is_software_renderer
from passkit.core.gpu.geometry import SceneGeometry
from passkit.core.config.profile import ProfileRegistry
from passkit.core.shader.dialect import load_program
from passkit.errors import CapabilityError

pytestmark = pytest.mark.gl

DATA = Path(__file__).parent / "data"
REG = ProfileRegistry()


def profile(name: str, tmp_path: Path | None = None, caps: str = ""):
    if not caps:
        return REG.resolve(name)
    path = tmp_path / f"{name}_custom.toml"
    path.write_text(f'inherits = "{name}"\n[caps]\n{caps}\n')
    return REG.resolve(str(path))


def test_context_is_headless_gl33_or_newer():
    ctx = gl_context()
    assert ctx.version_code >= 330
    assert gl_context() is ctx  # one process-wide context
    assert isinstance(is_software_renderer(ctx), bool)


@pytest.mark.parametrize(
    "prof, fmt, sampled, capability",
    [
        ("iphone4", "rgba16f", True, "color_half_float"),
        ("iphone4s", "rgba32f", True, "color_float"),
    ],
)
def test_formats_refused_by_profile(prof, fmt, sampled, capability):
    dev = Device(profile(prof))
    try:
        with pytest.raises(CapabilityError) as err:
            dev.render_target("test.pass", "target", fmt, (64, 64), sampled=sampled)
        msg = str(err.value)
        assert "test.pass" in msg and "target" in msg and capability in msg and prof in msg
        assert err.value.exit_code == 3
    finally:
        dev.release()


def test_everything_allowed_under_desktop():
    dev = Device(profile("desktop"))
    try:
        a = dev.render_target("p", "a", "rgba16f", (32, 32))
        b = dev.render_target("p", "b", "rgba32f", (32, 32))
        depth = dev.render_target("p", "d", "depth24", (32, 32), sampled=True)
        assert isinstance(depth, moderngl.Texture)
        fbo = dev.framebuffer("p", "mrt", [a, b], depth)
        assert len(fbo.color_attachments) == 2
        assert isinstance(dev.compare_sampler("p", "d", depth), moderngl.Sampler)
    finally:
        dev.release()


def test_depth_texture_refused_without_the_capability(tmp_path):
    dev = Device(profile("iphone4s", tmp_path, "depth_texture = false"))
    try:
        with pytest.raises(CapabilityError, match="depth_texture"):
            dev.render_target("lpp.gbuffer", "depth", "depth24", (32, 32), sampled=True)
        rb = dev.render_target("lpp.gbuffer", "depth", "depth24", (32, 32), sampled=False)
        assert isinstance(rb, moderngl.Renderbuffer)
    finally:
        dev.release()


def test_compare_sampler_needs_shadow_samplers():
    dev = Device(profile("iphone4"))
    try:
        depth = dev.render_target("csm", "shadow_map", "depth24", (16, 16), sampled=True)
        with pytest.raises(CapabilityError, match="shadow_samplers.*iphone4"):
            dev.compare_sampler("csm", "shadow_map", depth)
    finally:
        dev.release()


def test_two_colour_attachments_refused_under_iphone4s_only():
    dev = Device(profile("iphone4s"))
    try:
        a = dev.render_target("gbuf", "a", "rgba8", (16, 16))
        b = dev.render_target("gbuf", "b", "rgba8", (16, 16))
        with pytest.raises(CapabilityError, match="max_draw_buffers"):
            dev.framebuffer("gbuf", "mrt", [a, b])
        assert dev.framebuffer("gbuf", "single", [a])
    finally:
        dev.release()


def test_sizes_and_stencil_bits(tmp_path):
    dev = Device(profile("iphone4"))
    try:
        with pytest.raises(CapabilityError, match="max_texture_size.*2049x16 exceeds 2048"):
            dev.render_target("p", "huge", "rgba8", (2049, 16))
        with pytest.raises(CapabilityError, match="max_texture_size"):
            dev.sampled_texture(np.zeros((16, 4096, 3), np.float32))
    finally:
        dev.release()
    dev = Device(profile("iphone4s", tmp_path, "stencil_bits = 0"))
    try:
        with pytest.raises(CapabilityError, match="stencil_bits"):
            dev.render_target("lpp.lights", "depth_stencil", "depth24_stencil8", (16, 16), sampled=False)
    finally:
        dev.release()


def _draw_instanced(prof) -> tuple[np.ndarray, int]:
    dev = Device(prof)
    try:
        target = dev.render_target("test", "color", "rgba8", (32, 32))
        fbo = dev.framebuffer("test", "out", [target])
        vs, fs = load_program("instanced", "instanced", [DATA / "shaders"]).translate("glsl_330", prof.caps)
        prog = dev.program("test", "instanced", vs, fs)
        geo = SceneGeometry(dev)
        quad = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], np.float32)
        shape = geo.shape("quad", quad, np.array([[0, 1, 2], [0, 2, 3]]), ("i_rect", "i_color"))
        data = np.array(
            [[-1, -1, 1, 1, 1, 0, 0, 1], [0, 0, 1, 1, 0, 1, 0, 1], [-1, 0, 0.5, 0.5, 0, 0, 1, 1]], np.float32
        )
        fbo.use()
        fbo.clear(0, 0, 0, 1)
        calls = shape.draw(prog, data)
        pixels = np.frombuffer(target.read(), np.uint8).reshape(32, 32, 4)
        return pixels, calls
    finally:
        dev.release()


def test_instancing_and_the_per_draw_path_draw_the_same(tmp_path):
    with_inst = profile("desktop")
    without = profile("desktop", tmp_path, "instancing = false")
    a, calls_a = _draw_instanced(with_inst)
    b, calls_b = _draw_instanced(without)
    assert (calls_a, calls_b) == (1, 3)
    np.testing.assert_array_equal(a, b)
    # bottom-left quadrant red, top-right green, a blue square in the top-left quadrant (GL rows bottom first)
    assert tuple(a[4, 4, :3]) == (255, 0, 0)
    assert tuple(a[28, 28, :3]) == (0, 255, 0)
    assert tuple(a[20, 4, :3]) == (0, 0, 255)
    assert tuple(a[28, 4, :3]) == (0, 0, 0)
