"""Plugin discovery through entry points, hook errors, stage modifiers, and the test plugin's passes running for real."""

from __future__ import annotations

import importlib
import subprocess
import sys
import types

import numpy as np
import pytest
from pxr import Sdf, Usd

import passkit
from passkit import PasskitError, Pass, Pipeline, StageModifier
from passkit.core.scene.modifiers import apply_modifiers, order_modifiers
from passkit.core.registry import build_registry, discover, plugin_manager
from passkit.core.config.settings import resolve_settings

from conftest import TINY_PROFILE, make_stage

TESTPLUGIN_PASSES = {"testplugin.mrt", "testplugin.resolve", "testplugin.bits"}
TESTPLUGIN_PIPELINES = {"testplugin.mrt_demo", "testplugin.glsl330_demo"}


# --------------------------------------------------------------------------- discovery


def test_builtins_are_discovered_through_entry_points():
    pm, found = discover()
    assert {"forward", "post"} <= set(found)
    assert found["forward"] == "passkit_forward (passkit)"
    assert found["post"] == "passkit_post (passkit)"
    assert pm.has_plugin("forward") and pm.has_plugin("post")


def test_builtin_registry():
    reg = build_registry()
    assert {"forward.shade", "post.present"} <= set(reg.passes)
    assert "forward" in reg.pipelines
    assert {"forward.shade", "post.present"} <= set(reg.pipelines["forward"].passes)
    assert reg.provider["pass:forward.shade"] == "forward"
    assert reg.provider["pass:post.present"] == "post"
    assert reg.provider["pipeline:forward"] == "forward"
    assert {"post.exposure", "post.gamma"} <= set(reg.declared_settings())


def test_testplugin_is_not_installed_in_the_environment():
    # the session fixture installs it into a temporary --target only
    reg = build_registry()
    assert not TESTPLUGIN_PASSES & set(reg.passes)
    assert TINY_PROFILE not in reg.profiles.names()


def test_testplugin_is_discovered_through_entry_points(with_testplugin):
    _, found = discover()
    assert found["testplugin"] == "passkit_testplugin (passkit-testplugin)"
    mod = importlib.import_module("passkit_testplugin")
    assert str(with_testplugin) in mod.__file__  # imported from the pip --target folder, not the source tree


def test_testplugin_contributions(plugin_registry):
    reg = plugin_registry
    assert TESTPLUGIN_PASSES <= set(reg.passes)
    assert TESTPLUGIN_PIPELINES <= set(reg.pipelines)
    assert reg.pipelines["testplugin.mrt_demo"].passes == ("testplugin.mrt", "testplugin.resolve")
    assert {"testplugin.tag", "testplugin.reader"} <= set(reg.modifiers)
    assert TINY_PROFILE in reg.profiles.names()
    for name in TESTPLUGIN_PASSES:
        assert reg.provider[f"pass:{name}"] == "testplugin"
    for name in TESTPLUGIN_PIPELINES:
        assert reg.provider[f"pipeline:{name}"] == "testplugin"
    assert reg.provider[f"profile:{TINY_PROFILE}"] == "testplugin"
    assert reg.provider["modifier:testplugin.tag"] == "testplugin"
    assert reg.provider["modifier:testplugin.reader"] == "testplugin"
    assert reg.provider["pass:forward.shade"] == "forward"  # the built-ins are still there
    assert "testplugin.tag_value" in reg.declared_settings()  # modifier settings are declared settings


def test_testplugin_profile(plugin_registry):
    tiny = plugin_registry.profiles.resolve(TINY_PROFILE)
    desktop = plugin_registry.profiles.resolve("desktop")
    assert tiny.name == TINY_PROFILE
    assert tiny.backbuffer == (64, 48)
    assert tiny.internal == (32, 24)
    assert tiny.caps == desktop.caps
    assert tiny.settings == desktop.settings


# --------------------------------------------------------------------------- hook errors


class _Exploder:
    @passkit.hookimpl
    def passkit_passes(self):
        raise RuntimeError("boom")


def test_raising_hook_names_the_plugin():
    pm = plugin_manager()
    pm.register(_Exploder(), name="exploder")
    with pytest.raises(PasskitError, match=r"plugin 'exploder' raised in hook passkit_passes: RuntimeError: boom"):
        build_registry(pm, {})


def _pm_with(**plugins):
    """A plugin manager with one object per plugin name, each implementing one hook that returns ``result``."""
    pm = plugin_manager()
    for plugin_name, (hook, result) in plugins.items():

        def impl(result=result):
            return result

        impl.__name__ = hook
        pm.register(types.SimpleNamespace(**{hook: passkit.hookimpl(impl)}), name=plugin_name)
    return pm


