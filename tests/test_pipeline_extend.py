"""Pipelines that extend pipelines (``Pipeline(..., extends=NAME, before=, after=, replace=, remove=)``).

The resolution rule on in-process plugins (no GL), the graph consequence that motivated it (a
pass the base gains breaks a copied list, not an extension), the one-line errors through the
CLI, and one small render: the test plugin's ``testplugin.lpp_stamped`` (lpp, then a stamp)
picks up a pass an upgraded lpp gains without its author editing anything.
"""

from __future__ import annotations

import types

import numpy as np
import pytest

import passkit
from passkit import BACKBUFFER, SCENE, Pass, PasskitError, Pipeline
from passkit.core.graph.compile import compile_graph
from passkit.core.registry import build_registry, discover, plugin_manager
from passkit.core.renderer import Session
from passkit.core.config.settings import resolve_settings

from conftest import make_stage

BASE = ("b.one", "b.two", "b.three")


def registry(**plugins):
    """The registry of in-process plugins: plugin name -> the pipelines its passkit_pipelines returns,
    or a dict hook name -> result (registered in keyword order)."""
    pm = plugin_manager()
    for name, hooks in plugins.items():
        hooks = hooks if isinstance(hooks, dict) else {"passkit_pipelines": hooks}
        namespace = {}
        for hook, result in hooks.items():

            def impl(result=result):
                return list(result)

            impl.__name__ = hook
            namespace[hook] = passkit.hookimpl(impl)
        pm.register(types.SimpleNamespace(**namespace), name=name)
    return build_registry(pm, {})


def resolved(*pipelines, base=BASE, name="ext"):
    """The passes ``name`` resolves to, with pipeline ``b`` (``base``) registered by plugin ``base``."""
    return registry(base=[Pipeline("b", base)], ext=list(pipelines)).pipelines[name].passes


# --------------------------------------------------------------------------- the rule


def test_the_list_form_is_unchanged():
    pipe = Pipeline("a", ("x.one", "x.two"), "two passes", {"x.k": 1})
    reg = registry(p=[pipe])
    assert reg.pipelines["a"] is pipe and reg.pipeline("a") is pipe
    assert pipe.passes == ("x.one", "x.two") and pipe.extends is None
    assert reg.extends == {}
    assert Pipeline("a", ["x.one"]).passes == ("x.one",)  # any sequence, held as a tuple


def test_passes_of_an_extension_follow_the_base():
    assert resolved(Pipeline("ext", ("e.last",), extends="b")) == (*BASE, "e.last")
    assert resolved(Pipeline("ext", extends="b")) == BASE  # the base under another name


def test_before_after_replace_remove():
    ext = Pipeline(
        "ext",
        ("e.end",),
        extends="b",
        before={"b.one": "e.first", "b.three": ["e.pre3a", "e.pre3b"]},
        after={"b.two": ("e.post2",), "b.three": "e.post3"},
        replace={"b.two": ["e.two_a", "e.two_b"]},
    )
    assert resolved(ext) == ("e.first", "b.one", "e.two_a", "e.two_b", "e.post2", "e.pre3a", "e.pre3b", "b.three", "e.post3", "e.end")
    assert resolved(Pipeline("ext", extends="b", remove=("b.two",))) == ("b.one", "b.three")
    # a removed pass still anchors what goes before and after its place
    assert resolved(Pipeline("ext", extends="b", remove=["b.two"], before={"b.two": "e.x"}, after={"b.two": "e.y"})) == (
        "b.one", "e.x", "e.y", "b.three")


def test_settings_override_the_base_and_the_description_defaults_to_it():
    reg = registry(
        base=[Pipeline("b", BASE, "the base", {"k.a": 1, "k.b": 2})],
        ext=[Pipeline("quiet", ("e.x",), settings={"k.b": 3}, extends="b"), Pipeline("told", extends="b", description="mine")],
    )
    assert reg.pipelines["quiet"].settings == {"k.a": 1, "k.b": 3}
    assert reg.pipelines["quiet"].description == "the base"
    assert reg.pipelines["told"].description == "mine"
    assert reg.pipelines["b"].settings == {"k.a": 1, "k.b": 2}  # the base is untouched


