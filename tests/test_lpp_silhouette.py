"""The silhouette polygon of ``lpp.stencil = silhouette``: its numpy twin on hand-derived cases, and
the vertex shader (``light_volume.vert.glsl`` with ``SILHOUETTE 1``) against the twin on the GPU.

The polygon must cover every pixel whose ray enters the light's sphere and lie at the sphere's
farthest view depth, so the depth test ``>=`` passes every surface inside the sphere.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from passkit.core.config.profile import ProfileRegistry
from passkit.core.shader.dialect import load_program
from passkit.model import frustum_matrix, ortho_matrix
from passkit_lpp.volume import silhouette_clip, silhouette_polygon

SHADERS = Path(__file__).resolve().parents[1] / "plugins" / "lpp" / "shaders"
W, H = 96, 64


def perspective(fov_y_deg: float = 60.0, aspect: float = W / H, near: float = 0.1, far: float = 100.0) -> np.ndarray:
    top = near * np.tan(np.radians(fov_y_deg) / 2.0)
    return frustum_matrix(-top * aspect, top * aspect, -top, top, near, far)


def orthographic(half_w: float = 6.0, half_h: float = 4.0, near: float = 0.1, far: float = 100.0) -> np.ndarray:
    return ortho_matrix(-half_w, half_w, -half_h, half_h, near, far)


#: (view-space centre, radius, projection): on the axis, off to the side, near the limit d = r + 2 near, orthographic
CASES = [
    (np.array([0.0, 0.0, -6.0]), 1.5, perspective()),
    (np.array([3.0, -1.5, -5.0]), 1.0, perspective()),
    (np.array([-0.4, 0.3, -1.25]), 1.0, perspective()),
    (np.array([2.0, 1.0, -7.0]), 1.2, orthographic()),
]


def ndc(clip: np.ndarray) -> np.ndarray:
    return clip[:, :3] / clip[:, 3:4]


def inside_convex(points: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    """Whether 2D ``points`` lie inside the convex ``polygon`` (corners in order, either winding)."""
    edges = np.roll(polygon, -1, axis=0) - polygon
    cross = edges[None, :, 0] * (points[:, None, 1] - polygon[None, :, 1]) - edges[None, :, 1] * (points[:, None, 0] - polygon[None, :, 0])
    return np.all(cross >= 0, axis=1) | np.all(cross <= 0, axis=1)


def sphere_points(centre: np.ndarray, radius: float, n: int = 4000) -> np.ndarray:
    rng = np.random.default_rng(1)
    v = rng.standard_normal((n, 3))
    return centre + radius * v / np.linalg.norm(v, axis=1, keepdims=True)


def project(points: np.ndarray, proj: np.ndarray) -> np.ndarray:
    return ndc(np.concatenate([points, np.ones((len(points), 1))], axis=1) @ proj.T)


def test_polygon_has_unit_inradius():
    corners, fan = silhouette_polygon(8)
    assert corners.shape == (8, 3) and fan.shape == (6, 3)
    mids = (corners + np.roll(corners, -1, axis=0)) / 2
    assert np.allclose(np.linalg.norm(mids[:, :2], axis=1), 1.0, atol=1e-6)


@pytest.mark.parametrize("centre, radius, proj", CASES, ids=["axis", "side", "near-limit", "orthographic"])
def test_polygon_covers_the_sphere_at_its_far_depth(centre, radius, proj):
    corners, _ = silhouette_polygon()
    polygon = ndc(silhouette_clip(centre, radius, proj, corners))
    surface = project(sphere_points(centre, radius), proj)
    assert inside_convex(surface[:, :2], polygon[:, :2]).all()
    # every corner at the window depth of the sphere's farthest view depth, behind every point of it
    far = project(np.array([[0.0, 0.0, centre[2] - radius]]), proj)[0, 2]
    assert np.allclose(polygon[:, 2], far, atol=1e-9)
    assert surface[:, 2].max() <= far + 1e-9
    # tight: the polygon's corners lie within 1 / cos(pi / 8) of the silhouette, not far outside it
    spread = np.linalg.norm(polygon[:, :2] - polygon[:, :2].mean(0), axis=1)
    silhouette = np.linalg.norm(surface[:, :2] - surface[:, :2].mean(0), axis=1).max()
    assert spread.max() < silhouette * 1.15


PROBE = """VARYING vec4 v_light;
VARYING vec4 v_color;
void main() { FRAG_COLOR = vec4(gl_FragCoord.z, v_color.r, 0.0, 1.0); }
"""


@pytest.mark.gl
@pytest.mark.parametrize("centre, radius, proj", CASES, ids=["axis", "side", "near-limit", "orthographic"])
def test_vertex_shader_matches_its_twin(gl, tmp_path, centre, radius, proj):
    (tmp_path / "silhouette_probe.frag.glsl").write_text(PROBE)
    caps = ProfileRegistry().resolve("iphone4s").caps  # no instancing: the instance rows are uniforms
    vs, fs = load_program("light_volume", "silhouette_probe", [SHADERS, tmp_path], {"SILHOUETTE": 1, "SHAPED": 0}).translate(
        "glsl_330", caps, pass_name="test.silhouette", profile="iphone4s")
    prog = gl.program(vertex_shader=vs, fragment_shader=fs)
    corners, fan = silhouette_polygon()
    vbo, ibo = gl.buffer(corners.tobytes()), gl.buffer(fan.tobytes())
    vao = gl.vertex_array(prog, [(vbo, "3f", "a_position")], index_buffer=ibo, index_element_size=4)
    dst = gl.texture((W, H), 4, dtype="f4")
    fbo = gl.framebuffer(color_attachments=[dst])
    try:
        fbo.use()
        fbo.clear(-1.0, -1.0, -1.0, -1.0)
        prog["u_view"].write(np.eye(4, dtype="f4").T.tobytes())  # the centre is already in view space
        prog["u_proj"].write(np.asarray(proj, "f4").T.tobytes())
        prog["i_light_a"].value = (*centre, radius)
        prog["i_light_b"].value = (1.0, 1.0, 1.0, 1.0)
        vao.render()
        out = np.frombuffer(dst.read(), np.float32).reshape(H, W, 4)
    finally:
        for obj in (vao, vbo, ibo, fbo, dst, prog):
            obj.release()
    polygon = ndc(silhouette_clip(centre, radius, proj, corners))
    ys, xs = np.mgrid[0:H, 0:W]
    centres = np.stack([(xs + 0.5) / W * 2 - 1, (ys + 0.5) / H * 2 - 1], -1).reshape(-1, 2)
    want = inside_convex(centres, polygon[:, :2]).reshape(H, W)
    covered = out[..., 1] > 0.5
    # the same pixels, up to those whose centre lies within a hair of an edge (the twin's float64 vs the GPU's float32)
    mid = polygon[:, :2].mean(0)
    grown, shrunk = (inside_convex(centres, mid + (polygon[:, :2] - mid) * s).reshape(H, W) for s in (1.003, 0.997))
    hair = grown & ~shrunk
    assert want.sum() > 50
    assert np.array_equal(covered & ~hair, want & ~hair)
    far = project(np.array([[0.0, 0.0, centre[2] - radius]]), proj)[0, 2] * 0.5 + 0.5
    assert np.abs(out[..., 0][covered] - far).max() < 1e-6