class _Named(Pass):
    name = "dup.pass"


class _Unnamed(Pass):
    pass


@pytest.mark.parametrize(
    "hook, result, message",
    [
        ("passkit_passes", _Named, r"plugin 'p1': hook passkit_passes must return a list, got type"),
        ("passkit_passes", [object], r"plugin 'p1': passkit_passes returned .*not a named Pass subclass"),
        ("passkit_passes", [_Unnamed], r"plugin 'p1': passkit_passes returned .*not a named Pass subclass"),
        ("passkit_pipelines", [("x", ("a",))], r"plugin 'p1': passkit_pipelines returned .*not a Pipeline"),
        ("passkit_profiles", ["/nonexistent/where.toml"], r"plugin 'p1': profile file not found: /nonexistent/where.toml"),
        ("passkit_stage_modifiers", [StageModifier], r"plugin 'p1': passkit_stage_modifiers returned .*not a named StageModifier instance"),
    ],
)
def test_bad_hook_results_name_the_plugin(hook, result, message):
    with pytest.raises(PasskitError, match=message):
        build_registry(_pm_with(p1=(hook, result)), {})


def test_duplicate_registration_names_both_plugins():
    pm = _pm_with(p1=("passkit_passes", [_Named]), p2=("passkit_passes", [_Named]))
    with pytest.raises(PasskitError, match=r"pass 'dup.pass' is registered by both plugin 'p[12]' and plugin 'p[12]'") as info:
        build_registry(pm, {})
    assert "'p1'" in str(info.value) and "'p2'" in str(info.value)


def test_duplicate_pipeline_names_both_plugins():
    pipe = Pipeline("same", ("a",))
    pm = _pm_with(p1=("passkit_pipelines", [pipe]), p2=("passkit_pipelines", [pipe]))
    with pytest.raises(PasskitError, match=r"pipeline 'same' is registered by both plugin") as info:
        build_registry(pm, {})
    assert "'p1'" in str(info.value) and "'p2'" in str(info.value)


def test_hook_results_keep_plugin_registration_order():
    first = Pipeline("from.first", ("a",))
    second = Pipeline("from.second", ("a",))
    reg = build_registry(_pm_with(p1=("passkit_pipelines", [first]), p2=("passkit_pipelines", [second])), {})
    assert list(reg.pipelines) == ["from.first", "from.second"]


def test_conflicting_setting_declarations():
    from passkit import Setting

    class A(Pass):
        name = "a.a"
        settings = (Setting("shared.k", 1, "one", kind=int),)

    class B(Pass):
        name = "b.b"
        settings = (Setting("shared.k", 2, "two", kind=int),)

    reg = build_registry(_pm_with(p1=("passkit_passes", [A, B])), {})
    with pytest.raises(PasskitError, match=r"setting 'shared.k' is declared twice"):
        reg.declared_settings()


def _broken_dist(tmp_path, module_source: str | None, module="passkit_broken_plugin_xyz"):
    """A hand-made installed distribution: .dist-info with a passkit entry point, plus its module."""
    site = tmp_path / "site"
    info = site / "passkit_broken-0.1.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: passkit-broken\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(f"[passkit]\nbroken = {module}\n")
    if module_source is not None:
        (site / f"{module}.py").write_text(module_source)
    return site


@pytest.mark.parametrize(
    "source, why",
    [
        ('raise RuntimeError("kaboom at import")\n', "RuntimeError: kaboom at import"),
        ("def oops(:\n", "SyntaxError"),
        (None, "ModuleNotFoundError"),
    ],
    ids=["raises", "syntax", "missing"],
)
def test_entry_point_that_fails_to_import_names_it(tmp_path, monkeypatch, source, why):
    site = _broken_dist(tmp_path, source)
    monkeypatch.syspath_prepend(str(site))
    importlib.invalidate_caches()
    with pytest.raises(PasskitError) as info:
        build_registry()
    msg = str(info.value)
    assert msg.startswith("plugin 'broken' (passkit_broken_plugin_xyz) failed to load: ")
    assert why in msg
    assert "\n" not in msg


def test_cli_names_a_broken_plugin(tmp_path):
    site = _broken_dist(tmp_path, 'raise RuntimeError("kaboom")\n')
    proc = subprocess.run(
        [sys.executable, "-m", "passkit", "passes"], capture_output=True, text=True, timeout=300, env={**_env(), "PYTHONPATH": str(site)}
    )
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("passkit: error: plugin 'broken'")
    assert "Traceback" not in proc.stderr


def _env():
    import os

    return {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}