def test_a_resolved_extension_is_a_list_form_pipeline():
    pipe = registry(base=[Pipeline("b", BASE)], ext=[Pipeline("ext", ("e.x",), extends="b", after={"b.one": "e.y"})]).pipelines["ext"]
    assert pipe.extends is None and not (pipe.before or pipe.after or pipe.replace or pipe.remove)
    assert pipe.passes == ("b.one", "e.y", "b.two", "b.three", "e.x")


def test_chains_resolve_whatever_order_the_plugins_register_them_in():
    second = Pipeline("second", ("s.end",), extends="first", after={"f.mine": "s.after_f"}, replace={"b.one": "s.one"})
    first = Pipeline("first", ("f.mine",), extends="b", before={"b.three": "f.pre3"})
    expect = ("s.one", "b.two", "f.pre3", "b.three", "f.mine", "s.after_f", "s.end")
    for order in (dict(s=[second], f=[first], base=[Pipeline("b", BASE)]), dict(base=[Pipeline("b", BASE)], f=[first], s=[second])):
        reg = registry(**order)
        assert reg.pipelines["second"].passes == expect  # an anchor may be a pass the parent extension added
        assert reg.pipelines["first"].passes == ("b.one", "b.two", "f.pre3", "b.three", "f.mine")
        assert reg.extends == {"first": "b", "second": "first"}


def test_a_pass_the_base_gains_reaches_every_extension_down_the_chain():
    first = Pipeline("first", ("f.mine",), extends="b", after={"b.one": "f.after1"})
    second = Pipeline("second", ("s.end",), extends="first")
    old = registry(base=[Pipeline("b", BASE)], ext=[first, second])
    new = registry(base=[Pipeline("b", ("b.one", "b.new", "b.two", "b.three"))], ext=[first, second])
    assert old.pipelines["second"].passes == ("b.one", "f.after1", "b.two", "b.three", "f.mine", "s.end")
    assert new.pipelines["second"].passes == ("b.one", "f.after1", "b.new", "b.two", "b.three", "f.mine", "s.end")


def test_a_pipeline_stored_after_the_build_resolves_when_asked_for():
    reg = registry(base=[Pipeline("b", BASE)])
    reg.pipelines["late"] = Pipeline("late", ("l.x",), extends="b")
    assert reg.pipeline("late").passes == (*BASE, "l.x")
    assert reg.pipelines["late"].passes == (*BASE, "l.x") and reg.extends["late"] == "b"


# --------------------------------------------------------------------------- errors


@pytest.mark.parametrize(
    "ext, message",
    [
        (Pipeline("ext", extends="bb"),
         "pipeline 'ext' (plugin 'ext') extends pipeline 'bb', which no installed plugin registers (did you mean 'b'?)"),
        (Pipeline("ext", extends="zzz"),
         "pipeline 'ext' (plugin 'ext') extends pipeline 'zzz', which no installed plugin registers (installed: b, ext)"),
        (Pipeline("ext", extends="b", before={"b.tow": "e.x"}),
         "pipeline 'ext' (plugin 'ext') inserts before pass 'b.tow', which its base pipeline 'b' does not list (did you mean 'b.two'?)"),
        (Pipeline("ext", extends="b", after={"b.one": "e.x", "q.nothing": "e.y"}),
         "pipeline 'ext' (plugin 'ext') inserts after pass 'q.nothing', which its base pipeline 'b' does not list (it lists b.one, b.two, b.three)"),
        (Pipeline("ext", extends="b", replace={"b.thre": "e.x"}),
         "pipeline 'ext' (plugin 'ext') replaces pass 'b.thre', which its base pipeline 'b' does not list (did you mean 'b.three'?)"),
        (Pipeline("ext", extends="b", remove=("b.four",)),
         "pipeline 'ext' (plugin 'ext') removes pass 'b.four', which its base pipeline 'b' does not list"),
        (Pipeline("ext", ("b.two",), extends="b"),
         "pipeline 'ext' (plugin 'ext') lists pass 'b.two' twice once it extends pipeline 'b'"),
        (Pipeline("ext", extends="b", after={"b.one": "e.x", "b.two": "e.x"}),
         "pipeline 'ext' (plugin 'ext') lists pass 'e.x' twice once it extends pipeline 'b'"),
        (Pipeline("ext", extends="ext"), "pipeline 'ext' (plugin 'ext') extends itself"),
    ],
    ids=["base-close", "base-far", "before", "after", "replace", "remove", "twice-appended", "twice-inserted", "self"],
)
def test_resolution_errors_name_the_pipeline_the_plugin_and_the_missing_name(ext, message):
    with pytest.raises(PasskitError) as info:
        resolved(ext)
    assert str(info.value).startswith(message), str(info.value)


