"""Degenerate data has a defined meaning (docs/attributes.md 2.7): each case that used to end in a traceback
renders, with one warning naming the prim, and finite pixels."""

from __future__ import annotations

import logging

import numpy as np
import pytest
from pxr import Gf, Usd, UsdGeom, UsdLux
from scenes import tiny_profile, y_up_stage

from passkit import lighting
from passkit.core.renderer import Session
from passkit.core.scene.transforms import normal_matrix


def _quad(stage, path, **ops):
    mesh = UsdGeom.Mesh.Define(stage, path)
    mesh.CreatePointsAttr([(-1, 0, -1), (1, 0, -1), (1, 0, 1), (-1, 0, 1)])
    mesh.CreateFaceVertexCountsAttr([4])
    mesh.CreateFaceVertexIndicesAttr([0, 1, 2, 3])
    mesh.CreateSubdivisionSchemeAttr("none")
    return mesh


def _render(tmp_path, edit, caplog):
    stage_path = y_up_stage(tmp_path, "")
    stage = Usd.Stage.Open(str(stage_path))
    edit(stage)
    stage.GetRootLayer().Save()
    caplog.set_level(logging.WARNING, logger="passkit")
    session = Session(str(stage_path), str(tiny_profile(tmp_path)), "forward", camera="/Cam")
    graph = session.compile(["scene_hdr"])
    session.prepare(graph)
    try:
        scene = session.scene_at(session.default_time())
        session.draw(graph, scene)
        hdr = session.read("scene_hdr")
    finally:
        session.close()
    assert np.isfinite(hdr).all()
    return scene, [r.getMessage() for r in caplog.records if r.levelno >= logging.WARNING]


def test_huge_exposure_is_clamped_not_an_overflow(tmp_path, gl, caplog):
    def edit(stage):
        UsdLux.SphereLight.Define(stage, "/World/Hot").CreateExposureAttr(1e6)

    scene, warnings = _render(tmp_path, edit, caplog)
    hot = next(li for li in scene.lights if li.path == "/World/Hot")
    assert float(hot.color.max()) == lighting.MAX_LIGHT_VALUE
    assert sum("/World/Hot" in w and "1e+06" in w for w in warnings) == 1


@pytest.mark.parametrize("attr, value", [("intensity", float("inf")), ("intensity", float("nan")), ("color", Gf.Vec3f(float("nan"), 1, 1))])
def test_non_finite_light_is_skipped(tmp_path, gl, caplog, attr, value):
    def edit(stage):
        light = UsdLux.SphereLight.Define(stage, "/World/Bad")
        (light.CreateIntensityAttr if attr == "intensity" else light.CreateColorAttr)(value)

    scene, warnings = _render(tmp_path, edit, caplog)
    assert "/World/Bad" not in [li.path for li in scene.lights]
    assert sum("/World/Bad" in w and "not finite" in w for w in warnings) == 1


def test_negative_light_is_zero(tmp_path, gl, caplog):
    def edit(stage):
        UsdLux.SphereLight.Define(stage, "/World/Neg").CreateIntensityAttr(-5.0)

    scene, warnings = _render(tmp_path, edit, caplog)
    neg = next(li for li in scene.lights if li.path == "/World/Neg")
    assert float(np.abs(neg.color).max()) == 0.0
    assert any("/World/Neg" in w and "negative" in w for w in warnings)


def test_empty_mesh_draws_nothing_silently(tmp_path, gl, caplog):
    def edit(stage):
        mesh = UsdGeom.Mesh.Define(stage, "/World/Empty")
        mesh.CreatePointsAttr([])
        mesh.CreateFaceVertexCountsAttr([])
        mesh.CreateFaceVertexIndicesAttr([])
        mesh.CreateNormalsAttr([])
        mesh.CreateSubdivisionSchemeAttr("none")

    scene, warnings = _render(tmp_path, edit, caplog)
    assert "/World/Empty" not in [m.path for m in scene.meshes]
    assert not [w for w in warnings if "/World/Empty" in w]


def test_primvar_count_disagreeing_with_the_topology_is_dropped_naming_the_expected_count(tmp_path, gl, caplog):
    def edit(stage):
        mesh = _quad(stage, "/World/Quad")
        mesh.CreateNormalsAttr([(0, 1, 0)] * 7)
        mesh.SetNormalsInterpolation(UsdGeom.Tokens.faceVarying)

    scene, warnings = _render(tmp_path, edit, caplog)
    quad = next(m for m in scene.meshes if m.path == "/World/Quad")
    np.testing.assert_allclose(np.abs(quad.normals[:, 1]), 1.0, atol=1e-6)  # computed from the face instead
    assert sum("/World/Quad" in w and "normals has 7 values for faceVarying interpolation, expected 4" in w for w in warnings) == 1