# --------------------------------------------------------------------------- stage modifiers


class _Mod(StageModifier):
    def __init__(self, name, reads=(), writes=(), action=None, applies=True):
        self.name = name
        self.reads = tuple(reads)
        self.writes = tuple(writes)
        self._action = action
        self._applies = applies

    def applies(self, stage, settings):
        return self._applies

    def modify(self, stage, time, settings):
        if self._action:
            self._action(stage)


def test_order_by_reads_and_writes():
    a = _Mod("a", reads=["lights"])
    b = _Mod("b", writes=["lights"], reads=["skel"])
    c = _Mod("c", writes=["skel"])
    d = _Mod("d")
    assert [m.name for m in order_modifiers([a, b, c, d])] == ["c", "b", "a", "d"]
    # ties keep registration order
    assert [m.name for m in order_modifiers([d, _Mod("e"), _Mod("f")])] == ["d", "e", "f"]


def test_modifier_cycle_is_an_error():
    a = _Mod("a", reads=["x"], writes=["y"])
    b = _Mod("b", reads=["y"], writes=["x"])
    with pytest.raises(PasskitError, match=r"cycle: a, b"):
        order_modifiers([a, b, _Mod("free")])


def test_testplugin_modifiers_run_in_dependency_order(plugin_registry, tmp_path):
    reg = plugin_registry
    registered = [name for name in reg.modifiers if name.startswith("testplugin.")]
    assert registered == ["testplugin.reader", "testplugin.tag"]  # the "wrong" order
    stage = Usd.Stage.Open(str(make_stage(tmp_path)))
    settings = resolve_settings(reg.declared_settings(), [("--set", {"testplugin.tag_value": "hello"})])
    ran = apply_modifiers(stage, reg.modifiers.values(), Usd.TimeCode.Default(), settings)
    assert ran.index("testplugin.tag") < ran.index("testplugin.reader")
    prim = stage.GetPrimAtPath("/PasskitTestplugin")
    assert prim.GetAttribute("testplugin:tag").Get() == "hello"
    assert prim.GetAttribute("testplugin:seen").Get() == "hello"  # the reader saw the tag
    # authored in the session layer only
    assert stage.GetSessionLayer().GetPrimAtPath("/PasskitTestplugin") is not None
    assert stage.GetRootLayer().GetPrimAtPath("/PasskitTestplugin") is None


def test_modifiers_edit_only_the_session_layer(plugin_registry, tmp_path):
    path = make_stage(tmp_path)
    before = path.read_bytes()
    stage = Usd.Stage.Open(str(path))
    settings = resolve_settings(plugin_registry.declared_settings(), [])
    apply_modifiers(stage, plugin_registry.modifiers.values(), Usd.TimeCode.Default(), settings)
    assert not stage.GetRootLayer().dirty
    assert stage.GetSessionLayer().dirty
    assert path.read_bytes() == before
    assert stage.GetPrimAtPath("/PasskitTestplugin").GetAttribute("testplugin:tag").Get() == "tagged"


def test_modifier_editing_the_root_layer_is_refused(tmp_path):
    path = make_stage(tmp_path)
    before = path.read_bytes()
    stage = Usd.Stage.Open(str(path))

    def evil(stage):
        with Usd.EditContext(stage, stage.GetRootLayer()):
            stage.DefinePrim("/Evil", "Xform")

    with pytest.raises(PasskitError, match=r"stage modifier 'tests.evil' edited input layer .*scene\.usda; modifiers may only edit the session layer"):
        apply_modifiers(stage, [_Mod("tests.evil", action=evil)], Usd.TimeCode.Default(), {})
    assert path.read_bytes() == before


def test_modifier_editing_a_sublayer_is_refused(tmp_path):
    sub = tmp_path / "sub.usda"
    sub.write_text('#usda 1.0\ndef Xform "FromSub" {}\n')
    root = tmp_path / "root.usda"
    root.write_text('#usda 1.0\n(\n    subLayers = [@./sub.usda@]\n)\n')
    stage = Usd.Stage.Open(str(root))

    def edit_sub(stage):
        layer = Sdf.Layer.Find(str(sub))
        Sdf.CreatePrimInLayer(layer, "/Sneaky")

    with pytest.raises(PasskitError, match=r"stage modifier 'tests.sneaky' edited input layer .*sub\.usda"):
        apply_modifiers(stage, [_Mod("tests.sneaky", action=edit_sub)], Usd.TimeCode.Default(), {})


