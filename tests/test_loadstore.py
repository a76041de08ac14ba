"""Load/store actions and the tile memory model (passkit/core/graph/loadstore.py, docs/loadstore.md).

The rules on small graphs of in-test passes (no GL); the light pre-pass figures under
iphone4s against a table derived here by hand; ``passkit graph`` / ``passkit check``;
and on GL: the built-in pipelines render the same bytes with invalidation off, on
and with ``poison`` (every attachment whose contents the plan calls undefined filled
with garbage, as a tile-based GPU may leave it), while a pass that declares a wrong
``overwrite`` is caught by the poison.
"""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from conftest import make_stage
from scenes import tiny_profile

from passkit import Pass, PasskitError, Pipeline
from passkit.core.graph.compile import BACKBUFFER, Size, compile_graph
from passkit.core.graph.loadstore import CLEAR, DISCARD, DONT_CARE, LOAD, POISON_DEPTH, STORE
from passkit.core.registry import build_registry
from passkit.core.config.profile import ProfileRegistry
from passkit.core.renderer import Session
from passkit.core.config.settings import resolve_settings

SETTINGS = resolve_settings({}, [])
SMALL = Size.fixed(8, 4)  # 32 texels: 128 bytes of rgba8, 256 of rgba16f


def make_pass(name, *, creates=(), reads=(), writes=(), fbs=None):
    """A Pass class declaring exactly what it is told; ``fbs``: ``{framebuffer: builder.framebuffer keyword arguments}``."""

    def setup(self, builder, settings, prof):
        for res, fmt, size in creates:
            builder.create(res, fmt, size)
        for res in reads:
            builder.read(res)
        for res in writes:
            builder.write(res)
        for fb, kwargs in (fbs or {}).items():
            builder.framebuffer(fb, **kwargs)

    return type(name.replace(".", "_"), (Pass,), {"name": name, "setup": setup})


def compile_(passes, outputs=()):
    registry = {cls.name: cls for cls in passes}
    prof = ProfileRegistry().resolve("desktop").with_resolution((8, 4))
    return compile_graph(Pipeline("test", tuple(registry)), registry, prof, SETTINGS, tuple(outputs))


def actions(graph) -> dict[str, dict[str, tuple[str, str]]]:
    """pass -> {attachment: (load, store)} (a resource in two framebuffers of a pass: the last one)."""
    return {t.name: {a.resource: (a.load, a.store) for fb in t.framebuffers for a in fb.attachments} for t in graph.load_store().passes}


def present(source="t", name="t.present"):
    return make_pass(name, reads=[source], fbs={"out": dict(color=[BACKBUFFER], overwrite=True)})


# --------------------------------------------------------------------------- the rules


def test_clear_declared_clears_nothing_earlier_is_dont_care_a_later_draw_loads():
    a = make_pass("t.a", creates=[("t", "rgba8", SMALL), ("u", "rgba8", SMALL)], fbs={"fa": dict(color=["t"], clear=True), "fu": dict(color=["u"])})
    b = make_pass("t.b", reads=["u"], writes=["t"], fbs={"fb": dict(color=["t"])})  # draws over t, blending or in part
    graph = compile_([a, b, present()])
    assert actions(graph) == {
        "t.a": {"t": (CLEAR, STORE), "u": (DONT_CARE, STORE)},
        "t.b": {"t": (LOAD, STORE)},
        "t.present": {BACKBUFFER: (DONT_CARE, STORE)},  # overwritten in full; the back buffer is an output
    }


def test_store_depends_on_the_next_use_only():
    a = make_pass("t.a", creates=[("t", "rgba8", SMALL)], fbs={"fa": dict(color=["t"], clear=True)})
    b = make_pass("t.b", writes=["t"], fbs={"fb": dict(color=["t"], clear=True)})
    graph = compile_([a, b, present()])
    assert actions(graph)["t.a"]["t"] == (CLEAR, DISCARD)  # t.b clears it: what t.a drew is never used
    assert actions(graph)["t.b"]["t"] == (CLEAR, STORE)
    b_over = make_pass("t.b", writes=["t"], fbs={"fb": dict(color=["t"], overwrite=True)})
    assert actions(compile_([a, b_over, present()]))["t.a"]["t"] == (CLEAR, DISCARD)


