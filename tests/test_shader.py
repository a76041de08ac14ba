"""passkit.core.shader.dialect: include expansion, line map, dialect translation (330 on EGL, ES 100)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from passkit.core.config.profile import ProfileRegistry
from passkit.core.shader.dialect import CORE_SHADER_DIR, eval_int, load_program
from passkit.core.shader.check import find_glslang
from passkit.errors import CapabilityError, PasskitError

DATA = Path(__file__).parent / "data" / "shaders"


@pytest.fixture(scope="module")
def profiles():
    reg = ProfileRegistry()
    return {name: reg.resolve(name) for name in ("desktop", "iphone4s")}


@pytest.fixture(scope="module")
def ctx():
    moderngl = pytest.importorskip("moderngl")
    context = moderngl.create_standalone_context(backend="egl")
    yield context
    context.release()


def write(folder: Path, files: dict[str, str]) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    for name, text in files.items():
        (folder / name).write_text(text)
    return folder


def line_of(text: str, needle: str) -> int:
    return next(i for i, line in enumerate(text.splitlines(), start=1) if needle in line)


# --------------------------------------------------------------------------- includes and line map


def test_includes_expand_once_with_line_map():
    prog = load_program("basic", "basic", [DATA], {"ENV_SCALE": 0.5})
    unit = prog.fragment
    # common.glsl comes from the shared folder, included by basic.frag and again by tint.glsl: spliced once.
    assert unit.text.count("float luminance(vec3 c)") == 1
    assert [p.name for p in unit.files] == ["basic.frag.glsl", "common.glsl", "tint.glsl"]
    assert unit.files[1].parent == CORE_SHADER_DIR
    assert len(unit.line_map) == len(unit.text.splitlines())
    tint_line = line_of(unit.text, "uniform vec3 u_tint;")
    assert (unit.origin(tint_line)[0].name, unit.origin(tint_line)[1]) == ("tint.glsl", 3)
    main_line = line_of(unit.text, "FRAG_COLOR = vec4(saturate(c), luminance(c));")
    assert (unit.origin(main_line)[0].name, unit.origin(main_line)[1]) == ("basic.frag.glsl", 12)
    # through a translation: the prelude maps to None, the body to the same origin
    tr = prog.translation("fragment", "glsl_es_100", {"max_draw_buffers": 1, "shadow_samplers": True})
    assert tr.origin(1) is None and tr.origin(tr.header_lines) is None
    body_line = line_of(tr.text, "FRAG_COLOR = vec4(saturate(c), luminance(c));")
    assert tr.origin(body_line) == unit.origin(main_line)


def test_pass_folder_comes_before_the_shared_folder(tmp_path):
    own = write(tmp_path / "shaders", {
        "common.glsl": "float luminance(vec3 c) { return c.g; }\n",
        "p.vert.glsl": "ATTRIBUTE vec2 a_position;\nvoid main() { gl_Position = vec4(a_position, 0.0, 1.0); }\n",
        "p.frag.glsl": '#include "common.glsl"\nvoid main() { FRAG_COLOR = vec4(luminance(vec3(1.0))); }\n',
    })
    prog = load_program("p.vert.glsl", "p.frag.glsl", [own])
    assert prog.fragment.files[1] == (own / "common.glsl").resolve()
    assert prog.search_path[-1] == CORE_SHADER_DIR


def test_include_cycle_names_the_files(tmp_path):
    folder = write(tmp_path, {
        "a.glsl": '#include "b.glsl"\n',
        "b.glsl": 'float b() { return 1.0; }\n#include "a.glsl"\n',
        "c.frag.glsl": '#include "a.glsl"\nvoid main() { FRAG_COLOR = vec4(1.0); }\n',
        "c.vert.glsl": "void main() { gl_Position = vec4(0.0); }\n",
    })
    with pytest.raises(PasskitError, match=r"b\.glsl:2: #include cycle: c\.frag\.glsl -> a\.glsl -> b\.glsl -> a\.glsl"):
        load_program("c", "c", [folder])


def test_self_include_is_a_cycle(tmp_path):
    folder = write(tmp_path, {"s.vert.glsl": '\n#include "s.vert.glsl"\n', "s.frag.glsl": ""})
    with pytest.raises(PasskitError, match=r"s\.vert\.glsl:2: #include cycle"):
        load_program("s", "s", [folder])


def test_missing_include_names_file_and_line(tmp_path):
    folder = write(tmp_path, {
        "m.vert.glsl": "void main() { gl_Position = vec4(0.0); }\n",
        "m.frag.glsl": '// one\n\n#include "nowhere.glsl"\nvoid main() {}\n',
    })
    with pytest.raises(PasskitError, match=r'm\.frag\.glsl:3: #include "nowhere\.glsl" not found'):
        load_program("m", "m", [folder])


@pytest.mark.parametrize("line", ["#version 330", "#extension GL_OES_standard_derivatives : enable", "#include <common.glsl>"])
def test_directives_the_translator_owns_are_refused(tmp_path, line):
    folder = write(tmp_path, {"v.vert.glsl": f"// x\n{line}\nvoid main() {{}}\n", "v.frag.glsl": "void main() {}\n"})
    with pytest.raises(PasskitError, match=r"v\.vert\.glsl:2: "):
        load_program("v", "v", [folder])


def test_missing_shader_file():
    with pytest.raises(PasskitError, match=r"shader 'nope\.vert\.glsl' not found"):
        load_program("nope", "basic", [DATA])


# --------------------------------------------------------------------------- translation


def test_defines_are_emitted_after_the_prelude():
    prog = load_program("quad", "flat", [DATA], {"USE_FOG": True, "OFF": False, "COUNT": 3, "SCALE": 2.0, "NAME": "vec3(1.0)", "FLAG": None})
    vs, fs = prog.translate("glsl_330", {"max_draw_buffers": 8, "shadow_samplers": True})
    for text in (vs, fs):
        lines = text.splitlines()
        assert lines[0] == "#version 330 core"
        for expected in ("#define USE_FOG 1", "#define OFF 0", "#define COUNT 3", "#define SCALE 2.0", "#define NAME vec3(1.0)", "#define FLAG"):
            assert expected in lines
        assert lines.index("#define USE_FOG 1") > lines.index("#define TEXTURE2D(s, uv) texture(s, uv)")
    with pytest.raises(PasskitError, match="not a valid macro name"):
        load_program("quad", "flat", [DATA], {"bad name": 1})
    with pytest.raises(PasskitError, match="expected bool, int"):
        load_program("quad", "flat", [DATA], {"X": [1]})


def test_es_prelude_precision_and_extensions(profiles):
    caps = profiles["iphone4s"].caps
    vs, fs = load_program("quad", "shadow", [DATA]).translate("glsl_es_100", caps, pass_name="t", profile="iphone4s")
    v, f = vs.splitlines(), fs.splitlines()
    assert v[0] == f[0] == "#version 100"
    assert "precision highp float;" in v and "#define ATTRIBUTE attribute" in v and "#define VARYING varying" in v
    assert f[1:3] == ["#extension GL_EXT_shadow_samplers : require", "#extension GL_OES_standard_derivatives : require"]
    assert f[f.index("#ifdef GL_FRAGMENT_PRECISION_HIGH") + 1] == "precision highp float;"
    assert "precision mediump float;" in f and "precision lowp sampler2DShadow;" in f
    assert "#define SHADOW2D(s, uvz) shadow2DEXT(s, uvz)" in f and "#define FRAG_COLOR gl_FragColor" in f
    assert not any(line.startswith("#extension") for line in v)


def test_no_silent_rewrite_of_330_only_features():
    vs, fs = load_program("quad", "fetch", [DATA]).translate("glsl_es_100", {"max_draw_buffers": 1, "shadow_samplers": False})
    assert "c += texelFetch(u_color, ivec2(0, 0), 0);" in fs


def test_frag_data_needs_draw_buffers(profiles):
    prog = load_program("quad", "mrt", [DATA])
    with pytest.raises(CapabilityError) as err:
        prog.translate("glsl_es_100", profiles["iphone4s"].caps, pass_name="gbuffer.fill", profile="iphone4s")
    msg = str(err.value)
    assert err.value.capability == "max_draw_buffers" and err.value.exit_code == 3
    for part in ("pass 'gbuffer.fill'", "mrt.frag.glsl:5", "max_draw_buffers", "'iphone4s'"):
        assert part in msg
    # with two draw buffers the ES text enables the extension
    _, fs = prog.translate("glsl_es_100", {**profiles["iphone4s"].caps, "max_draw_buffers": 4})
    assert "#extension GL_EXT_draw_buffers : require" in fs and "#define FRAG_DATA(i) gl_FragData[i]" in fs


def test_shadow_needs_the_capability(profiles):
    prog = load_program("quad", "shadow", [DATA])
    prog.translate("glsl_es_100", profiles["iphone4s"].caps)  # has shadow_samplers
    with pytest.raises(CapabilityError, match=r"pass 'p', resource 'shadow\.frag\.glsl:2': needs capability 'shadow_samplers'.*profile 'nodev'"):
        prog.translate("glsl_es_100", {**profiles["iphone4s"].caps, "shadow_samplers": False}, pass_name="p", profile="nodev")


def test_disabled_branches_do_not_request_extensions(tmp_path):
    folder = write(tmp_path, {
        "g.vert.glsl": "void main() { gl_Position = vec4(0.0); }\n",
        "g.frag.glsl": (
            "#if PK_SHADOW_SAMPLERS && defined(USE_SHADOW)\n"
            "uniform sampler2DShadow u_s;\n"
            "#define LIT(uv) SHADOW2D(u_s, vec3(uv, 0.5))\n"
            "#else\n"
            "#define LIT(uv) 1.0\n"
            "#endif\n"
            "void main() { FRAG_COLOR = vec4(LIT(vec2(0.5))); }\n"
        ),
    })
    no_shadow = {"max_draw_buffers": 1, "shadow_samplers": False}
    _, fs = load_program("g", "g", [folder], {"USE_SHADOW": 1}).translate("glsl_es_100", no_shadow)
    assert "GL_EXT_shadow_samplers" not in fs
    tr = load_program("g", "g", [folder], {"USE_SHADOW": 1}).translation("fragment", "glsl_es_100", {**no_shadow, "shadow_samplers": True})
    assert tr.extensions == ("GL_EXT_shadow_samplers",)


def test_eval_int():
    assert eval_int("(4 * 2) + 1") == 9
    assert eval_int("A > 2 && !defined(B)", {"A": "3"}) == 1
    assert eval_int("defined B || C", {"B": "1"}) == 1
    assert eval_int("UNDEFINED_NAME") == 0
    assert eval_int("F(1)", {"F": None}) is None


def test_frag_color_and_frag_data_together_is_an_error(tmp_path):
    folder = write(tmp_path, {
        "x.vert.glsl": "void main() { gl_Position = vec4(0.0); }\n",
        "x.frag.glsl": "void main() {\n FRAG_COLOR = vec4(1.0);\n FRAG_DATA(1) = vec4(0.0);\n}\n",
    })
    with pytest.raises(PasskitError, match=r"x\.frag\.glsl:2: .*FRAG_COLOR or FRAG_DATA"):
        load_program("x", "x", [folder]).translate("glsl_330", {"max_draw_buffers": 8, "shadow_samplers": True})


# --------------------------------------------------------------------------- the two languages for real


@pytest.mark.gl
def test_dialect_program_compiles_as_330_on_egl(ctx, profiles):
    prog = load_program("basic", "basic", [DATA], {"ENV_SCALE": 0.5})
    vs, fs = prog.translate("glsl_330", profiles["desktop"].caps, pass_name="t", profile="desktop")
    program = ctx.program(vertex_shader=vs, fragment_shader=fs)
    assert {"a_position", "a_uv", "u_mvp", "u_tint", "u_color", "u_env"} <= set(program)
    shadow = load_program("quad", "shadow", [DATA]).translate("glsl_330", profiles["desktop"].caps)
    ctx.program(vertex_shader=shadow[0], fragment_shader=shadow[1])


def test_dialect_program_validates_as_es_100(profiles):
    prog = load_program("basic", "basic", [DATA], {"ENV_SCALE": 0.5})
    vs, fs = prog.translate("glsl_es_100", profiles["iphone4s"].caps)
    glslang = find_glslang()
    for stage, text in (("vert", vs), ("frag", fs)):
        rc, output = glslang.run(["--stdin", "-S", stage], text)
        assert rc == 0, output


@pytest.mark.gl
def test_frag_data_locations_are_colour_attachments(ctx, profiles):
    vs, fs = load_program("quad", "mrt", [DATA]).translate("glsl_330", profiles["desktop"].caps)
    assert "layout(location = 0) out vec4 pk_FragData[2];" in fs.splitlines()
    program = ctx.program(vertex_shader=vs, fragment_shader=fs)
    targets = [ctx.texture((4, 4), 4) for _ in range(2)]
    fbo = ctx.framebuffer(color_attachments=targets)
    quad = ctx.buffer(np.array([-1, -1, 3, -1, -1, 3], dtype="f4").tobytes())
    vao = ctx.vertex_array(program, [(quad, "2f", "a_position")])
    fbo.use()
    fbo.clear(0.0, 0.0, 0.0, 0.0)
    vao.render()
    first = np.frombuffer(targets[0].read(), dtype=np.uint8).reshape(-1, 4)
    second = np.frombuffer(targets[1].read(), dtype=np.uint8).reshape(-1, 4)
    assert (first == [255, 0, 0, 255]).all() and (second == [0, 0, 255, 255]).all()
    for obj in (vao, quad, fbo, *targets, program):
        obj.release()
