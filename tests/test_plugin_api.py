"""Plugin API 1.2: typed per-pass data, GL through the context only, and 1.1 plugins still running.

* A pass of a plugin declaring API 1.2 gets what its ``setup`` returned in ``execute(ctx, data)``
  (or ``execute(ctx)`` alone), the same object every frame of the compiled graph, a new one
  per compile; a pass of a plugin declaring 1.1 (or nothing) gets ``execute(ctx, scene)`` and
  may still use the moderngl objects of 1.1 (``ctx.framebuffer(...).use()``, ``prog[...].write``).
* No shipped plugin (``plugins/*``, ``tests/testplugin``, the ``passkit plugin new`` scaffold)
  touches a moderngl object: an AST scan of their modules, itself tested on code that does.
"""

from __future__ import annotations

import ast
import types
from pathlib import Path

import numpy as np
import pytest
from scenes import tiny_profile

import passkit
from passkit import scaffold
from passkit import BACKBUFFER, Pass, Pipeline, Setting, Size, declare_fullscreen
from passkit.core.config.profile import ProfileRegistry
from passkit.core.config.settings import resolve_settings
from passkit.core.graph.compile import compile_graph
from passkit.core.registry import build_registry, discover
from passkit.core.renderer import Session

ROOT = Path(__file__).resolve().parents[1]
STAGE = ROOT / "stages" / "basic.usda"

FILL = """\
VARYING vec2 v_uv;
uniform vec4 u_color;

void main() {
    FRAG_COLOR = u_color;
}
"""
SHOW = """\
VARYING vec2 v_uv;
uniform sampler2D u_src;
uniform float u_gain;

void main() {
    FRAG_COLOR = vec4(TEXTURE2D(u_src, v_uv).rgb * u_gain, 1.0);
}
"""

#: what the passes saw, frame by frame
SEEN: list[tuple[str, object]] = []


def _passes(shaders: Path):
    class LegacyFill(Pass):
        """Written for API 1.1: state on ``self`` from setup, execute(ctx, scene), moderngl objects."""

        name = "legacy.fill"
        settings = (Setting("legacy.red", 0.25, "red of the fill", kind=float),)
        shader_dir = shaders

        def setup(self, builder, settings, profile):
            self.red = settings["legacy.red"]
            builder.create("legacy_color", "rgba8", Size.internal())
            builder.framebuffer("fb", color=["legacy_color"], clear=True)
            builder.program("fill", "fullscreen", "fill")

        def execute(self, ctx, scene):
            SEEN.append(("legacy", scene))
            fbo = ctx.framebuffer("fb")
            fbo.use()
            fbo.clear(0.0, 0.0, 0.0, 1.0)
            prog = ctx.program("fill")
            prog["u_color"].write(np.array([self.red, 0.5, 0.75, 1.0], np.float32).tobytes())
            ctx.geometry.fullscreen(prog)

    class TypedShow(Pass):
        """Written for API 1.2: the data setup returns, GL through ctx."""

        name = "typed.show"
        settings = (Setting("typed.gain", 2.0, "gain of the show", kind=float),)
        shader_dir = shaders

        def setup(self, builder, settings, profile):
            return {"gain": settings["typed.gain"], "draw": declare_fullscreen(builder, "show", BACKBUFFER, inputs=[("u_src", "legacy_color", "nearest")])}

        def execute(self, ctx, data):
            SEEN.append(("typed", data))
            data["draw"].run(ctx, u_gain=data["gain"])

    class Nothing(Pass):
        """Declares nothing: culled, never executed."""

        name = "typed.nothing"

        def setup(self, builder, settings, profile):
            return "unused"

        def execute(self, ctx):  # pragma: no cover - culled
            SEEN.append(("nothing", None))

    class Clears(Pass):
        """ctx.clear of what is named only, ctx.use with a viewport (API 1.2)."""

        name = "typed.clears"
        settings = (Setting("typed.clears.second", "color", "what the second clear names", choices=("color", "depth")),)
        shader_dir = shaders

        def setup(self, builder, settings, profile):
            builder.create("api_c", "rgba8", Size.fixed(16, 16))
            builder.create("api_d", "depth24", Size.fixed(16, 16), view="depth")
            builder.framebuffer("fb", color=["api_c"], depth="api_d", clear=True)
            builder.program("fill", "fullscreen", "fill")
            builder.side_effect()
            return settings["typed.clears.second"]

        def execute(self, ctx, second):
            ctx.clear("fb", color=(1.0, 0.0, 0.0, 1.0), depth=0.5)
            if second == "color":
                ctx.clear("fb", color=(0.0, 0.0, 1.0, 1.0))
            else:
                ctx.clear("fb", depth=0.25)
            ctx.use("fb", viewport=(0, 0, 4, 8))
            prog = ctx.program("fill")
            ctx.uniforms(prog, u_color=(0.0, 1.0, 0.0, 1.0))
            ctx.draw_fullscreen(prog)

    class Undeclared(Pass):
        """Draws into a framebuffer it never declared."""

        name = "typed.undeclared"

        def setup(self, builder, settings, profile):
            builder.write(BACKBUFFER)
            builder.framebuffer("out", color=[BACKBUFFER])

        def execute(self, ctx):
            ctx.use("elsewhere")

    return LegacyFill, TypedShow, Nothing, Clears, Undeclared


