"""passkit.stage: opening stages, render settings, up axis and units."""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import pytest

from passkit.core.scene.stage_file import open_stage, read_render_settings

from passkit.stage import stage_up_axis_matrix
from passkit.errors import PasskitError

DATA = Path(__file__).parent / "data"


def _write(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_missing_file_names_the_file(tmp_path):
    path = tmp_path / "nope.usda"
    with pytest.raises(PasskitError) as err:
        open_stage(path)
    assert str(path) in str(err.value)
    assert "\n" not in str(err.value)


def test_malformed_usda_names_the_file(tmp_path):
    path = _write(tmp_path, "bad.usda", '#usda 1.0\ndef Xform "A" {\n  this is not usda\n')
    with pytest.raises(PasskitError) as err:
        open_stage(path)
    msg = str(err.value)
    assert str(path) in msg and "\n" not in msg


def test_garbage_usdc_names_the_file(tmp_path):
    path = tmp_path / "bad.usdc"
    path.write_bytes(b"definitely not a crate file")
    with pytest.raises(PasskitError, match="bad.usdc"):
        open_stage(path)


def test_not_a_usd_extension(tmp_path):
    path = _write(tmp_path, "scene.obj", "v 0 0 0\n")
    with pytest.raises(PasskitError, match="scene.obj"):
        open_stage(path)


def test_directory_is_not_a_file(tmp_path):
    with pytest.raises(PasskitError, match="not a file"):
        open_stage(tmp_path)


def test_opens_usdz_and_leaves_layers_clean():
    stage = open_stage(DATA / "cesium_man" / "CesiumMan.usdz")
    from passkit.core.scene.extract import extract_scene

    extract_scene(stage)
    assert not any(layer.dirty for layer in stage.GetUsedLayers() if layer != stage.GetSessionLayer())


def test_unresolvable_sublayer_warns_and_opens(caplog):
    # upAxis_*.usda sublayer ../../../_common/axis.usda, which does not resolve from tests/data:
    # USD skips the sublayer with a warning, and so does passkit (one passkit warning per problem).
    path = DATA / "upaxis_tests" / "upAxis_Z.usda"
    with caplog.at_level(logging.WARNING, logger="passkit"):
        stage = open_stage(path)
    assert stage is not None
    msgs = [r.getMessage() for r in caplog.records if r.name == "passkit"]
    assert any("sublayer" in m and "axis.usda" in m for m in msgs)


COMPOSITION_ERRORS = """#usda 1.0
(
    subLayers = [@missing_layer.usda@]
)
def Xform "World"
{
    def Cube "C"
    {
    }
    def Xform "R" (
        references = @missing_ref.usda@
    )
    {
    }
}
"""


def test_composition_errors_are_one_warning_each_and_nothing_raw(tmp_path, caplog, capfd):
    """OpenUSD posts each composition error as a Tf warning too (UsdStage::_ReportErrors, at every open of the
    layer): passkit says each once, in its own line, and OpenUSD prints nothing to stderr."""
    path = _write(tmp_path, "broken.usda", COMPOSITION_ERRORS)
    with caplog.at_level(logging.INFO, logger="passkit"):
        open_stage(path)
    err = capfd.readouterr().err
    assert err == ""
    msgs = [r.getMessage() for r in caplog.records if r.name == "passkit"]
    assert len(msgs) == 2, msgs
    assert sum("missing_layer.usda" in m for m in msgs) == 1 and sum("missing_ref.usda" in m for m in msgs) == 1
    assert all(m.startswith(f"{path}: ") and "0x" not in m for m in msgs)


def test_usd_diagnostics_become_passkit_lines_once(caplog, capfd):
    from pxr import Tf

    from passkit.core.scene.stage_file import usd_diagnostics

    seen: set[str] = set()
    with caplog.at_level(logging.INFO, logger="passkit"):
        with usd_diagnostics("scene.usda", seen):
            Tf.Warn("a warning from OpenUSD")
            Tf.Warn("a warning from OpenUSD")
            with usd_diagnostics("scene.usda", seen):  # nested: the inner block reports what came so far
                Tf.Status("a status from OpenUSD")
        with usd_diagnostics("scene.usda", seen):
            Tf.Warn("a warning from OpenUSD")  # given already
    assert capfd.readouterr().err == ""
    records = [(r.levelno, r.getMessage()) for r in caplog.records if r.name == "passkit"]
    assert records == [
        (logging.WARNING, "scene.usda: OpenUSD: a warning from OpenUSD"),
        (logging.INFO, "scene.usda: OpenUSD: a status from OpenUSD"),
    ]
    Tf.Warn("outside any block")  # Tf prints it again once no block runs
    assert "outside any block" in capfd.readouterr().err


RENDER_SETTINGS = """#usda 1.0
(
    renderSettingsPrimPath = "/Render/Second"
)
def Camera "Cam" {}
def Scope "Render"
{
    def RenderSettings "First"
    {
        uniform string passkit:profile = "desktop"
    }
    def RenderSettings "Second"
    {
        rel camera = </Cam>
        uniform int2 resolution = (320, 240)
        uniform string passkit:profile = "iphone4"
        float passkit:post:exposure = 1.5
        bool passkit:forward:shadows = false
        color3f passkit:post:tint = (1, 0.5, 0.25)
        token passkit:post:tonemap = "aces"
        float passkit:post:unauthored
    }
}
"""


def test_render_settings_from_metadata_path(tmp_path):
    stage = open_stage(_write(tmp_path, "rs.usda", RENDER_SETTINGS))
    info = read_render_settings(stage)
    assert info.prim_path == "/Render/Second"
    assert info.profile == "iphone4"
    assert info.resolution == (320, 240)
    assert info.camera == "/Cam"
    assert info.settings == {
        "post.exposure": 1.5,
        "forward.shadows": False,
        "post.tint": (1.0, 0.5, 0.25),
        "post.tonemap": "aces",
    }


def test_render_settings_resolution_must_be_positive(tmp_path):
    path = _write(tmp_path, "zero.usda", RENDER_SETTINGS.replace("(320, 240)", "(320, -1)"))
    with pytest.raises(PasskitError, match=r"/Render/Second\.resolution is 320x-1; .*at least 1"):
        read_render_settings(open_stage(path))


def test_render_settings_first_prim_without_metadata(tmp_path):
    text = RENDER_SETTINGS.replace('renderSettingsPrimPath = "/Render/Second"', "")
    info = read_render_settings(open_stage(_write(tmp_path, "rs.usda", text)))
    assert info.prim_path == "/Render/First"
    assert info.profile == "desktop"
    assert info.resolution is None and info.camera is None and info.settings == {}


def test_render_settings_absent(tmp_path):
    info = read_render_settings(open_stage(_write(tmp_path, "e.usda", '#usda 1.0\ndef Xform "A" {}\n')))
    assert info.prim_path is None and info.profile is None and info.settings == {}


def test_render_settings_bad_metadata_path(tmp_path):
    text = RENDER_SETTINGS.replace("/Render/Second", "/Nowhere")
    with pytest.raises(PasskitError, match="/Nowhere"):
        read_render_settings(open_stage(_write(tmp_path, "rs.usda", text)))


def _axis_stage(tmp_path, axis: str, mpu: float):
    return open_stage(_write(tmp_path, f"a{axis}.usda", f'#usda 1.0\n(\n upAxis = "{axis}"\n metersPerUnit = {mpu}\n)\n'))


def test_up_axis_matrix_z_up_centimetres(tmp_path):
    m = stage_up_axis_matrix(_axis_stage(tmp_path, "Z", 0.01))
    assert np.allclose(m @ [0, 0, 100, 1], [0, 1, 0, 1])  # stage up -> world +Y, 1 m
    assert np.allclose(m @ [100, 0, 0, 1], [1, 0, 0, 1])
    assert np.allclose(m @ [0, 100, 0, 1], [0, 0, -1, 1])
    assert np.linalg.det(m[:3, :3]) > 0  # still right-handed


def test_up_axis_matrix_y_up_metres(tmp_path):
    assert np.allclose(stage_up_axis_matrix(_axis_stage(tmp_path, "Y", 1.0)), np.eye(4))


def test_up_axis_invalid_warns_and_is_y(tmp_path, caplog):
    with caplog.at_level(logging.WARNING, logger="passkit"):
        m = stage_up_axis_matrix(_axis_stage(tmp_path, "X", 1.0))
    assert np.allclose(m, np.eye(4))
    assert any("upAxis" in r.getMessage() for r in caplog.records)