def test_a_cycle_names_every_pipeline_on_it_and_its_plugin():
    with pytest.raises(PasskitError) as info:
        registry(p1=[Pipeline("a", extends="b", after={"x": "y"})], p2=[Pipeline("b", extends="c")], p3=[Pipeline("c", ("z",), extends="a")])
    assert str(info.value) == "pipeline 'a' (plugin 'p1') extends itself through a cycle: 'a' -> 'b' (plugin 'p2') -> 'c' (plugin 'p3') -> 'a'"


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(after={"b.one": "e.x"}), "pipeline 'p': after= edits a base pipeline; name the base with extends='PIPELINE'"),
        (dict(remove=("b.one",), replace={"b.two": "e.x"}), "pipeline 'p': replace=, remove= edits a base pipeline"),
        (dict(extends="b", replace={"b.one": "e.x"}, remove=["b.one"]), "pipeline 'p': pass 'b.one' is both replaced and removed"),
        (dict(extends="b", replace={"b.one": ()}), "pipeline 'p': replace['b.one'] names no pass (to leave a pass out, list it in remove)"),
        (dict(extends="b", after=["b.one", "e.x"]), "pipeline 'p': after must map a pass of the base pipeline to pass names"),
        (dict(extends="b", before={"b.one": 3}), "pipeline 'p': before['b.one']: expected a pass name or a sequence of pass names, got 3"),
        (dict(extends="b", remove=[""]), "pipeline 'p': remove: expected a pass name"),
        (dict(extends=""), "pipeline 'p': extends must name a pipeline, got ''"),
    ],
)
def test_malformed_declarations_are_refused_when_made(kwargs, message):
    with pytest.raises(PasskitError, match="^" + message.replace("[", r"\[").replace("(", r"\(").replace(")", r"\)")):
        Pipeline("p", **kwargs)


def test_a_malformed_declaration_in_a_hook_names_the_plugin():
    class Bad:
        @passkit.hookimpl
        def passkit_pipelines(self):
            return [Pipeline("p", extends="b", replace={"b.one": "x"}, remove=["b.one"])]

    pm = plugin_manager()
    pm.register(Bad(), name="bad")
    with pytest.raises(PasskitError, match=r"^plugin 'bad' raised in hook passkit_pipelines: PasskitError: pipeline 'p': pass 'b.one' is both"):
        build_registry(pm, {})


# --------------------------------------------------------------------------- the graph: why a copied list breaks


def _pass(name, creates=(), reads=(), backbuffer=False):
    def setup(self, builder, settings, profile):
        for res in creates:
            builder.create(res, "rgba8", passkit.Size.internal())
            builder.framebuffer(f"fb_{res}", color=[res])
        for res in reads:
            builder.read(res)
        if backbuffer:
            builder.framebuffer("out", color=[BACKBUFFER])

    return type(name.replace(".", "_"), (Pass,), {"name": name, "setup": setup})


def test_the_base_gaining_a_pass_breaks_a_copied_list_but_not_an_extension():
    """The held-out plugin's failure in miniature: ``b.show`` starts reading what the new ``b.copy`` creates."""
    v1 = {"passes": [_pass("b.make", creates=["img"]), _pass("b.show", reads=["img"], backbuffer=True)],
          "passkit_pipelines": [Pipeline("b", ("b.make", "b.show"))]}
    v2 = {"passes": [_pass("b.make", creates=["img"]), _pass("b.copy", creates=["img_copy"], reads=["img"]),
                     _pass("b.show", reads=["img_copy"], backbuffer=True)],
          "passkit_pipelines": [Pipeline("b", ("b.make", "b.copy", "b.show"))]}
    mine = [_pass("m.tint", creates=["tint"], reads=["img"]), _pass("m.over", reads=["tint"], backbuffer=True)]
    ext = {"passkit_passes": mine, "passkit_pipelines": [Pipeline("m.copied", ("b.make", "b.show", "m.tint", "m.over")),
                                                         Pipeline("m.extended", ("m.tint", "m.over"), extends="b")]}
    for base in (v1, v2):
        reg = registry(base={"passkit_passes": base["passes"], "passkit_pipelines": base["passkit_pipelines"]}, m=ext)
        profile, settings = reg.profiles.resolve("desktop"), resolve_settings(reg.declared_settings(), [])
        graph = compile_graph(reg.pipeline("m.extended"), reg.passes, profile, settings)
        assert [node.name for node in graph.passes] == [*reg.pipelines["b"].passes, "m.tint", "m.over"]
        if base is v1:
            compile_graph(reg.pipeline("m.copied"), reg.passes, profile, settings)
        else:
            with pytest.raises(PasskitError, match=r"^pass 'b.show' reads resource 'img_copy', which no pass of pipeline 'm.copied' creates"):
                compile_graph(reg.pipeline("m.copied"), reg.passes, profile, settings)