def _plugin(api: str | None, passes: list) -> types.SimpleNamespace:
    def passkit_passes():
        return passes

    attributes = {"passkit_passes": passkit.hookimpl(passkit_passes)}
    if api is not None:
        attributes["PASSKIT_API"] = api
    return types.SimpleNamespace(**attributes)


@pytest.fixture
def registry(tmp_path):
    shaders = tmp_path / "shaders"
    shaders.mkdir()
    (shaders / "fill.frag.glsl").write_text(FILL)
    (shaders / "show.frag.glsl").write_text(SHOW)
    legacy, typed, nothing, clears, undeclared = _passes(shaders)
    pm, plugins = discover()
    pm.register(_plugin("1.1", [legacy]), name="legacy")
    pm.register(_plugin(passkit.API_VERSION, [typed, nothing, clears, undeclared]), name="typed")
    reg = build_registry(pm, {**plugins, "legacy": "in-process", "typed": "in-process"})
    reg.pipelines["api.demo"] = Pipeline("api.demo", ("legacy.fill", "typed.nothing", "typed.show"))
    reg.pipelines["api.clears"] = Pipeline("api.clears", ("legacy.fill", "typed.show", "typed.clears"))
    reg.pipelines["api.undeclared"] = Pipeline("api.undeclared", ("legacy.fill", "typed.show", "typed.undeclared"))
    return reg


def test_registry_knows_which_passes_take_their_data(registry):
    assert "typed.show" in registry.typed and "typed.nothing" in registry.typed
    assert "legacy.fill" not in registry.typed
    assert {"lpp.lights", "post.present", "csm.mask", "forward.shade"} <= registry.typed  # the shipped plugins declare 1.2


def test_a_1_1_pass_and_a_1_2_pass_render_together(registry, tmp_path, gl):
    SEEN.clear()
    session = Session(str(STAGE), str(tiny_profile(tmp_path, 32, 24)), "api.demo", registry=registry, overrides={"legacy.red": 0.2})
    graph = session.compile()
    assert [n.name for n in graph.passes] == ["legacy.fill", "typed.show"] and "typed.nothing" in graph.culled
    session.prepare(graph)
    try:
        scenes = []
        for _ in range(2):
            scene = session.scene_at(session.default_time())
            scenes.append(scene)
            session.draw(graph, scene)
        image = session.read(BACKBUFFER)
    finally:
        session.close()
    (show,) = [n for n in graph.passes if n.name == "typed.show"]
    assert SEEN == [("legacy", scenes[0]), ("typed", show.data), ("legacy", scenes[1]), ("typed", show.data)]
    assert show.data["gain"] == 2.0  # the object setup returned, every frame
    expected = np.round(np.array([0.2, 0.5, 0.75]) * 255) / 255 * 2.0  # rgba8 fill, doubled, clipped by the back buffer
    np.testing.assert_allclose(image[..., :3], np.broadcast_to(np.minimum(expected, 1.0), image[..., :3].shape), atol=1.01 / 255)


def test_each_compile_runs_setup_again_and_keeps_its_own_data(registry, tmp_path):
    session = Session(str(STAGE), str(tiny_profile(tmp_path, 32, 24)), "api.demo", registry=registry)
    first, second = session.compile(), session.compile()
    data = [next(n for n in g.passes if n.name == "typed.show").data for g in (first, second)]
    assert data[0] is not data[1] and data[0]["gain"] == data[1]["gain"] == 2.0