def test_depth_is_discarded_after_its_last_test_unless_it_is_an_output():
    a = make_pass("t.a", creates=[("t", "rgba8", SMALL), ("d", "depth24", SMALL)], fbs={"fa": dict(color=["t"], depth="d", clear=True)})
    b = make_pass("t.b", writes=["t"], fbs={"fb": dict(color=["t"], depth="d", depth_writes=False)})
    graph = compile_([a, b, present()])
    assert actions(graph)["t.a"] == {"t": (CLEAR, STORE), "d": (CLEAR, STORE)}
    assert actions(graph)["t.b"] == {"t": (LOAD, STORE), "d": (LOAD, DISCARD)}
    kept = compile_([a, b, present()], outputs=["d"])
    assert actions(kept)["t.b"]["d"] == (LOAD, STORE)
    point = kept.load_store().of("t.b").framebuffers[0].attachments[1]
    assert point.point == "depth" and point.needed_after


def test_a_pass_sampling_what_it_drew_stores_it():
    """The csm.blur pattern: h overwrites tmp, v samples tmp into t; nothing after the pass reads tmp."""
    blur = make_pass(
        "t.blur", creates=[("tmp", "rgba8", SMALL), ("t", "rgba8", SMALL)],
        fbs={"h": dict(color=["tmp"], overwrite=True, samples_after=True), "v": dict(color=["t"], overwrite=True)},
    )
    graph = compile_([blur, present()])
    assert actions(graph)["t.blur"] == {"tmp": (DONT_CARE, STORE), "t": (DONT_CARE, STORE)}
    assert not graph.load_store().of("t.blur").framebuffers[0].attachments[0].needed_after  # invalidated after the pass
    assert graph.load_store().of("t.blur").bytes_loaded == 128  # tmp sampled once
    undeclared = make_pass("t.blur", creates=[("tmp", "rgba8", SMALL), ("t", "rgba8", SMALL)], fbs={"h": dict(color=["tmp"]), "v": dict(color=["t"])})
    assert actions(compile_([undeclared, present()]))["t.blur"]["tmp"] == (DONT_CARE, DISCARD)  # the graph cannot see the sampling


def test_a_resource_in_two_framebuffers_of_a_pass_loads_and_stores_in_both():
    a = make_pass("t.a", creates=[("t", "rgba8", SMALL), ("u", "rgba8", SMALL), ("d", "depth24", SMALL)],
                  fbs={"one": dict(color=["t"], depth="d"), "two": dict(color=["u"], depth="d")})
    graph = compile_([a, present("t", "t.p1"), present("u", "t.p2")])
    fbs = graph.load_store().of("t.a").framebuffers
    assert [(x.resource, x.load, x.store) for fb in fbs for x in fb.attachments] == [
        ("t", DONT_CARE, STORE), ("d", LOAD, STORE), ("u", DONT_CARE, STORE), ("d", LOAD, STORE),
    ]


def test_a_pass_writing_without_a_framebuffer_keeps_the_contents():
    """A texture upload or copy into ``t`` may keep part of it: the earlier draw is stored."""
    a = make_pass("t.a", creates=[("t", "rgba8", SMALL)], fbs={"fa": dict(color=["t"], clear=True)})
    b = make_pass("t.b", writes=["t"])
    assert actions(compile_([a, b, present()]))["t.a"]["t"] == (CLEAR, STORE)