def test_removing_from_lpp_leaves_out_a_writer_the_graph_keeps_and_a_needed_producer_is_an_error():
    reg = build_registry()
    reg.pipelines["t.lean"] = Pipeline("t.lean", extends="lpp", remove=("forward.transparent", "shlight.dome"))
    reg.pipelines["t.broken"] = Pipeline("t.broken", extends="lpp", remove=("lpp.lights",))
    profile, settings = reg.profiles.resolve("iphone4s"), resolve_settings(reg.declared_settings(), [])

    def kept(name):
        return [node.name for node in compile_graph(reg.pipeline(name), reg.passes, profile, settings).passes]

    assert {"forward.transparent", "shlight.dome"} <= set(kept("lpp"))  # writers of the scene target: never culled
    assert [n for n in kept("lpp") if n not in ("forward.transparent", "shlight.dome")] == kept("t.lean")
    with pytest.raises(PasskitError, match=r"^pass 'lpp.material' reads resource 'light_buffer', which no pass of pipeline 't.broken' creates"):
        kept("t.broken")


# --------------------------------------------------------------------------- the test plugin, the CLI


def test_the_testplugin_extension_lists_lpp_then_its_stamp(plugin_registry):
    reg = plugin_registry
    assert reg.pipelines["testplugin.lpp_stamped"].passes == (*reg.pipelines["lpp"].passes, "testplugin.stamp")
    assert reg.extends["testplugin.lpp_stamped"] == "lpp"
    assert reg.provider["pipeline:testplugin.lpp_stamped"] == "testplugin"


def test_passkit_passes_shows_the_resolved_list(cli_env, plugin_registry):
    import json
    import subprocess
    import sys

    def passes(*args):
        proc = subprocess.run([sys.executable, "-m", "passkit", "passes", *args], capture_output=True, text=True, timeout=120, env=cli_env)
        assert proc.returncode == 0, proc.stderr
        return proc.stdout

    lpp = list(plugin_registry.pipelines["lpp"].passes)
    assert json.loads(passes("--json"))["pipelines"]["testplugin.lpp_stamped"] == [*lpp, "testplugin.stamp"]
    assert f"pipeline testplugin.lpp_stamped (extends lpp): {' -> '.join([*lpp, 'testplugin.stamp'])}\n" in passes()


HELD_OUT = '''
import passkit

PASSKIT_API = "1.1"


@passkit.hookimpl
def passkit_pipelines():
    return [passkit.Pipeline("mine.demo", ("post.present",), extends="lpp", after={"lpp.materal": "post.bloom"})]
'''


def test_cli_refuses_an_unknown_anchor_in_one_line(tmp_path):
    from test_plugin_hygiene import one_error_line, passkit_cli

    site = tmp_path / "site"
    (site / "passkit_mine-0.1.dist-info").mkdir(parents=True)
    (site / "passkit_mine-0.1.dist-info" / "METADATA").write_text("Metadata-Version: 2.1\nName: passkit-mine\nVersion: 0.1\n")
    (site / "passkit_mine-0.1.dist-info" / "entry_points.txt").write_text("[passkit]\nmine = passkit_mine_xyz\n")
    (site / "passkit_mine_xyz.py").write_text(HELD_OUT)
    stage = make_stage(tmp_path, resolution=(32, 24))
    for command in (("passes",), ("check", stage, "--pipeline", "forward")):  # any command that loads plugins
        one_error_line(passkit_cli(site, *command), "pipeline 'mine.demo' (plugin 'mine') inserts after pass 'lpp.materal'",
                       "base pipeline 'lpp'", "did you mean 'lpp.material'?")