def test_zero_scale_mesh_is_not_drawn(tmp_path, gl, caplog):
    def edit(stage):
        _quad(stage, "/World/Flat").AddScaleOp().Set(Gf.Vec3f(0, 0, 0))

    scene, warnings = _render(tmp_path, edit, caplog)
    assert "/World/Flat" not in [m.path for m in scene.meshes]
    assert sum("/World/Flat" in w and "singular" in w for w in warnings) == 1


def test_cofactors_are_np_cross_bit_for_bit_and_a_batch_is_each_alone():
    """The cofactor rows are ``np.cross``'s numbers (signed zeros, infinities and NaNs included), and
    ``normal_matrices`` of a batch (invertible or not) gives each matrix's ``normal_matrix`` bytes."""
    from passkit.core.scene.transforms import cofactors, normal_matrices

    rng = np.random.default_rng(9)
    worlds = rng.standard_normal((600, 4, 4)) * rng.choice([1e-120, 1e-5, 1.0, 1e5, 1e100], (600, 1, 1))
    worlds[::3] = np.round(worlds[::3])
    worlds[::7, 1, :3] = -0.0
    worlds[::11, :3, 2] = 0.0  # rank 2
    worlds[::13, 0, 0] = np.inf
    worlds[::17, 2, 1] = np.nan
    worlds[::19] = -0.0  # every entry a negative zero
    a = worlds[:, :3, :3]
    with np.errstate(all="ignore"):
        by_numpy = np.stack([np.cross(a[:, 1], a[:, 2]), np.cross(a[:, 2], a[:, 0]), np.cross(a[:, 0], a[:, 1])], axis=1)
        np.testing.assert_array_equal(cofactors(a).view(np.uint64), by_numpy.view(np.uint64))
        invertible = rng.standard_normal((50, 4, 4)) * 3.0
        for batch in (worlds, worlds[1::3], invertible):  # singular and non-finite rows among them, and none
            np.testing.assert_array_equal(normal_matrices(batch).view(np.uint64), np.array([normal_matrix(w) for w in batch]).view(np.uint64))
    # invertible: the cofactors over the determinant, each computed as np.cross and einsum compute them
    b = invertible[:, :3, :3]
    cof = np.stack([np.cross(b[:, 1], b[:, 2]), np.cross(b[:, 2], b[:, 0]), np.cross(b[:, 0], b[:, 1])], axis=1)
    by_numpy = cof / np.einsum("nj,nj->n", b[:, 0], cof[:, 0])[:, None, None]
    np.testing.assert_array_equal(normal_matrices(invertible).view(np.uint64), by_numpy.view(np.uint64))
    np.testing.assert_allclose(normal_matrices(invertible), np.linalg.inv(b).transpose(0, 2, 1), rtol=1e-9)


def test_normal_matrix_inverse_transpose_or_the_flattening_planes_normal():
    np.testing.assert_array_equal(normal_matrix(np.diag([0.0, 0.0, 0.0, 1.0])), np.zeros((3, 3)))  # a point
    np.testing.assert_array_equal(normal_matrix(np.diag([3.0, 0.0, 0.0, 1.0])), np.zeros((3, 3)))  # a line
    np.testing.assert_allclose(normal_matrix(np.diag([2.0, 4.0, 0.5, 1.0])), np.diag([0.5, 0.25, 2.0]))
    shear = np.eye(4)
    shear[0, 1] = 2.0  # x += 2y
    np.testing.assert_allclose(normal_matrix(shear), np.linalg.inv(shear[:3, :3]).T)
    # rank 2, flattened onto z = 0: every normal with a z component goes to +-z (cofactor, largest entry 1)
    np.testing.assert_allclose(normal_matrix(np.diag([2.0, 4.0, 0.0, 1.0])), np.diag([0.0, 0.0, 1.0]))
    # weird_matrix_transform.usda's rows (USD row vectors; this is its column-vector transpose): rank 2, the
    # plane spanned by its columns; normal matrix rows are multiples of that plane's normal (1, -2, 1)
    weird = np.array([[1, 2, 3, 4], [5, 6, 7, 8], [9, 10, 11, 12], [13, 14, 15, 1]], np.float64).T
    n = normal_matrix(weird)
    assert np.abs(n).max() == pytest.approx(1.0)
    plane = np.array([1.0, -2.0, 1.0]) / np.sqrt(6.0)
    for column in n.T:  # the image of each axis normal
        assert np.linalg.norm(np.cross(column, plane)) < 1e-9
    assert np.linalg.matrix_rank(n) == 1


