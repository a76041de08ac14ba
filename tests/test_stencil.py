"""The GL stencil binding: depth-stencil storage, per-face func/op, masks, clear."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from passkit.core.gpu.device import Device
from passkit.core.config.profile import ProfileRegistry
from passkit.core.shader.dialect import load_program

pytestmark = pytest.mark.gl

DATA = Path(__file__).parent / "data"
SIZE = (32, 32)


@pytest.fixture(params=[False, True], ids=["renderbuffer", "texture"])
def setup(request):
    prof = ProfileRegistry().resolve("iphone4s")
    dev = Device(prof)
    color = dev.render_target("test", "color", "rgba8", SIZE)
    ds = dev.render_target("test", "depth_stencil", "depth24_stencil8", SIZE, sampled=request.param)
    fbo = dev.framebuffer("test", "main", [color], ds)
    vs, fs = load_program("clip", "solid", [DATA / "shaders"]).translate("glsl_330", prof.caps)
    prog = dev.program("test", "solid", vs, fs)
    yield dev, fbo, color, prog
    dev.stencil.reset()
    dev.release()


def tri(dev, prog, points):
    vbo = dev.buffer(np.asarray(points, np.float32).tobytes())
    return dev.gl.vertex_array(prog, [(vbo, "3f", "a_position")])


FULL = [(-1, -1, 0), (3, -1, 0), (-1, 3, 0)]


def pixels(color) -> np.ndarray:
    return np.frombuffer(color.read(), np.uint8).reshape(SIZE[1], SIZE[0], 4)


def test_marked_pixels_are_the_only_ones_shaded(setup):
    dev, fbo, color, prog = setup
    st = dev.stencil
    fbo.use()
    fbo.clear(0, 0, 0, 1, depth=1.0)
    st.clear(fbo, 0)
    left_half = tri(dev, prog, [(-1, -1, 0), (0, -1, 0), (0, 1, 0)]), tri(dev, prog, [(-1, -1, 0), (0, 1, 0), (-1, 1, 0)])
    with st.test():
        st.func("always", 1)
        st.op("keep", "keep", "replace")
        fbo.color_mask = (False, False, False, False)
        fbo.use()  # moderngl applies the colour mask on bind
        for vao in left_half:
            vao.render()
        fbo.color_mask = (True, True, True, True)
        fbo.use()
        assert pixels(color)[:, :, 0].max() == 0  # marking wrote no colour
        st.func("==", 1)
        st.op("keep", "keep", "keep")
        prog["u_color"].value = (1.0, 0.0, 0.0, 1.0)
        tri(dev, prog, FULL).render()
    px = pixels(color)
    assert (px[:, :15, 0] == 255).all() and (px[:, 17:, 0] == 0).all()


def test_two_sided_state_is_per_face(setup):
    dev, fbo, color, prog = setup
    st = dev.stencil
    fbo.use()
    fbo.clear(0, 0, 0, 1, depth=1.0)
    st.clear(fbo, 0)
    front = tri(dev, prog, [(-1, -1, 0), (0, -1, 0), (-1, 1, 0)])  # counter-clockwise: front face
    back = tri(dev, prog, [(0.1, -1, 0), (0.1, 1, 0), (1, -1, 0)])  # clockwise: back face
    with st.test():
        st.func("always", 1, face="front")
        st.func("always", 2, face="back")
        st.op("keep", "keep", "replace")
        fbo.color_mask = (False, False, False, False)
        fbo.use()
        front.render()
        back.render()
        fbo.color_mask = (True, True, True, True)
        fbo.use()
        st.op("keep", "keep", "keep")
        for ref, rgba in ((1, (1.0, 0.0, 0.0, 1.0)), (2, (0.0, 1.0, 0.0, 1.0))):
            st.func("==", ref)
            prog["u_color"].value = rgba
            tri(dev, prog, FULL).render()
    px = pixels(color)
    assert tuple(px[4, 2, :3]) == (255, 0, 0)  # inside the front triangle
    assert tuple(px[4, 28, :3]) == (0, 255, 0)  # inside the back triangle
    assert tuple(px[28, 28, :3]) == (0, 0, 0)  # outside both


def test_write_mask_and_increment(setup):
    dev, fbo, color, prog = setup
    st = dev.stencil
    fbo.use()
    fbo.clear(0, 0, 0, 1, depth=1.0)
    st.clear(fbo, 0)
    with st.test():
        st.func("always", 0)
        st.op("keep", "keep", "incr")
        for _ in range(3):
            tri(dev, prog, FULL).render()  # stencil = 3 everywhere
        st.write_mask(0x00)
        tri(dev, prog, FULL).render()  # masked: stays 3
        st.write_mask(0xFF)
        st.op("keep", "keep", "keep")
        st.func("==", 3)
        prog["u_color"].value = (0.0, 0.0, 1.0, 1.0)
        tri(dev, prog, FULL).render()
    assert (pixels(color)[:, :, 2] == 255).all()


def test_bad_names_are_clear_errors(setup):
    dev = setup[0]
    with pytest.raises(ValueError, match="unknown stencil face 'sideways'"):
        dev.stencil.func("always", 0, face="sideways")
    with pytest.raises(ValueError, match="unknown stencil op"):
        dev.stencil.op("keep", "keep", "explode")