# --------------------------------------------------------------------------- one render: lpp gains a pass


DIM_FRAG = """// dim.frag.glsl: with the blend factors (zero, src_color), the scene target times 1/16.
void main() {
    FRAG_COLOR = vec4(0.0625, 0.0625, 0.0625, 1.0);
}
"""


def _upgraded_lpp(pm, shader_dir):
    """Replace plugin ``lpp`` on ``pm`` by one whose pipeline gains ``test.dim`` (the scene radiance / 16) before the tone map."""
    lpp = pm.unregister(name="lpp")

    class Dim(Pass):
        name = "test.dim"

        def setup(self, builder, settings, profile):
            builder.framebuffer("out", color=[SCENE])  # drawn into, blended: no feedback loop
            builder.program("dim", "fullscreen", "dim")

        def execute(self, ctx, scene):
            ctx.framebuffer("out").use()
            ctx.state(blend=("zero", "src_color"))
            ctx.geometry.fullscreen(ctx.program("dim"))

    Dim.shader_dir = shader_dir

    class Upgraded:
        PASSKIT_API = lpp.PASSKIT_API

        @passkit.hookimpl
        def passkit_passes(self):
            return [*lpp.passkit_passes(), Dim]

        @passkit.hookimpl
        def passkit_pipelines(self):
            (base,) = lpp.passkit_pipelines()
            at = base.passes.index("post.tonemap")
            return [Pipeline(base.name, (*base.passes[:at], Dim.name, *base.passes[at:]), base.description, base.settings)]

    pm.register(Upgraded(), name="lpp")  # registered after the test plugin now: resolution does not mind


def _render(reg, stage, pipeline):
    session = Session(str(stage), "testplugin_tiny", pipeline, registry=reg)
    graph = session.compile()
    session.prepare(graph)
    try:
        session.draw(graph, session.scene_at(session.default_time()))
        return session.read(BACKBUFFER)[..., :3].astype(np.float64)
    finally:
        session.close()


def test_an_extension_renders_the_pass_its_base_gains(with_testplugin, gl, tmp_path):
    from passkit_testplugin import STAMP_RGB, STAMP_U

    stage = make_stage(tmp_path, resolution=(64, 48))
    old = build_registry()
    (tmp_path / "shaders").mkdir()
    (tmp_path / "shaders" / "dim.frag.glsl").write_text(DIM_FRAG)
    pm, plugins = discover()
    _upgraded_lpp(pm, tmp_path / "shaders")
    new = build_registry(pm, plugins)
    assert new.pipelines["testplugin.lpp_stamped"].passes == (*new.pipelines["lpp"].passes, "testplugin.stamp")
    assert "test.dim" in new.pipelines["testplugin.lpp_stamped"].passes and "test.dim" not in old.pipelines["testplugin.lpp_stamped"].passes

    images = {(reg, pipe): _render(registry_, stage, pipe) for reg, registry_ in (("old", old), ("new", new))
              for pipe in ("lpp", "testplugin.lpp_stamped")}
    assert images["old", "lpp"].shape == (48, 64, 3)
    stamp = int(64 * STAMP_U)  # pixel columns whose centre has u < STAMP_U
    scale = 255.0 if images["old", "lpp"].max() > 1.5 else 1.0
    for reg in ("old", "new"):
        stamped, plain = images[reg, "testplugin.lpp_stamped"], images[reg, "lpp"]
        np.testing.assert_array_equal(stamped[:, stamp:], plain[:, stamp:])  # lpp, unchanged, outside the stamp
        np.testing.assert_allclose(stamped[:, :stamp], np.broadcast_to(np.array(STAMP_RGB) * scale, stamped[:, :stamp].shape))
        assert np.abs(plain[:, :stamp] - stamped[:, :stamp]).max() > 0.2 * scale  # the stamp covers a lit image
    # the upgraded lpp's dimming reached the extension: every lit pixel darker, by a clear margin
    before, after = images["old", "testplugin.lpp_stamped"][:, stamp:], images["new", "testplugin.lpp_stamped"][:, stamp:]
    lit = before > 0.05 * scale
    assert lit.mean() > 0.1  # the plane under the light
    assert (after <= before + scale / 255).all()
    assert (after[lit] / before[lit]).mean() < 0.7