@pytest.mark.parametrize("second", ["color", "depth"])
def test_clear_keeps_what_it_does_not_name_and_use_draws_in_its_viewport(registry, tmp_path, gl, second):
    session = Session(str(STAGE), str(tiny_profile(tmp_path, 32, 24)), "api.clears", registry=registry, overrides={"typed.clears.second": second})
    graph = session.compile(("api_c", "api_d"))
    session.prepare(graph)
    try:
        session.draw(graph, session.scene_at(session.default_time()))
        color, depth = session.read("api_c")[..., :3], session.read("api_d")[..., 0]
    finally:
        session.close()
    cleared = (0.0, 0.0, 1.0) if second == "color" else (1.0, 0.0, 0.0)  # the colour clear named last
    inside = np.zeros((16, 16), bool)
    inside[-8:, :4] = True  # viewport (0, 0, 4, 8): GL rows from the bottom, image rows from the top
    np.testing.assert_array_equal(color[inside], np.broadcast_to((0.0, 1.0, 0.0), (inside.sum(), 3)))
    np.testing.assert_array_equal(color[~inside], np.broadcast_to(cleared, ((~inside).sum(), 3)))
    np.testing.assert_allclose(depth, 0.5 if second == "color" else 0.25, atol=1e-6)  # the depth clear named last


def test_a_framebuffer_the_pass_did_not_declare_is_an_error_naming_both(registry, tmp_path, gl):
    session = Session(str(STAGE), str(tiny_profile(tmp_path, 32, 24)), "api.undeclared", registry=registry)
    graph = session.compile()
    session.prepare(graph)
    try:
        with pytest.raises(passkit.PasskitError, match=r"^pass 'typed.undeclared' uses framebuffer 'elsewhere' without declaring it in setup$"):
            session.draw(graph, session.scene_at(session.default_time()))
    finally:
        session.close()


def test_declare_fullscreen_declares_reads_target_framebuffer_and_program():
    class Source(Pass):
        name = "t.source"

        def setup(self, builder, settings, profile):
            builder.create("src", "depth24", Size.internal())
            builder.create("more", "rgba8", Size.internal())
            builder.framebuffer("src", color=["more"], depth="src", clear=True)

    class Step(Pass):
        name = "t.step"

        def setup(self, builder, settings, profile):
            return declare_fullscreen(
                builder, "look", "dst", inputs=[("u_depth", "src", "compare"), ("u_more", "more")],
                create={"format": "rgba8", "size": Size.internal(), "view": "mask"}, clear=(1.0, 1.0, 1.0, 1.0), framebuffer="fb", program="p",
            )

    passes = {"t.source": Source, "t.step": Step}
    graph = compile_graph(Pipeline("t", tuple(passes)), passes, *_desktop(), ("dst",), set(passes))
    node = next(n for n in graph.passes if n.name == "t.step")
    assert node.data == passkit.FullscreenDraw("fb", "p", (("u_depth", "src", "compare"), ("u_more", "more", "linear")), (1.0, 1.0, 1.0, 1.0))
    assert node.reads == {"src": True, "more": False} and node.creates == ["dst"]
    assert node.framebuffers["fb"] == (["dst"], None)
    assert (node.programs["p"].vertex, node.programs["p"].fragment) == ("fullscreen", "look")
    assert graph.resources["dst"].decl.view == "mask"


def test_declare_fullscreen_refuses_an_unknown_filter_naming_pass_and_sampler():
    class Bad(Pass):
        name = "t.bad"

        def setup(self, builder, settings, profile):
            return declare_fullscreen(builder, "look", BACKBUFFER, inputs=[("u_src", BACKBUFFER, "bilinear")])

    with pytest.raises(passkit.PasskitError, match=r"^pass 't.bad': input 'u_src' filter must be one of linear, nearest, compare, got 'bilinear'$"):
        compile_graph(Pipeline("t", ("t.bad",)), {"t.bad": Bad}, *_desktop(), (), {"t.bad"})


def _desktop():
    return ProfileRegistry().resolve("desktop"), resolve_settings({}, [])


# --------------------------------------------------------------------------- no moderngl in shipped plugins

#: attributes a plugin may not assign: moderngl objects' state
GL_ATTRIBUTES = {"value", "viewport", "filter", "depth_mask", "color_mask", "blend_func", "scissor", "swizzle", "repeat_x", "repeat_y"}
#: context members that hand out moderngl objects (API 1.1)
GL_MEMBERS = {"gl", "framebuffer", "texture"}