def test_modifier_exception_names_it(tmp_path):
    stage = Usd.Stage.Open(str(make_stage(tmp_path)))

    def fail(stage):
        raise ZeroDivisionError("nope")

    with pytest.raises(PasskitError, match=r"stage modifier 'tests.fails' failed: ZeroDivisionError: nope"):
        apply_modifiers(stage, [_Mod("tests.fails", action=fail)], Usd.TimeCode.Default(), {})


@pytest.mark.parametrize("fps", [24, 240])
def test_modifier_time_samples_land_at_the_stage_time_codes_whatever_its_time_codes_per_second(tmp_path, fps):
    """The session layer keeps USD's default 24 time codes per second: a sample a modifier sets at T
    through the Usd API must be read back at T, not at T * fps / 24 (the edit target's time offset)."""
    stage = Usd.Stage.Open(str(make_stage(tmp_path)))
    stage.SetTimeCodesPerSecond(fps)

    class Stamp(StageModifier):
        name = "tests.stamp"

        def modify(self, stage, time, settings):
            attr = stage.GetPrimAtPath("/World/Plane").CreateAttribute("tests:frame", Sdf.ValueTypeNames.Double)
            attr.Set(time.GetValue(), time)

    for t in (1, 2, 3):
        apply_modifiers(stage, [Stamp()], Usd.TimeCode(t), {})
    attr = stage.GetPrimAtPath("/World/Plane").GetAttribute("tests:frame")
    assert attr.GetTimeSamples() == [1.0, 2.0, 3.0]
    assert [attr.Get(t) for t in (1, 2, 3)] == [1.0, 2.0, 3.0]


def test_modifier_that_does_not_apply_is_skipped(tmp_path):
    stage = Usd.Stage.Open(str(make_stage(tmp_path)))
    calls = []
    mods = [_Mod("tests.off", action=lambda s: calls.append("off"), applies=False), _Mod("tests.on", action=lambda s: calls.append("on"))]
    assert apply_modifiers(stage, mods, Usd.TimeCode.Default(), {}) == ["tests.on"]
    assert calls == ["on"]


# --------------------------------------------------------------------------- the test plugin's passes, for real


def _frame(registry, tmp_path, pipeline):
    from passkit.core.renderer import Session

    session = Session(str(make_stage(tmp_path)), TINY_PROFILE, pipeline, registry=registry)
    graph = session.compile()
    session.prepare(graph)
    try:
        session.draw(graph, session.scene_at(session.default_time()))
        return graph, session.read("backbuffer"), {n: session.read(n) for n in graph.resources if n.startswith("testplugin_")}
    finally:
        session.close()


def test_mrt_demo_renders_both_attachments(plugin_registry, tmp_path, gl):
    graph, back, targets = _frame(plugin_registry, tmp_path, "testplugin.mrt_demo")
    assert [p.name for p in graph.passes] == ["testplugin.mrt", "testplugin.resolve"]
    assert back.shape == (48, 64, 4)
    # attachment 0: red everywhere; attachment 1: blue in the top half only
    a, b = targets["testplugin_a"], targets["testplugin_b"]
    assert a.shape == b.shape == (24, 32, 4)
    assert np.allclose(a[..., :3], [1.0, 0.0, 0.0])
    assert np.allclose(b[:10, :, 2], 1.0) and np.allclose(b[-10:, :, 2], 0.0)
    # resolve: (a.r, 0.5, b.b), top row first
    assert np.allclose(back[:20, :, :3], [1.0, 0.5, 1.0], atol=1 / 255 + 1e-6)
    assert np.allclose(back[-20:, :, :3], [1.0, 0.5, 0.0], atol=1 / 255 + 1e-6)


def test_glsl330_demo_renders_a_checkerboard(plugin_registry, tmp_path, gl):
    _, back, _ = _frame(plugin_registry, tmp_path, "testplugin.glsl330_demo")
    h, w = back.shape[:2]
    assert (w, h) == (64, 48)
    ys, xs = np.mgrid[0:h, 0:w]
    gl_y = h - 1 - ys  # read() returns the top row first; gl_FragCoord.y counts from the bottom
    expected = ((xs ^ gl_y) & 1).astype(np.float32)
    assert np.array_equal(back[..., 0], expected)
    assert np.array_equal(back[..., 1], expected)


def test_mrt_demo_is_refused_under_iphone4s_before_any_gl(plugin_registry, tmp_path):
    from passkit.core.renderer import Session

    session = Session(str(make_stage(tmp_path)), "iphone4s", "testplugin.mrt_demo", registry=plugin_registry)
    with pytest.raises(passkit.CapabilityError) as info:
        session.compile()
    assert (info.value.pass_name, info.value.resource, info.value.capability) == ("testplugin.mrt", "mrt", "max_draw_buffers")