def test_traffic_by_hand():
    """t (rgba16f 8x4 = 256 B), d (depth24 8x4 = 128 B), back buffer rgba8 8x4 = 128 B."""
    a = make_pass("t.a", creates=[("t", "rgba16f", SMALL), ("d", "depth24", SMALL)], fbs={"fa": dict(color=["t"], depth="d", clear=True)})
    b = make_pass("t.b", writes=["t"], fbs={"fb": dict(color=["t"], depth="d", depth_writes=False)})
    graph = compile_([a, b, present()])
    plan = graph.load_store()
    assert (plan.of("t.a").bytes_loaded, plan.of("t.a").bytes_stored) == (0, 256 + 128)  # clears load nothing
    assert (plan.of("t.b").bytes_loaded, plan.of("t.b").bytes_stored) == (256 + 128, 256)  # depth discarded
    assert (plan.of("t.present").bytes_loaded, plan.of("t.present").bytes_stored) == (256, 128)  # samples t, stores the back buffer
    assert plan.bytes_per_frame == 384 + 640 + 384
    data = graph.as_dict()
    assert data["bytes_per_frame"] == plan.bytes_per_frame
    assert data["passes"][1]["load_store"] == {"fb": {"t": {"point": "color0", "load": LOAD, "store": STORE}, "d": {"point": "depth", "load": LOAD, "store": DISCARD}}}


@pytest.mark.parametrize(
    "kwargs, needle",
    [
        (dict(color=["t"], clear=["u"]), "framebuffer 'fa' clears 'u', which it does not attach (it attaches: t)"),
        (dict(color=["t"], clear=True, overwrite=["t"]), "declares 't' both cleared and overwritten"),
        (dict(color=["t"], depth="d", depth_writes=False, clear=True), "clears 'd', which it attaches with depth_writes=False"),
        (dict(color=["t"], samples_after=["d"]), "samples after drawing 'd', which it does not attach"),
        (dict(color=["t"], depth="d", depth_writes=False, samples_after=True), "samples after drawing 'd', which it attaches with depth_writes=False"),
    ],
)
def test_bad_declarations_name_the_pass_framebuffer_and_attachment(kwargs, needle):
    a = make_pass("t.a", creates=[("t", "rgba8", SMALL), ("u", "rgba8", SMALL), ("d", "depth24", SMALL)], fbs={"fa": kwargs})
    with pytest.raises(PasskitError, match="pass 't.a'") as err:
        compile_([a, present()])
    assert needle in str(err.value)


# --------------------------------------------------------------------------- the light pre-pass by hand


#: The sample stages' post look (stages/make_stages.py LOOK): bloom is on, as in "Light Pre Pass Renderer on iPhone".
SAMPLE_LOOK = {"post.tonemap.curve": "filmic", "post.bloom.intensity": 0.3, "post.photofilter.density": 0.25}


def builtin_graph(pipeline: str, profile_name: str, outputs=()):
    """The built-in pipeline's graph under a built-in profile and the sample stages' look."""
    reg = build_registry()
    prof = reg.profiles.resolve(profile_name)
    pipe = reg.pipelines[pipeline]
    settings = resolve_settings(reg.declared_settings(), [("pipeline", pipe.settings), ("profile", prof.settings), ("stage", SAMPLE_LOOK)])
    return compile_graph(pipe, reg.passes, prof, settings, tuple(outputs)), settings