def gl_uses(source: str) -> list[str]:
    """What in ``source`` reaches a moderngl object (line: what), for the scan below.

    moderngl imported; a context member handing out GL objects (``ctx.gl``, ``ctx.framebuffer``,
    ``ctx.texture``, ``ctx.geometry.texture``); a framebuffer's ``use()`` or ``clear(...)`` with
    values (``dict.clear()`` takes none); ``.write(...)`` of a uniform (``prog["u"].write``) or of
    bytes made for GL (``gl_matrix``, ``tobytes``); a uniform's ``.value`` or a GL object's state
    assigned (:data:`GL_ATTRIBUTES`).
    """
    found = []
    for node in ast.walk(ast.parse(source)):
        line = getattr(node, "lineno", 0)
        if isinstance(node, ast.Import) and any(a.name.split(".")[0] == "moderngl" for a in node.names):
            found.append(f"{line}: import moderngl")
        elif isinstance(node, ast.ImportFrom) and (node.module or "").split(".")[0] == "moderngl":
            found.append(f"{line}: from moderngl import")
        elif isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id == "ctx" and node.attr in GL_MEMBERS:
            found.append(f"{line}: ctx.{node.attr}")
        elif isinstance(node, ast.Attribute) and node.attr == "texture" and isinstance(node.value, ast.Attribute) and node.value.attr == "geometry":
            found.append(f"{line}: geometry.texture")
        elif isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute):
            method, receiver = node.func.attr, node.func.value
            if method == "use" and not node.args and not node.keywords:
                found.append(f"{line}: .use()")
            elif method == "clear" and (node.args or node.keywords) and not _is_ctx(receiver):
                found.append(f"{line}: .clear(...)")
            elif method == "write" and (isinstance(receiver, ast.Subscript) or any(_gl_bytes(a) for a in node.args)):
                found.append(f"{line}: .write(...)")
        elif isinstance(node, (ast.Assign, ast.AugAssign)):
            for target in node.targets if isinstance(node, ast.Assign) else [node.target]:
                if isinstance(target, ast.Attribute) and (target.attr in GL_ATTRIBUTES or isinstance(target.value, ast.Subscript)):
                    found.append(f"{line}: .{target.attr} =")
    return found


def _is_ctx(node: ast.AST) -> bool:
    return isinstance(node, ast.Name) and node.id == "ctx"


def _gl_bytes(node: ast.AST) -> bool:
    """A call of ``gl_matrix(...)`` or ``....tobytes()``."""
    if not isinstance(node, ast.Call):
        return False
    func = node.func
    return (isinstance(func, ast.Name) and func.id == "gl_matrix") or (isinstance(func, ast.Attribute) and func.attr == "tobytes")


def test_the_scan_finds_what_a_1_1_pass_does():
    source = '''
import moderngl
from moderngl import LINEAR

def execute(self, ctx, scene):
    fbo = ctx.framebuffer("out")
    fbo.use()
    fbo.clear(0.0, 0.0, 0.0, 1.0, depth=1.0)
    prog = ctx.program("p")
    prog["u_view"].write(gl_matrix(view))
    prog["u_encode"].value = 1.0
    buf.write(rows.tobytes())
    fbo.viewport = (0, 0, 4, 4)
    ctx.gl.enable(moderngl.BLEND)
    tex = ctx.geometry.texture(image)
    tex.filter = (LINEAR, LINEAR)
    ctx.texture("depth").use(0)
'''
    found = [item.split(": ", 1)[1] for item in gl_uses(source)]
    assert sorted(found) == sorted([
        "import moderngl", "from moderngl import", "ctx.framebuffer", ".use()", ".clear(...)", ".write(...)", ".value =",
        ".write(...)", ".viewport =", "ctx.gl", "geometry.texture", ".filter =", "ctx.texture",
    ])
    ok = '''
def execute(self, ctx, data):
    ctx.clear("out", color=(0.0, 0.0, 0.0, 1.0), depth=1.0)
    seen.clear()
    prog = ctx.program("p")
    ctx.set_matrix(prog, "u_view", view)
    ctx.uniforms(prog, u_encode=1.0)
    ctx.use("out", viewport=(0, 0, 4, 4))
    ctx.draw_fullscreen(prog)
    path.write_text("x")
'''
    assert gl_uses(ok) == []


