"""The range falloffs of lighting.glsl: their numpy twins by hand, and the GLSL functions on the GPU against the twins.

``falloff_linear(d, range, exponent)`` is ``saturate(1 - d / range) ** exponent`` and 0 from
the range on for every exponent >= 0; exponent 0 is "no falloff inside the range" (GLSL's
``pow(0, 0)`` is undefined, numpy's is 1: both keep the base 0 out of the power).
"""

from __future__ import annotations

import numpy as np
import pytest

from passkit import lighting
from passkit.core.config.profile import ProfileRegistry
from passkit.core.shader.dialect import load_program

EXPONENTS = (0.0, 1e-6, 1e-3, 0.5, 1.0, 1.3, 4.0)
RANGES = (0.5, 3.0, 150.0)
#: distances as fractions of the range: the light's centre, inside, just either side of the range, beyond
FRACTIONS = (0.0, 0.25, 0.5, 0.9, 0.999, 1.0, 1.001, 1.5, 4.0)

PROBE = """\
// falloff_probe.frag.glsl: the falloffs per texel of u_input (r = d, g = range, b = exponent or k, a = radius).
#include "lighting.glsl"
VARYING vec2 v_uv;
uniform sampler2D u_input;
void main() {
    vec4 p = TEXTURE2D(u_input, v_uv);
    FRAG_COLOR = vec4(falloff_linear(p.r, p.g, p.b), falloff_inverse_quadratic(p.r, p.b), point_falloff(p.r, p.a, p.b), 1.0);
}
"""


def test_exponent_zero_is_no_falloff_inside_the_range():
    d = np.array([0.0, 1.0, 2.999, 3.0, 3.5, 30.0])
    np.testing.assert_array_equal(lighting.falloff_linear(d, 3.0, 0.0), [1.0, 1.0, 1.0, 0.0, 0.0, 0.0])


def test_tiny_exponents_approach_the_step():
    d = np.array([0.0, 1.5, 2.97, 3.0, 6.0])
    # (1 - d / 3) ** 1e-6 = exp(1e-6 ln(1 - d / 3)): 1, 1 - 6.9e-7, 1 - 4.6e-6 inside; 0 from the range on
    np.testing.assert_allclose(lighting.falloff_linear(d, 3.0, 1e-6), [1.0, 1 - 6.931e-7, 1 - 4.605e-6, 0.0, 0.0], rtol=0, atol=1e-9)
    assert lighting.falloff_linear(1.5, 3.0, 1.0) == 0.5 and lighting.falloff_linear(1.5, 3.0, 2.0) == 0.25


def test_beyond_the_range_is_zero_for_every_exponent():
    for exponent in EXPONENTS:
        assert np.all(lighting.falloff_linear([3.0, 3.0001, 10.0, 1e6], 3.0, exponent) == 0.0), exponent


def _probe_inputs() -> np.ndarray:
    """(rows, cols, 4) float32: every exponent x range x distance fraction, d = fraction * range."""
    rows = []
    for exponent in EXPONENTS:
        for rng in RANGES:
            rows.append([[f * rng, rng, exponent, rng] for f in FRACTIONS])
    return np.asarray(rows, np.float32)


def _gpu_falloffs(gl, tmp_path, inputs: np.ndarray, defines: dict | None = None) -> np.ndarray:
    (tmp_path / "falloff_probe.frag.glsl").write_text(PROBE)
    caps = ProfileRegistry().resolve("desktop").caps
    vs, fs = load_program("fullscreen", "falloff_probe", [tmp_path], defines).translate("glsl_330", caps, pass_name="test.falloff", profile="desktop")
    prog = gl.program(vertex_shader=vs, fragment_shader=fs)
    h, w, _ = inputs.shape
    src = gl.texture((w, h), 4, inputs.tobytes(), dtype="f4")
    src.filter = (gl.NEAREST, gl.NEAREST)
    dst = gl.texture((w, h), 4, dtype="f4")
    fbo = gl.framebuffer(color_attachments=[dst])
    tri = gl.buffer(np.array([-1, -1, 3, -1, -1, 3], "f4").tobytes())
    vao = gl.vertex_array(prog, [(tri, "2f", "a_position")])
    try:
        fbo.use()
        fbo.clear(-1.0, -1.0, -1.0, -1.0)
        src.use(0)
        prog["u_input"].value = 0
        vao.render()
        return np.frombuffer(dst.read(), np.float32).reshape(h, w, 4).copy()
    finally:
        for obj in (vao, tri, fbo, dst, src, prog):
            obj.release()