def test_lpp_figures_under_iphone4s_by_hand():
    """Every attachment's actions and every pass's bytes, derived from the profile's sizes and the formats.

    iphone4s: internal 360x300, back buffer 480x320, half-float targets and depth textures, so the
    G-buffer is rgba16f normals + a depth24_stencil8 depth texture, copied into rgba8 for the light
    pass; 4 cascades of 256^2 in one depth24 atlas; bloom at 1/2, 1/4, 1/8 of the internal size
    (75 / 2 rounds to 38).
    """
    graph, settings = builtin_graph("lpp", "iphone4s")
    assert graph.profile.internal == (360, 300) and graph.profile.backbuffer == (480, 320)
    assert (settings["csm.cascades"], settings["csm.size"], settings["post.combined"]) == (4, 256, True)
    rgba8, rgba16f, depth = 4, 8, 4  # bytes per texel
    px = 360 * 300
    G, D, C, L, S, M = px * rgba16f, px * depth, px * rgba8, px * rgba16f, px * rgba16f, px * rgba8  # G-buffer, depth, its copy, light, scene, masks
    A = 1024 * 256 * depth  # the atlas
    B0, B1, B2 = 180 * 150 * rgba16f, 90 * 75 * rgba16f, 45 * 38 * rgba16f
    P = px * rgba16f  # post_graded
    BB = 480 * 320 * rgba8
    bloom = 2 * (B0 + B1 + B2)  # each level and its _down target
    expected = {  # pass: ({attachment: (load, store)}, bytes loaded, bytes stored)
        "lpp.gbuffer": ({"gbuffer": (CLEAR, STORE), "depth": (CLEAR, STORE)}, 0, G + D),
        "lpp.depth_copy": ({"depth_copy": (DONT_CARE, STORE)}, D, C),  # samples depth, draws it in full
        "csm.shadowmap": ({"shadow_atlas": (CLEAR, STORE)}, 0, A),
        "csm.mask": ({"shadow_mask_raw": (CLEAR, STORE)}, D + A, M),  # samples depth and the atlas
        # cleared, then drawn inside the covered rectangle (docs/csm.md); samples raw and tmp
        "csm.blur": ({"shadow_mask_tmp": (CLEAR, STORE), "shadow_mask": (CLEAR, STORE)}, M + M, M + M),
        "lpp.lights": ({"light_buffer": (CLEAR, STORE), "depth": (LOAD, STORE)}, G + C + M + D, L + D),  # samples G-buffer, copy, mask; tests depth
        "lpp.material": ({"scene_hdr": (CLEAR, STORE), "depth": (LOAD, STORE)}, L + D, S + D),
        "shlight.dome": ({"scene_hdr": (LOAD, STORE)}, D + S, S),  # samples depth, draws the dome over what is there
        "forward.transparent": ({"scene_hdr": (LOAD, STORE), "depth": (LOAD, DISCARD)}, A + S + D, S),  # the last depth test
        "post.bloom": ({n: (DONT_CARE, STORE) for n in ("bloom0_down", "bloom0", "bloom1_down", "bloom1", "bloom2_down", "bloom2")}, S + bloom, bloom),
        # post.grade = internal: every internal texel graded into post_graded, sampled by the upsample
        "post.present": ({"post_graded": (DONT_CARE, STORE), BACKBUFFER: (DONT_CARE, STORE)}, S + B0 + P, P + BB),
    }
    plan = graph.load_store()
    assert [t.name for t in plan.passes] == list(expected)
    assert actions(graph) == {name: acts for name, (acts, _, _) in expected.items()}
    assert {t.name: (t.bytes_loaded, t.bytes_stored) for t in plan.passes} == {name: (lo, st) for name, (_, lo, st) in expected.items()}
    assert plan.bytes_per_frame == sum(lo + st for _, lo, st in expected.values()) == 19_798_848 + 360 * 300 * (4 + 2 * 8) + 2 * P
    by_pass = {p["name"]: p for p in graph.as_dict()["passes"]}
    assert by_pass["forward.transparent"]["bytes_loaded"] == A + S + D
    assert graph.as_dict()["bytes_per_frame"] == 19_798_848 + 360 * 300 * (4 + 2 * 8) + 2 * P


def test_requesting_depth_as_an_aov_stores_it_after_its_last_test():
    graph, _ = builtin_graph("lpp", "iphone4s", outputs=["depth"])
    assert actions(graph)["forward.transparent"]["depth"] == (LOAD, STORE)


@pytest.mark.slow
def test_graph_and_check_commands_show_the_actions(cli_env, tmp_path):
    stage = make_stage(tmp_path)

    def run(*args):
        proc = subprocess.run([sys.executable, "-m", "passkit", *map(str, args)], capture_output=True, text=True, timeout=300, cwd=tmp_path, env=cli_env)
        assert proc.returncode == 0, proc.stderr
        return proc.stdout

    text = run("graph", stage, "--profile", "iphone4s", "--pipeline", "forward")
    assert "load/store scene_hdr load/store, depth load/discard" in text  # forward.transparent: the last depth test
    assert "load/store depth clear/store" in text  # forward.depth
    data = json.loads(run("graph", stage, "--profile", "iphone4s", "--pipeline", "forward", "--json"))
    assert data["bytes_per_frame"] == sum(p["bytes_loaded"] + p["bytes_stored"] for p in data["passes"]) > 0
    assert f"memory traffic per frame (tile model, docs/loadstore.md): {data['bytes_per_frame']} bytes" in text
    assert data["passes"][-1]["load_store"] == {  # post.present: the internal grade (post.grade), then the back buffer
        "graded": {"post_graded": {"point": "color0", "load": DONT_CARE, "store": STORE}},
        "out": {BACKBUFFER: {"point": "color0", "load": DONT_CARE, "store": STORE}},
    }
    check = run("check", stage, "--profile", "iphone4s", "--pipeline", "forward")
    assert "glDiscardFramebufferEXT (GL_EXT_discard_framebuffer)" in check.splitlines()[1]


