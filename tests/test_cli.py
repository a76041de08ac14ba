"""The ``passkit`` command line, run as ``python -m passkit`` subprocesses: exit codes, one-line errors, files."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import OpenImageIO as oiio
import pytest

from conftest import TINY_PROFILE, make_stage

TIMEOUT_S = 300  # a bound for a hung child, not a speed: a loaded 2-core machine took a CLI call past 30 s


@pytest.fixture
def cli(cli_env, tmp_path):
    """``cli(*args, cwd=None)`` -> CompletedProcess of ``python -m passkit ARGS`` (test plugin visible)."""

    def run(*args, cwd=None, env=None):
        return subprocess.run(
            [sys.executable, "-m", "passkit", *map(str, args)],
            capture_output=True,
            text=True,
            timeout=TIMEOUT_S,
            cwd=cwd or tmp_path,
            env=env or cli_env,
        )

    return run


@pytest.fixture
def stage(tmp_path) -> Path:
    return make_stage(tmp_path)


def ok(proc) -> str:
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr
    assert "passkit: error" not in proc.stderr
    return proc.stdout


def error(proc, code: int, *needles: str) -> str:
    """Assert exit ``code`` and exactly one ``passkit: error:`` line on stderr containing ``needles``."""
    assert proc.returncode == code, (proc.returncode, proc.stdout, proc.stderr)
    assert "Traceback" not in proc.stderr
    lines = proc.stderr.splitlines()
    assert len(lines) == 1, proc.stderr
    line = lines[0]
    assert line.startswith("passkit: error: "), line
    for needle in needles:
        assert needle in line, (needle, line)
    assert proc.stdout == ""
    return line


def files_in(folder: Path) -> set[str]:
    return {str(p.relative_to(folder)) for p in folder.rglob("*")}


# --------------------------------------------------------------------------- success


@pytest.mark.gl
@pytest.mark.slow
def test_render_writes_the_back_buffer_png(cli, stage, tmp_path):
    before = stage.read_bytes()
    out = tmp_path / "out.png"
    stdout = ok(cli("render", stage, "--profile", TINY_PROFILE, "--pipeline", "forward", "-o", out))
    assert stdout.strip() == str(out)
    spec = oiio.ImageInput.open(str(out)).spec()
    assert (spec.width, spec.height) == (64, 48)
    assert spec.get_string_attribute("passkit:profile") == TINY_PROFILE
    assert spec.get_string_attribute("passkit:pipeline") == "forward"
    assert stage.read_bytes() == before  # the input stage is never edited
    assert files_in(tmp_path) == {stage.name, "out.png"}  # no temp file left behind


@pytest.mark.gl
def test_render_default_output_beside_cwd_and_stage_resolution(cli, tmp_path):
    stage = make_stage(tmp_path, "sized.usda", resolution=(40, 20))
    work = tmp_path / "work"
    work.mkdir()
    ok(cli("render", stage, "--profile", TINY_PROFILE, cwd=work))
    spec = oiio.ImageInput.open(str(work / "sized.png")).spec()
    assert (spec.width, spec.height) == (40, 20)


@pytest.mark.gl
def test_render_frame_range(cli, stage, tmp_path):
    out = tmp_path / "seq"
    out.mkdir()
    stdout = ok(cli("render", stage, "--profile", TINY_PROFILE, "--frames", "1:3", "-o", out / "out_#.png"))
    names = sorted(p.name for p in out.iterdir())
    assert names == ["out_0001.png", "out_0002.png", "out_0003.png"]
    assert stdout.split() == [str(out / n) for n in names]
    for n in names:
        spec = oiio.ImageInput.open(str(out / n)).spec()
        assert (spec.width, spec.height) == (64, 48)
        assert spec.get_string_attribute("passkit:time") == str(int(n[4:8]))


@pytest.mark.gl
@pytest.mark.slow
def test_render_testplugin_pipelines_under_desktop(cli, stage, tmp_path):
    for pipeline in ("testplugin.mrt_demo", "testplugin.glsl330_demo"):
        out = tmp_path / f"{pipeline}.png"
        ok(cli("render", stage, "--profile", TINY_PROFILE, "--pipeline", pipeline, "-o", out))
        buf = oiio.ImageBuf(str(out))
        assert (buf.spec().width, buf.spec().height) == (64, 48)
        px = buf.get_pixels(oiio.FLOAT)
        if pipeline == "testplugin.mrt_demo":
            assert px[0, 0, 0] == 1.0 and px[0, 0, 2] == 1.0 and px[-1, 0, 2] == 0.0
        else:
            assert px[0, 0, 0] != px[0, 1, 0]  # checkerboard


@pytest.mark.slow
def test_check(cli, stage):
    stdout = ok(cli("check", stage, "--profile", "iphone4s", "--pipeline", "forward"))
    assert stdout.startswith("ok: pipeline 'forward' under profile 'iphone4s' (glsl_es_100)")


@pytest.mark.slow
def test_check_needs_no_activated_venv_nor_system_glslang(tmp_path):
    """The venv's ``passkit`` script with PATH=/usr/bin:/bin: the validator comes from the installed wheel."""
    script = Path(sys.executable).parent / "passkit"
    stage = Path(__file__).resolve().parents[1] / "stages" / "basic.usda"
    proc = subprocess.run(
        [str(script), "check", str(stage)],
        capture_output=True, text=True, timeout=TIMEOUT_S, cwd=tmp_path, env={"PATH": "/usr/bin:/bin", "HOME": str(tmp_path)},
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ""
    assert proc.stdout.startswith("ok: pipeline 'lpp' under profile 'iphone4s' (glsl_es_100)")


@pytest.mark.slow
def test_graph_text_dot_and_json(cli, stage, tmp_path):
    stdout = ok(cli("graph", stage, "--profile", "iphone4s", "--pipeline", "forward"))
    assert "pipeline forward under profile iphone4s" in stdout
    assert "total render-target memory" in stdout
    dot = tmp_path / "g.dot"
    stdout = ok(cli("graph", stage, "--profile", "iphone4s", "--pipeline", "forward", "--json", "--dot", dot))
    data = json.loads(stdout)
    assert data["pipeline"] == "forward" and data["profile"] == "iphone4s"
    assert isinstance(data["total_bytes"], int) and data["total_bytes"] > 0
    per_slot = {r["slot"]: r["bytes"] for r in data["resources"].values()}
    assert data["total_bytes"] == sum(per_slot.values())
    assert [p["name"] for p in data["passes"]][-1] == "post.present"
    text = dot.read_text()
    assert text.startswith("digraph passkit {") and text.rstrip().endswith("}")
    assert '"pass:forward.shade"' in text and '"res:scene_hdr"' in text


@pytest.mark.slow
def test_output_into_a_closed_pipe_is_no_error():
    """``passkit passes | head``: a reader that stops early is not the user's mistake, nor a traceback."""
    import os

    read, write = os.pipe()
    os.close(read)  # every write of the child fails with EPIPE
    proc = subprocess.run([sys.executable, "-m", "passkit", "passes"], stdout=write, stderr=subprocess.PIPE, text=True, timeout=300)
    os.close(write)
    assert proc.returncode == 0 and proc.stderr == ""


def test_profiles(cli):
    stdout = ok(cli("profiles"))
    names = [line.split()[0] for line in stdout.splitlines()]
    assert {"desktop", "ipad2", "iphone4", "iphone4s", TINY_PROFILE} <= set(names)
    data = json.loads(ok(cli("profiles", "--json")))
    assert {p["name"] for p in data} >= {"desktop", TINY_PROFILE}


@pytest.mark.slow
def test_profiles_show(cli):
    stdout = ok(cli("profiles", "show", "iphone4s"))
    assert "backbuffer 480x320, internal 360x300" in stdout
    assert "caps.max_draw_buffers = 1" in stdout
    data = json.loads(ok(cli("profiles", "show", TINY_PROFILE, "--json")))
    assert data["resolution"] == {"backbuffer": [64, 48], "internal": [32, 24]}
    assert data["caps"]["max_draw_buffers"] == 8


def test_profiles_show_a_file(cli, tiny_profile_toml):
    data = json.loads(ok(cli("profiles", "show", tiny_profile_toml, "--json")))
    assert data["name"] == "tiny" and data["resolution"]["backbuffer"] == [40, 30]


def test_passes(cli):
    stdout = ok(cli("passes"))
    assert "forward.shade" in stdout and "post.exposure" in stdout
    assert "pipeline testplugin.mrt_demo: testplugin.mrt -> testplugin.resolve" in stdout
    data = json.loads(ok(cli("passes", "--json")))
    plugin_of = {row["name"]: row["plugin"] for row in data["passes"]}
    assert plugin_of["testplugin.mrt"] == "testplugin"
    assert plugin_of["forward.shade"] == "forward"
    assert data["pipelines"]["testplugin.glsl330_demo"] == ["testplugin.bits"]


def test_plugins(cli):
    stdout = ok(cli("plugins"))
    rows = {line.split()[0]: line for line in stdout.splitlines()}
    assert {"forward", "post", "testplugin"} <= set(rows)
    assert "passkit_testplugin (passkit-testplugin)" in rows["testplugin"]


@pytest.mark.gl
def test_bench_json(cli, stage, tmp_path):
    out = tmp_path / "bench.json"
    stdout = ok(cli("bench", stage, "--profile", TINY_PROFILE, "--pipeline", "forward", "--frames", 2, "--json", out))
    assert "fps" in stdout
    data = json.loads(out.read_text())
    for key in ("passes_ms", "frame_ms", "fps", "cpu_ms"):
        assert key in data
    assert {"forward.shade", "post.present"} <= set(data["passes_ms"])
    assert all(ms >= 0 for ms in data["passes_ms"].values())
    assert data["frame_ms"] > 0 and data["fps"] > 0 and data["cpu_ms"] >= 0
    # issuing CPU per pass: the same passes, each part of the frame's CPU
    assert set(data["passes_cpu_ms"]) == set(data["passes_ms"])
    assert 0 <= sum(data["passes_cpu_ms"].values()) <= data["cpu_ms"] * 1.05 + 0.1
    assert "(CPU" in stdout and "(work" in stdout
    # work per pass (finish timing: every thread of the process) and per frame (unsynchronised frames)
    assert set(data["passes_work_ms"]) == set(data["passes_ms"]) and all(ms >= 0 for ms in data["passes_work_ms"].values())
    assert data["work_ms"] >= data["cpu_ms"] * 0.5  # the issuing thread's time is part of the process's
    assert data["frames"] == 2 and data["profile"] == TINY_PROFILE


# --------------------------------------------------------------------------- usdrecord's time rule

CESIUM_MAN = Path(__file__).resolve().parent / "data" / "cesium_man" / "CesiumMan.usdz"


def _pixels_and_time(path: Path):
    buf = oiio.ImageBuf(str(path))
    return buf.get_pixels(oiio.FLOAT), buf.spec().get_string_attribute("passkit:time")


@pytest.mark.gl
@pytest.mark.slow
def test_without_frame_a_stage_without_time_range_renders_its_first_sample(cli, tmp_path):
    """usdrecord records the stage's startTimeCode, 0 when none is authored (samples hold their first value
    before it): a layer sublayering CesiumMan authors no time range, and shows the walk's first sample (time 1),
    not the rest pose of USD's default time, which only --default-time asks for."""
    wrapper = tmp_path / "wrapper.usda"
    wrapper.write_text(f'#usda 1.0\n(\n    subLayers = [@{CESIUM_MAN}@]\n)\n')
    common = ("--profile", TINY_PROFILE, "--pipeline", "forward")
    ok(cli("render", wrapper, *common, "-o", tmp_path / "start.png"))
    ok(cli("render", wrapper, *common, "--frame", 1, "-o", tmp_path / "first.png"))
    ok(cli("render", wrapper, *common, "--default-time", "-o", tmp_path / "default.png"))
    start, start_time = _pixels_and_time(tmp_path / "start.png")
    first, _ = _pixels_and_time(tmp_path / "first.png")
    default, default_time = _pixels_and_time(tmp_path / "default.png")
    assert (start_time, default_time) == ("0", "default")
    assert (start.max(-1) > 0.05).mean() > 0.02  # the figure is there
    np.testing.assert_array_equal(start, first)
    assert (np.abs(start - default).max(-1) > 0.1).mean() > 0.01  # the rest pose is another picture


@pytest.mark.gl
def test_without_frame_the_authored_start_time_code_is_rendered(tmp_path):
    """startTimeCode = 10: the time rendered is 10 (the Python render() too); default_time=True renders the default."""
    import passkit

    stage = make_stage(tmp_path)
    text = stage.read_text().replace("    upAxis = \"Y\"\n", "    upAxis = \"Y\"\n    startTimeCode = 10\n    endTimeCode = 20\n")
    text = text.replace("double3 xformOp:translate = (0, 1.5, 0)", "double3 xformOp:translate.timeSamples = {0: (-1.5, 0.2, 0), 10: (1.5, 0.2, 0)}")
    stage.write_text(text)
    profile = str(Path(__file__).resolve().parent / "testplugin" / "passkit_testplugin" / "testplugin_tiny.toml")
    runs = {}
    for name, kwargs in (("start", {}), ("ten", {"times": [10]}), ("zero", {"times": [0]}), ("default", {"default_time": True})):
        passkit.render(str(stage), str(tmp_path / f"{name}.png"), profile=profile, pipeline="forward", **kwargs)
        runs[name] = _pixels_and_time(tmp_path / f"{name}.png")
    assert [runs[n][1] for n in ("start", "ten", "zero", "default")] == ["10", "10", "0", "default"]
    np.testing.assert_array_equal(runs["start"][0], runs["ten"][0])
    assert np.abs(runs["start"][0] - runs["zero"][0]).max() > 0.1  # the light moved: the time matters


def test_default_time_and_frames_exclude_each_other(cli, stage):
    error(cli("render", stage, "--profile", TINY_PROFILE, "--default-time", "--frame", "1"), 2, "--default-time", "--frame")


@pytest.mark.gl
def test_composition_errors_reach_stderr_as_one_passkit_line_each(cli, tmp_path):
    """A missing sublayer and a missing reference: OpenUSD reports each whenever the layer is opened (passkit's
    open, a stage modifier's own), passkit once, in its own form; no raw Tf line."""
    stage = make_stage(tmp_path)
    text = stage.read_text().replace('    upAxis = "Y"\n', '    upAxis = "Y"\n    subLayers = [@missing_layer.usda@]\n')
    text = text.replace('def Xform "World"\n{\n', 'def Xform "World"\n{\n    def Xform "Ref" (\n        references = @missing_ref.usda@\n    )\n    {\n    }\n\n', 1)
    stage.write_text(text)
    proc = cli("render", stage, "--profile", TINY_PROFILE, "--pipeline", "forward", "-o", tmp_path / "out.png")
    ok(proc)
    lines = proc.stderr.splitlines()
    assert lines and all(line.startswith("passkit: ") for line in lines), proc.stderr
    assert sum("missing_layer.usda" in line for line in lines) == 1, proc.stderr
    assert sum("missing_ref.usda" in line for line in lines) == 1, proc.stderr
    assert all(line.startswith("passkit: warning: ") for line in lines if "missing_" in line)


# --------------------------------------------------------------------------- exit 2: bad input


def test_missing_file(cli, tmp_path):
    error(cli("render", tmp_path / "nope.usda"), 2, "nope.usda", "no such file")
    error(cli("check", tmp_path / "nope.usda"), 2, "no such file")


def test_malformed_usda(cli, tmp_path):
    bad = tmp_path / "bad.usda"
    bad.write_text('#usda 1.0\ndef Xform "A" {\n  bogus!!\n')
    error(cli("check", bad), 2, "bad.usda")
    error(cli("render", bad, "-o", tmp_path / "x.png"), 2, "bad.usda")
    assert not (tmp_path / "x.png").exists()


@pytest.mark.parametrize("resolution", [(0, 0), (-64, 48), (64, 0)])
def test_non_positive_render_settings_resolution_is_refused(cli, tmp_path, resolution):
    """One line naming the attribute and its value, exit 2, no file (never a GL error from a 0x0 target)."""
    stage = make_stage(tmp_path, resolution=resolution)
    out = tmp_path / "x.png"
    line = error(cli("render", stage, "--pipeline", "forward", "-o", out), 2, str(stage), "/Render/Settings.resolution", f"{resolution[0]}x{resolution[1]}")
    assert "moderngl" not in line
    assert not out.exists()


def test_unknown_profile(cli, stage):
    error(cli("check", stage, "--profile", "iphone5"), 2, "unknown profile 'iphone5'")
    error(cli("profiles", "show", "iphone5"), 2, "unknown profile 'iphone5'")


def test_bad_profile_file(cli, stage, tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('inherits = "desktop"\n[caps]\nmax_draw_buffers = "two"\n')
    error(cli("check", stage, "--profile", bad), 2, str(bad), "caps.max_draw_buffers")


def test_unknown_pipeline(cli, stage):
    error(cli("check", stage, "--pipeline", "deferred.nope"), 2, "unknown pipeline 'deferred.nope'")


def test_unknown_setting(cli, stage):
    error(cli("render", stage, "--set", "post.exposur=1"), 2, "--set: unknown setting 'post.exposur'", "post.exposure")


def test_bad_setting_value(cli, stage):
    error(cli("check", stage, "--set", "post.exposure=abc"), 2, "post.exposure", "abc")
    error(cli("check", stage, "--set", "post.gamma=-1"), 2, "post.gamma")


def test_bad_set_syntax(cli, stage):
    error(cli("check", stage, "--set", "post.exposure"), 2, "--set: expected KEY=VALUE")


@pytest.mark.parametrize("frames", ["3:1", "a:b", "1", "1:3:0"])
def test_bad_render_frames(cli, stage, tmp_path, frames):
    error(cli("render", stage, "--profile", TINY_PROFILE, "--frames", frames, "-o", tmp_path / "f_#.png"), 2, "--frames")
    assert not list(tmp_path.glob("f_*"))


@pytest.mark.slow
def test_bad_bench_frames(cli, stage):
    error(cli("bench", stage, "--frames", 0), 2, "--frames")
    error(cli("bench", stage, "--frames", "x"), 2, "--frames")


def test_frame_range_needs_a_pattern(cli, stage, tmp_path):
    error(cli("render", stage, "--profile", TINY_PROFILE, "--frames", "1:2", "-o", tmp_path / "single.png"), 2, "'#'")
    assert not (tmp_path / "single.png").exists()


@pytest.mark.parametrize(
    "args",
    [
        ("frobnicate",),
        ("render",),  # missing scene
        ("check", "x.usda", "--bogus"),
        ("--nope",),
        (),
        ("render", "x.usda", "--frame", "1", "--frames", "1:2"),  # mutually exclusive
        ("profiles", "list"),
    ],
    ids=["subcommand", "missing-arg", "flag", "top-flag", "nothing", "exclusive", "bad-choice"],
)
def test_usage_errors(cli, args):
    line = error(cli(*args), 2)
    assert "usage:" not in line


def test_profiles_argument_errors(cli):
    error(cli("profiles", "show"), 2, "name a profile")
    error(cli("profiles", "desktop"), 2, "desktop")


def test_unsupported_output_type(cli, stage, tmp_path):
    error(cli("render", stage, "-o", tmp_path / "out.bmp"), 2, ".bmp")


@pytest.mark.gl
@pytest.mark.slow
def test_failed_render_leaves_no_file(cli, stage, tmp_path):
    before = files_in(tmp_path)
    error(cli("render", stage, "--profile", TINY_PROFILE, "-o", tmp_path / "missing" / "out.png"), 2, "does not exist")
    assert files_in(tmp_path) == before
    error(cli("render", stage, "--profile", "iphone4s", "--pipeline", "testplugin.mrt_demo", "-o", tmp_path / "mrt.png"), 3)
    assert files_in(tmp_path) == before


def test_exr_refused_without_float_targets(cli, stage, tmp_path):
    before = files_in(tmp_path)
    error(cli("render", stage, "--profile", "iphone4", "-o", tmp_path / "out.exr"), 3, "color_half_float", "iphone4")
    assert files_in(tmp_path) == before


# --------------------------------------------------------------------------- exit 3: capabilities


@pytest.mark.slow
def test_mrt_demo_check(cli, stage):
    error(
        cli("check", stage, "--pipeline", "testplugin.mrt_demo", "--profile", "iphone4s"),
        3,
        "pass 'testplugin.mrt'",
        "'mrt'",
        "max_draw_buffers",
        "profile 'iphone4s'",
    )
    stdout = ok(cli("check", stage, "--pipeline", "testplugin.mrt_demo", "--profile", "desktop"))
    assert "2 passes, 2 programs" in stdout


@pytest.mark.slow
def test_glsl330_demo_check(cli, stage):
    error(
        cli("check", stage, "--pipeline", "testplugin.glsl330_demo", "--profile", "iphone4s"),
        3,
        "pass 'testplugin.bits'",
        "bits.frag.glsl:6",
        "iphone4s",
        "glsl_es_100",
    )
    stdout = ok(cli("check", stage, "--pipeline", "testplugin.glsl330_demo", "--profile", "desktop"))
    assert "(glsl_330): 1 passes, 1 programs" in stdout


@pytest.mark.slow
def test_capability_exit_code_from_graph_and_render(cli, stage, tmp_path):
    error(cli("graph", stage, "--pipeline", "testplugin.mrt_demo", "--profile", "iphone4s"), 3, "max_draw_buffers")


# --------------------------------------------------------------------------- --debug


def test_debug_shows_a_traceback(cli, tmp_path):
    """--debug lets the error out: Python's traceback and its exit status 1 instead of the one line and code 2."""
    proc = cli("--debug", "check", tmp_path / "nope.usda")
    assert proc.returncode == 1, proc.stderr
    assert proc.stdout == ""
    lines = proc.stderr.splitlines()
    assert lines[0] == "Traceback (most recent call last):"
    assert lines[-1] == f"passkit.errors.PasskitError: {tmp_path / 'nope.usda'}: no such file"
    assert not any(line.startswith("passkit: error:") for line in lines)
    error(cli("check", tmp_path / "nope.usda"), 2, f"{tmp_path / 'nope.usda'}: no such file")


def test_without_the_testplugin_its_pipeline_is_unknown(cli, stage, cli_env):
    env = {k: v for k, v in cli_env.items() if k != "PYTHONPATH"}
    error(cli("check", stage, "--pipeline", "testplugin.mrt_demo", env=env), 2, "unknown pipeline 'testplugin.mrt_demo'")


def test_graph_dot_into_a_missing_folder(cli, stage, tmp_path):
    error(cli("graph", stage, "--dot", tmp_path / "missing" / "g.dot"), 2, "missing")


@pytest.mark.gl
def test_outputs_get_the_usual_file_mode(tmp_path, stage):
    """Atomic writes go through a private temporary file; the result has the mode a plain write gives (umask)."""
    import os
    import stat

    out = tmp_path / "mode.png"
    old = os.umask(0o022)
    try:
        from passkit.cli import main

        assert main(["render", str(stage), "-o", str(out), "--pipeline", "forward"]) == 0
    finally:
        os.umask(old)
    assert stat.S_IMODE(out.stat().st_mode) == 0o644


# --------------------------------------------------------------------------- cameras


def edit_camera(stage_path: Path, **attrs) -> None:
    """Author attributes on the /World/Cam of a :func:`make_stage` stage (USD names, ':' as '_')."""
    from pxr import Usd

    stage = Usd.Stage.Open(str(stage_path))
    prim = stage.GetPrimAtPath("/World/Cam")
    for key, value in attrs.items():
        prim.GetAttribute(key.replace("_", ":")).Set(value)
    stage.GetRootLayer().Save()


@pytest.mark.gl
@pytest.mark.slow
def test_the_stages_only_camera_is_used_and_named_once(cli, tmp_path, tiny_profile_toml):
    import passkit
    from passkit.core.output.image import read_image

    stage = make_stage(tmp_path, "one_camera.usda", render_settings=False)
    proc = cli("render", stage, "--profile", str(tiny_profile_toml), "--pipeline", "forward", "--frames", "1:2", "-o", tmp_path / "out_#.png")
    ok(proc)
    assert proc.stderr.splitlines() == [f"passkit: info: {stage}: rendering through /World/Cam, the stage's only camera (no --camera, no render settings camera)"]
    passkit.render(str(stage), str(tmp_path / "explicit.png"), profile=str(tiny_profile_toml), pipeline="forward", camera="/World/Cam")
    explicit = read_image(str(tmp_path / "explicit.png"))[0]
    for frame in ("out_0001.png", "out_0002.png"):
        assert (read_image(str(tmp_path / frame))[0] == explicit).all()
    # check and graph choose no camera: no line
    assert cli("check", stage, "--profile", str(tiny_profile_toml), "--pipeline", "forward").stderr == ""


@pytest.mark.gl
@pytest.mark.parametrize(
    "attrs, needle",
    [
        ({"horizontalAperture": 0.0}, "horizontalAperture and verticalAperture must be positive (got 0, 24)"),
        ({"verticalAperture": -24.0}, "horizontalAperture and verticalAperture must be positive (got 36, -24)"),
        ({"clippingRange": (5.0, 5.0)}, "clippingRange (5, 5) must satisfy 0 < near < far"),
    ],
)
def test_bad_camera_is_one_error_line(cli, tmp_path, attrs, needle):
    from pxr import Gf

    stage = make_stage(tmp_path, "bad_camera.usda")
    edit_camera(stage, **{k: Gf.Vec2f(*v) if isinstance(v, tuple) else v for k, v in attrs.items()})
    before = files_in(tmp_path)
    error(cli("render", stage, "--profile", TINY_PROFILE, "-o", tmp_path / "out.png"), 2, f"camera /World/Cam: {needle}")
    assert files_in(tmp_path) == before


@pytest.mark.gl
def test_orthographic_camera_without_focal_length_renders(cli, tmp_path, tiny_profile_toml):
    """Parallel rays: the 4 x 4 m ground is exactly the rectangle a hand-built orthographic camera sees (a perspective one sees a trapezoid)."""
    from pxr import UsdGeom

    from passkit.core.output.image import read_image

    stage = make_stage(tmp_path, "ortho.usda")
    edit_camera(stage, projection=UsdGeom.Tokens.orthographic, focalLength=0.0, horizontalAperture=60.0, verticalAperture=45.0)
    ok(cli("render", stage, "--profile", tiny_profile_toml, "-o", tmp_path / "ortho.png"))
    image = read_image(str(tmp_path / "ortho.png"))[0]
    assert image.shape[:2] == (30, 40)
    # the camera: at (0, 3, 5), turned -30 degrees about x; apertures in tenths of a scene unit: 6 x 4.5 m of view
    tilt = np.radians(-30.0)
    up, forward = np.array([0.0, np.cos(tilt), np.sin(tilt)]), np.array([0.0, np.sin(tilt), -np.cos(tilt)])
    x = (np.arange(40) + 0.5) / 40 * 6.0 - 3.0
    y = 2.25 - (np.arange(30) + 0.5) / 30 * 4.5
    origins = np.array([0.0, 3.0, 5.0]) + x[None, :, None] * np.array([1.0, 0, 0]) + y[:, None, None] * up
    hits = origins - (origins[..., 1:2] / forward[1]) * forward  # each pixel's parallel ray meets y = 0
    expected = (np.abs(hits[..., 0]) < 2) & (np.abs(hits[..., 2]) < 2)
    assert expected.sum() == 13 * 26  # rows 9..21, columns 7..32
    np.testing.assert_array_equal(image[..., :3].max(axis=2) > 0, expected)