def pass_state_on_self(source: str) -> list[str]:
    """Attributes a pass sets on ``self`` in ``setup`` or ``execute`` (per-graph state belongs in its data)."""
    found = []
    for func in ast.walk(ast.parse(source)):
        if isinstance(func, ast.FunctionDef) and func.name in ("setup", "execute"):
            for node in ast.walk(func):
                targets = node.targets if isinstance(node, ast.Assign) else [node.target] if isinstance(node, (ast.AugAssign, ast.AnnAssign)) else []
                for t in targets:
                    for leaf in ast.walk(t):
                        if isinstance(leaf, ast.Attribute) and isinstance(leaf.value, ast.Name) and leaf.value.id == "self":
                            found.append(f"{node.lineno}: {func.name} sets self.{leaf.attr}")
    return found


def test_the_self_state_scan_finds_state_set_in_setup():
    assert pass_state_on_self("def setup(self, b, s, p):\n    self.cfg = 1\n    self.a, self.b = 2, 3\n") == [
        "2: setup sets self.cfg", "3: setup sets self.a", "3: setup sets self.b",
    ]
    assert pass_state_on_self("def setup(self, b, s, p):\n    cfg = 1\n    return cfg\n") == []


def _shipped_modules(tmp_path) -> list[Path]:
    generated = scaffold.new_plugin("scan", tmp_path / "passkit-scan", registry=build_registry())
    return [
        *sorted((ROOT / "plugins").rglob("*.py")),
        *sorted((ROOT / "tests" / "testplugin").rglob("*.py")),
        *sorted((generated / "passkit_scan").rglob("*.py")),
    ]


def test_no_shipped_plugin_touches_a_moderngl_object(tmp_path):
    modules = _shipped_modules(tmp_path)
    assert len(modules) > 20 and any(m.name == "example.py" for m in modules)
    found = {str(m.relative_to(ROOT) if m.is_relative_to(ROOT) else m.name): gl_uses(m.read_text()) for m in modules}
    assert {name: uses for name, uses in found.items() if uses} == {}


def test_no_shipped_pass_keeps_per_graph_state_on_self(tmp_path):
    found = {m.name: pass_state_on_self(m.read_text()) for m in _shipped_modules(tmp_path)}
    assert {name: uses for name, uses in found.items() if uses} == {}


# --------------------------------------------------------------------------- the public helpers


@pytest.mark.parametrize("direction", [(0.3, 0.8, -0.5), (0.0, 1.0, 0.0), (0.0, -1.0, 0.0), (1.0, 0.0, 0.0), (0.1, 0.995, 0.0), (0.0, 0.0, -2.0)])
def test_basis_from_direction_is_a_right_handed_frame_around_the_direction(direction):
    m = passkit.basis_from_direction(direction)
    d = np.asarray(direction, float) / np.linalg.norm(direction)
    np.testing.assert_allclose(m @ m.T, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(m), 1.0, atol=1e-12)
    np.testing.assert_allclose(m[2], d, atol=1e-15)  # z is the direction itself
    np.testing.assert_allclose(m @ d, (0.0, 0.0, 1.0), atol=1e-12)  # world -> frame


def test_basis_from_direction_swaps_its_helper_at_0_99():
    below = passkit.basis_from_direction((0.0, 0.98, np.sqrt(1 - 0.98**2)))  # helper +Y: x = normalize(Y x z), horizontal
    np.testing.assert_allclose(below[0], (1.0, 0.0, 0.0), atol=1e-12)
    above = passkit.basis_from_direction((0.0, 0.995, np.sqrt(1 - 0.995**2)))  # helper +X: x = normalize(X x z), in the YZ plane
    assert abs(above[0][0]) < 1e-12 and abs(np.linalg.norm(above[0]) - 1.0) < 1e-12
    np.testing.assert_allclose(passkit.basis_from_direction((0.0, 0.0, 1.0)), np.eye(3), atol=1e-15)  # +Z: the identity


def test_camera_matrices_unpack_as_view_and_projection():
    view, proj = np.diag([1.0, 2.0, 3.0, 1.0]), np.diag([4.0, 5.0, 6.0, 1.0])
    cam = passkit.CameraMatrices(view, proj)
    v, p = cam
    assert v is view and p is proj
    np.testing.assert_array_equal(cam.view_projection, proj @ view)