# --------------------------------------------------------------------------- on GL


class Fill(Pass):
    """Clears ``t`` (rgba8, back-buffer size) to a colour and its depth ``t_depth`` to 1."""

    name = "t.fill"

    def setup(self, builder, settings, profile):
        builder.create("t", "rgba8", Size.backbuffer())
        builder.create("t_depth", "depth24", Size.backbuffer())
        builder.framebuffer("f", color=["t"], depth="t_depth", clear=True)

    def execute(self, ctx, scene):
        fbo = ctx.framebuffer("f")
        fbo.use()
        fbo.clear(0.25, 0.5, 0.75, 1.0, depth=1.0)


class Half(Pass):
    """Clears the left half of ``t`` to red: a draw that covers part of its target, so it needs ``load``."""

    name = "t.half"
    declare: dict = {}  # the framebuffer's clear/overwrite declaration, set by each test

    def setup(self, builder, settings, profile):
        builder.framebuffer("h", color=["t"], **self.declare)

    def execute(self, ctx, scene):
        w, h = ctx.size("t")
        ctx.framebuffer("h").clear(1.0, 0.0, 0.0, 1.0, viewport=(0, 0, w // 2, h))


class Copy(Pass):
    """Copies ``t``'s texels into the back buffer (declared as a read and a write, no framebuffer)."""

    name = "t.copy"

    def setup(self, builder, settings, profile):
        builder.read("t")
        builder.write(BACKBUFFER)

    def execute(self, ctx, scene):
        ctx.texture(BACKBUFFER).write(ctx.texture("t").read())


def run_small(tmp_path, mode: str, declare: dict, outputs=()):
    reg = build_registry()
    for cls in (Fill, Half, Copy):
        reg.passes[cls.name] = cls
    reg.pipelines["t.loadstore"] = Pipeline("t.loadstore", ("t.fill", "t.half", "t.copy"))
    Half.declare = declare
    session = Session(str(make_stage(tmp_path, render_settings=False)), str(tiny_profile(tmp_path, 16, 8)), "t.loadstore", overrides={"graph.loadstore": mode}, registry=reg)
    graph = session.compile(outputs)
    session.prepare(graph)
    try:
        session.draw(graph, session.scene_at(session.default_time()))
        return {name: session.read(name) for name in (BACKBUFFER, "t_depth")}
    finally:
        session.close()


@pytest.mark.gl
def test_poison_catches_a_pass_that_declares_a_wrong_overwrite(tmp_path):
    right = {"off": run_small(tmp_path, "off", {}), "poison": run_small(tmp_path, "poison", {})}
    assert np.array_equal(right["off"][BACKBUFFER], right["poison"][BACKBUFFER])
    assert np.allclose(right["off"][BACKBUFFER][:, 8:, :3], [0.25, 0.5, 0.75], atol=1 / 255)  # t.fill's half, loaded by t.half
    wrong = run_small(tmp_path, "poison", {"overwrite": True})  # t.half claims to cover t: t.fill's half is undefined
    assert np.allclose(wrong[BACKBUFFER][:, 8:], [1.0, 0.0, 1.0, 0.5], atol=1 / 255)  # the poison colour, clamped to rgba8
    assert np.allclose(wrong[BACKBUFFER][:, :8, :3], [1.0, 0.0, 0.0])  # what t.half drew is right either way


@pytest.mark.gl
def test_poison_after_the_last_use_spares_what_is_needed(tmp_path):
    """``t_depth`` is dead after t.fill: discarded (poisoned here); requested as an output it is stored."""
    assert np.all(run_small(tmp_path, "off", {})["t_depth"] == 1.0)
    assert np.all(run_small(tmp_path, "poison", {})["t_depth"] == POISON_DEPTH)
    assert np.all(run_small(tmp_path, "poison", {}, outputs=["t_depth"])["t_depth"] == 1.0)


GLASS_LAYER = """#usda 1.0
(
    subLayers = [@{base}@]
)
over "World"
{{
    def Sphere "Glass" (
        prepend apiSchemas = ["MaterialBindingAPI"]
    )
    {{
        double radius = 0.5
        double3 xformOp:translate = (0.6, 0.9, 0.6)
        uniform token[] xformOpOrder = ["xformOp:translate"]
        rel material:binding = </World/GlassLook>
    }}
    def Material "GlassLook"
    {{
        token outputs:surface.connect = </World/GlassLook/S.outputs:surface>
        def Shader "S"
        {{
            uniform token info:id = "UsdPreviewSurface"
            color3f inputs:diffuseColor = (0.2, 0.4, 0.9)
            float inputs:opacity = 0.6
            token outputs:surface
        }}
    }}
}}
over "Render"
{{
    over "Settings"
    {{
        uniform int2 resolution = (96, 64)
    }}
}}
"""


@pytest.fixture(scope="module")
def glass_stage(tmp_path_factory):
    """stages/basic.usda (shadowed sun, point lights, dome) with a blended sphere, at 96x64."""
    from conftest import TESTS

    path = tmp_path_factory.mktemp("loadstore") / "glass.usda"
    path.write_text(GLASS_LAYER.format(base=(TESTS.parent / "stages" / "basic.usda").as_posix()))
    return path


@pytest.mark.gl
@pytest.mark.parametrize(
    "pipeline, profile, overrides, aovs",
    [
        ("lpp", "iphone4s", {}, ()),
        ("lpp", "iphone4", {}, ("shadow_mask",)),  # rgba8 targets, no shadow samplers
        ("lpp", "desktop", {"lpp.stencil": "off", "post.combined": "false"}, ()),
        ("forward", "desktop", {}, ("normals", "depth")),
    ],
)
def test_results_are_the_same_with_invalidation_off_on_and_poisoned(glass_stage, pipeline, profile, overrides, aovs):
    frames = {}
    for mode in ("off", "invalidate", "poison"):
        session = Session(str(glass_stage), profile, pipeline, overrides={**overrides, "graph.loadstore": mode})
        graph = session.compile(aovs)
        session.prepare(graph)
        try:
            scene = session.scene_at(session.default_time())
            gl = session._device.gl
            gl.error  # reading the flag resets it: what allocation left there is not the frame's
            session.draw(graph, scene)
            assert session._resources.invalidator.mode == mode  # this context has glInvalidateFramebuffer
            assert gl.error == "GL_NO_ERROR"  # every invalidation named valid attachments
            frames[mode] = {name: session.read(name) for name in (BACKBUFFER, *aovs)}
        finally:
            session.close()
    assert frames["off"][BACKBUFFER].std() > 0.02  # a picture, not a clear colour
    for mode in ("invalidate", "poison"):
        for name in (BACKBUFFER, *aovs):
            assert np.array_equal(frames[mode][name], frames["off"][name]), (mode, name)


@pytest.mark.gl
def test_the_lpp_depth_is_really_discarded_after_the_transparent_pass(glass_stage):
    """Poisoned after its last use unless requested: the plan's discards act on the built-in pipeline."""
    reads = {}
    for outputs in ((), ("depth",)):
        session = Session(str(glass_stage), "iphone4s", "lpp", overrides={"graph.loadstore": "poison"})
        graph = session.compile(outputs)
        session.prepare(graph)
        try:
            session.draw(graph, session.scene_at(session.default_time()))
            reads[outputs] = session.read("depth")
        finally:
            session.close()
    assert np.all(reads[()] == POISON_DEPTH)
    assert 0.0 < reads[("depth",)].min() < reads[("depth",)].max() <= 1.0