def test_glsl_falloffs_match_their_twins(gl, tmp_path):
    """At exponent 0, tiny exponents, at and beyond the range: the shader's numbers are the twin's, and finite."""
    inputs = _probe_inputs()
    out = _gpu_falloffs(gl, tmp_path, inputs)
    d, rng, exponent = (inputs[..., i].astype(np.float64) for i in range(3))
    assert np.isfinite(out).all()
    want = lighting.falloff_linear(d, rng, exponent)
    np.testing.assert_allclose(out[..., 0], want, rtol=2e-5, atol=2e-6)
    # exactly 0 from the range on, exactly 1 at the centre and (exponent 0) everywhere inside it
    beyond = d >= rng
    assert beyond.sum() == len(EXPONENTS) * len(RANGES) * 4 and np.all(out[..., 0][beyond] == 0.0)
    assert np.all(out[..., 0][d == 0.0] == 1.0)
    zero = (exponent == 0.0) & ~beyond
    assert zero.sum() == len(RANGES) * 5 and np.all(out[..., 0][zero] == 1.0)
    np.testing.assert_allclose(out[..., 1], lighting.falloff_inverse_quadratic(d, exponent), rtol=2e-5)  # the b channel as k
    np.testing.assert_array_equal(out[..., 2], out[..., 0])  # point_falloff, linear: falloff_linear within the range


def test_point_falloff_inverse_quadratic_matches_its_twin(gl, tmp_path):
    """FALLOFF_INVERSE_QUADRATIC: 1 / (1 + k d + k d^2) inside the radius, exactly 0 from it on."""
    inputs = _probe_inputs()
    out = _gpu_falloffs(gl, tmp_path, inputs, {"FALLOFF_INVERSE_QUADRATIC": 1})
    d, radius, k = (inputs[..., i].astype(np.float64) for i in (0, 3, 2))
    want = lighting.point_falloff(d, radius, k, inverse_quadratic=True)
    np.testing.assert_allclose(out[..., 2], want, rtol=2e-5)
    assert np.all(out[..., 2][d >= radius] == 0.0) and np.all(out[..., 2][d < radius] > 0.0)
    np.testing.assert_allclose(lighting.point_falloff([0.0, 1.0, 2.0], 2.0, 1.0, inverse_quadratic=True), [1.0, 1 / 3, 0.0])


@pytest.mark.parametrize("exponent", [0.0, 1e-6])
def test_float32_distance_at_the_range_is_dark(gl, tmp_path, exponent):
    """d a hair over the range in float32 (the shader's d comes from a length()): 0, never pow(0, 0)."""
    rng = np.float32(3.0)
    d = np.nextafter(rng, np.float32(10.0))
    inputs = np.array([[[rng, rng, exponent, 0.0], [d, rng, exponent, 0.0]]], np.float32)
    out = _gpu_falloffs(gl, tmp_path, inputs)
    assert out[0, 0, 0] == 0.0 and out[0, 1, 0] == 0.0


def test_inverse_square_by_hand():
    """Storm's 1 / d^2 (metres), d below 1 mm read as 1 mm, 0 from the radius on; point_falloff picks it by the exponent slot."""
    d = np.array([0.0, 5e-4, 1e-3, 0.5, 2.0, 3.999, 4.0, 10.0])
    want = [1e6, 1e6, 1e6, 4.0, 0.25, 1 / 3.999**2, 0.0, 0.0]
    np.testing.assert_allclose(lighting.falloff_inverse_square(d, 4.0), want, rtol=1e-12)
    np.testing.assert_array_equal(lighting.point_falloff(d, 4.0, lighting.FALLOFF_INVERSE_SQUARE), lighting.falloff_inverse_square(d, 4.0))
    np.testing.assert_array_equal(lighting.point_falloff(d, 4.0, 64.0), lighting.falloff_linear(d, 4.0, 64.0))  # the largest exponent stays linear
    # a varying interpolated between three vertices of 1000 may read 999.9999: still the inverse square
    np.testing.assert_array_equal(lighting.point_falloff(d, 4.0, lighting.FALLOFF_INVERSE_SQUARE * (1 - 1e-6)), lighting.falloff_inverse_square(d, 4.0))


def test_glsl_inverse_square_matches_its_twin(gl, tmp_path):
    """The exponent slot FALLOFF_INVERSE_SQUARE selects 1 / d^2 in the shader: the twin's numbers, 0 from the radius on."""
    inputs = _probe_inputs()
    inputs[..., 2] = lighting.FALLOFF_INVERSE_SQUARE
    out = _gpu_falloffs(gl, tmp_path, inputs)
    d, radius = inputs[..., 0].astype(np.float64), inputs[..., 3].astype(np.float64)
    want = lighting.point_falloff(d, radius, lighting.FALLOFF_INVERSE_SQUARE)
    np.testing.assert_allclose(out[..., 2], want, rtol=2e-5)
    assert np.all(out[..., 2][d >= radius] == 0.0) and np.all(out[..., 2][d == 0.0] == pytest.approx(1e6, rel=1e-5))