def test_sheared_flat_mesh_is_drawn_with_the_planes_normal(tmp_path, gl, caplog):
    """A scale of zero along one axis (rank 2) leaves a surface: drawn (as Storm draws it), lit by the plane's normal."""
    def edit(stage):
        _quad(stage, "/World/Flat").AddScaleOp().Set(Gf.Vec3f(1, 0, 1))

    scene, warnings = _render(tmp_path, edit, caplog)
    flat = next(m for m in scene.meshes if m.path == "/World/Flat")
    np.testing.assert_allclose(np.abs(normal_matrix(flat.world) @ [0, 1, 0]), [0, 1, 0])
    assert not [w for w in warnings if "/World/Flat" in w]


NO_GL = """
import sys, moderngl
def no_context(*args, **kwargs):
    raise RuntimeError("eglGetDisplay failed: no EGL vendor library")
moderngl.create_standalone_context = no_context
from passkit.cli import main
raise SystemExit(main(sys.argv[1:]))
"""


@pytest.mark.slow
def test_without_gl_render_exits_3_in_one_line_and_gl_free_commands_work(tmp_path):
    """Context creation failing (as on a machine without Mesa's EGL): commands that draw exit 3 naming what to
    install, and leave no file; check, graph, profiles and passes need no GL and still work."""
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]

    def cli(*args):
        return subprocess.run([sys.executable, "-c", NO_GL, *map(str, args)], capture_output=True, text=True, timeout=300, check=False)

    stage = root / "stages" / "basic.usda"
    out = tmp_path / "out.png"
    for args in (("render", stage, "-o", out), ("bench", stage, "--frames", 1)):
        proc = cli(*args)
        assert proc.returncode == 3, (args, proc.stderr)
        lines = proc.stderr.splitlines()
        assert len(lines) == 1 and lines[0].startswith("passkit: error: cannot create a headless EGL OpenGL context"), proc.stderr
        assert "no EGL vendor library" in lines[0] and "libegl1 libgl1-mesa-dri" in lines[0]
    assert not out.exists()
    for args in (("check", stage), ("graph", stage), ("profiles",), ("passes",)):
        proc = cli(*args)
        assert proc.returncode == 0, (args, proc.stderr)


def test_out_of_range_falloff_and_range_are_read_within_bounds(tmp_path, gl, caplog):
    from pxr import Sdf

    def edit(stage):
        light = UsdLux.SphereLight.Define(stage, "/World/Odd").GetPrim()
        light.CreateAttribute("passkit:falloffExponent", Sdf.ValueTypeNames.Float).Set(float("-inf"))
        light.CreateAttribute("passkit:range", Sdf.ValueTypeNames.Float).Set(1e38)

    scene, warnings = _render(tmp_path, edit, caplog)  # finite pixels: pow(x, -inf) no longer reaches the shader
    odd = next(li for li in scene.lights if li.path == "/World/Odd")
    assert odd.falloff_exponent == 0.0 and odd.range == pytest.approx(1e5)
    assert any("/World/Odd" in w and "falloffExponent" in w for w in warnings)
    assert any("/World/Odd" in w and "passkit:range" in w for w in warnings)


def test_a_camera_with_an_infinite_focal_length_is_refused_naming_it(tmp_path, gl):
    from passkit import PasskitError

    stage_path = y_up_stage(tmp_path, "")
    stage = Usd.Stage.Open(str(stage_path))
    UsdGeom.Camera(stage.GetPrimAtPath("/Cam")).CreateFocalLengthAttr(float("inf"))
    stage.GetRootLayer().Save()
    session = Session(str(stage_path), str(tiny_profile(tmp_path)), "forward", camera="/Cam")
    try:
        with pytest.raises(PasskitError, match=r"camera /Cam: focalLength, apertures and aperture offsets must be finite"):
            session.scene_at(session.default_time())
    finally:
        session.close()


def test_a_value_openusd_cannot_read_is_one_line_naming_the_file(tmp_path, gl, monkeypatch, capsys):
    """OpenUSD raising while a value is read mid-render (what a damaged .usdc does, e.g. fuzz case 589 of seed 1:
    "Failed to decompress data") is one error line naming the file, exit 2, no image."""
    from pxr import Tf

    import passkit.core.renderer as renderer
    from passkit.cli import main

    def damaged(*args, **kwargs):
        Tf.RaiseRuntimeError("Corrupt asset: exception thrown unpacking a value")

    monkeypatch.setattr(renderer.Session, "scene_at", damaged)
    stage = y_up_stage(tmp_path, "")
    out = tmp_path / "out.png"
    assert main(["render", str(stage), "-o", str(out), "--profile", str(tiny_profile(tmp_path))]) == 2
    lines = capsys.readouterr().err.splitlines()
    errors = [ln for ln in lines if ln.startswith("passkit: error:")]
    assert len(errors) == 1 and errors[0].startswith(f"passkit: error: {stage}: OpenUSD could not read it: "), lines
    assert errors[0].endswith("Corrupt asset: exception thrown unpacking a value") and "Traceback" not in "\n".join(lines)
    assert not out.exists()
