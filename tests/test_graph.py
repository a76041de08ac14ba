"""The render graph compiler: ordering, culling, aliasing, producer/cycle errors, capabilities.

No GL: passes here are tiny inline :class:`passkit.Pass` subclasses whose
``setup`` only declares resources.
"""

from __future__ import annotations

import pytest

from passkit import CapabilityError, Pass, PasskitError, Pipeline
from passkit.core.graph.compile import compile_graph
from passkit.resources import BACKBUFFER, Size
from passkit.core.config.profile import ProfileRegistry
from passkit.core.config.settings import resolve_settings

SETTINGS = resolve_settings({}, [])
PROFILES = ProfileRegistry()


def profile(name: str, size: tuple[int, int] | None = None):
    prof = PROFILES.resolve(name)
    return prof.with_resolution(size) if size else prof


def make_pass(name, *, creates=(), reads=(), writes=(), fbs=None, side_effect=False, requires=()):
    """A Pass class declaring exactly what it is told.

    ``creates``: ``(resource, format, Size)``; ``reads``: names or ``(name, compare)``;
    ``fbs``: ``{framebuffer: (colors, depth)}``; ``requires``: ``(capability, detail)``.
    """

    def setup(self, builder, settings, prof):
        for res, fmt, size in creates:
            builder.create(res, fmt, size)
        for item in reads:
            res, compare = (item, False) if isinstance(item, str) else item
            builder.read(res, compare=compare)
        for res in writes:
            builder.write(res)
        for fb, (color, depth) in (fbs or {}).items():
            builder.framebuffer(fb, color=list(color), depth=depth)
        for cap, detail in requires:
            builder.require(cap, detail)
        if side_effect:
            builder.side_effect()

    return type(name.replace(".", "_"), (Pass,), {"name": name, "setup": setup})


def compile_(passes, order=None, prof="desktop", outputs=(), size=None):
    """Compile a pipeline of ``passes`` (listed in ``order`` of names if given)."""
    registry = {cls.name: cls for cls in passes}
    names = tuple(order) if order else tuple(registry)
    prof = prof if not isinstance(prof, str) else profile(prof, size)
    return compile_graph(Pipeline("test", names), registry, prof, SETTINGS, tuple(outputs))


def present(name="t.present", source="a"):
    """A sink: reads ``source``, draws the back buffer."""
    return make_pass(name, reads=[source], fbs={"out": ([BACKBUFFER], None)})


INTERNAL = Size.internal()


# --------------------------------------------------------------------------- ordering


def test_order_follows_dependencies_not_pipeline_listing():
    a = make_pass("t.a", creates=[("a", "rgba8", INTERNAL)], fbs={"fa": (["a"], None)})
    b = make_pass("t.b", creates=[("b", "rgba8", INTERNAL)], reads=["a"], fbs={"fb": (["b"], None)})
    c = present("t.c", "b")
    # listed sink first, source last
    graph = compile_(
        [a, b, c], order=["t.c", "t.b", "t.a"]
    )
    assert [p.name for p in graph.passes] == ["t.a", "t.b", "t.c"]
    assert graph.culled == []
    assert [p.index for p in graph.passes] == [2, 1, 0]  # the nodes remember their pipeline position


def test_writers_run_after_the_creator_and_before_readers():
    make = make_pass("t.make", creates=[("a", "rgba8", INTERNAL)], fbs={"f": (["a"], None)})
    overdraw = make_pass("t.overdraw", writes=["a"])
    sink = present("t.sink", "a")
    graph = compile_([make, overdraw, sink], order=["t.sink", "t.overdraw", "t.make"])
    assert [p.name for p in graph.passes] == ["t.make", "t.overdraw", "t.sink"]


@pytest.mark.parametrize("order", [("t.x", "t.y", "t.z"), ("t.y", "t.x", "t.z"), ("t.z", "t.y", "t.x")])
def test_independent_passes_keep_pipeline_order(order):
    x = make_pass("t.x", creates=[("x", "rgba8", INTERNAL)], fbs={"f": (["x"], None)})
    y = make_pass("t.y", creates=[("y", "rgba8", INTERNAL)], fbs={"f": (["y"], None)})
    z = make_pass("t.z", reads=["x", "y"], fbs={"out": ([BACKBUFFER], None)})
    graph = compile_([x, y, z], order=order)
    names = [p.name for p in graph.passes]
    assert names[-1] == "t.z"
    expected_first_two = [n for n in order if n != "t.z"]
    assert names[:2] == expected_first_two


# --------------------------------------------------------------------------- culling


def _source_and_sink():
    a = make_pass("t.a", creates=[("a", "rgba8", INTERNAL)], fbs={"fa": (["a"], None)})
    return a, present("t.present", "a")


def test_pass_whose_output_nothing_reads_is_culled():
    a, sink = _source_and_sink()
    dead = make_pass("t.dead", creates=[("dead", "rgba8", INTERNAL)], fbs={"fd": (["dead"], None)})
    graph = compile_([a, dead, sink])
    assert graph.culled == ["t.dead"]
    assert "t.dead" not in [p.name for p in graph.passes]
    assert "dead" not in graph.resources
    assert "t.dead" in graph.as_dict()["culled"]


def test_culling_is_transitive():
    a, sink = _source_and_sink()
    e = make_pass("t.e", creates=[("e", "rgba8", INTERNAL)], fbs={"f": (["e"], None)})
    f = make_pass("t.f", reads=["e"], creates=[("f", "rgba8", INTERNAL)], fbs={"f": (["f"], None)})
    graph = compile_([a, e, f, sink])
    assert sorted(graph.culled) == ["t.e", "t.f"]
    assert [p.name for p in graph.passes] == ["t.a", "t.present"]


def test_side_effect_keeps_an_unread_pass_and_its_inputs():
    a, sink = _source_and_sink()
    e = make_pass("t.e", creates=[("e", "rgba8", INTERNAL)], fbs={"f": (["e"], None)})
    readback = make_pass("t.readback", reads=["e"], side_effect=True)
    graph = compile_([a, e, readback, sink])
    assert graph.culled == []
    assert [p.name for p in graph.passes] == ["t.a", "t.e", "t.readback", "t.present"]


def test_requested_output_keeps_its_producer():
    a, sink = _source_and_sink()
    dead = make_pass("t.dead", creates=[("dead", "rgba8", INTERNAL)], fbs={"fd": (["dead"], None)})
    graph = compile_([a, dead, sink], outputs=("dead",))
    assert graph.culled == []
    assert graph.resources["dead"].output
    # an output lives to the end of the frame
    assert graph.resources["dead"].last == len(graph.passes)


def test_unknown_output_is_an_error_listing_the_resources():
    a, sink = _source_and_sink()
    with pytest.raises(PasskitError, match=r"unknown output 'nope'.*pipeline 'test'.*\ba\b"):
        compile_([a, sink], outputs=("nope",))


# --------------------------------------------------------------------------- aliasing


def _chain(fmt3="rgba8", size3=INTERNAL):
    """t1 -> t2 -> t3 -> back buffer: t1 lives in passes 0-1, t2 in 1-2, t3 in 2-3."""
    return [
        make_pass("t.p1", creates=[("t1", "rgba8", INTERNAL)], fbs={"f": (["t1"], None)}),
        make_pass("t.p2", reads=["t1"], creates=[("t2", "rgba8", INTERNAL)], fbs={"f": (["t2"], None)}),
        make_pass("t.p3", reads=["t2"], creates=[("t3", fmt3, size3)], fbs={"f": (["t3"], None)}),
        present("t.p4", "t3"),
    ]


def test_disjoint_lifetimes_share_a_slot_overlapping_do_not():
    graph = compile_(_chain(), size=(100, 50))
    r = graph.resources
    assert (r["t1"].first, r["t1"].last) == (0, 1)
    assert (r["t2"].first, r["t2"].last) == (1, 2)
    assert (r["t3"].first, r["t3"].last) == (2, 3)
    assert r["t1"].slot == r["t3"].slot
    assert r["t2"].slot != r["t1"].slot
    assert r[BACKBUFFER].slot not in (r["t1"].slot, r["t2"].slot)
    assert len(graph.slots) == 3
    # back buffer + 2 physical 100x50 rgba8 objects
    assert graph.total_bytes == 3 * 100 * 50 * 4
    assert graph.total_bytes == sum(graph.resources[names[0]].bytes for names in graph.slots)
    assert graph.as_dict()["resources"]["t3"]["aliases"] == ["t1"]
    assert graph.as_dict()["total_bytes"] == graph.total_bytes


def test_outputs_are_never_aliased():
    graph = compile_(_chain(), size=(100, 50), outputs=("t3",))
    r = graph.resources
    assert r["t3"].output
    assert len({r["t1"].slot, r["t2"].slot, r["t3"].slot, r[BACKBUFFER].slot}) == 4
    assert graph.total_bytes == 4 * 100 * 50 * 4


def test_an_output_slot_is_not_reused_by_a_later_transient():
    # t1 is an output: even though t3 starts after t1's last use by a pass, it must not share t1's object
    graph = compile_(_chain(), size=(100, 50), outputs=("t1",))
    r = graph.resources
    assert r["t1"].slot != r["t3"].slot
    assert len(graph.slots) == 4


def test_different_format_or_size_is_not_aliased():
    by_format = compile_(_chain(fmt3="rgba16f"), size=(100, 50))
    assert by_format.resources["t1"].slot != by_format.resources["t3"].slot
    assert by_format.total_bytes == 100 * 50 * (4 + 4 + 4 + 8)
    by_size = compile_(_chain(size3=Size.fixed(64, 64)), size=(100, 50))
    assert by_size.resources["t1"].slot != by_size.resources["t3"].slot
    assert by_size.resources["t3"].size == (64, 64)
    assert by_size.total_bytes == 3 * 100 * 50 * 4 + 64 * 64 * 4


def test_sizes_resolve_from_the_profile_and_scale():
    passes = [
        make_pass(
            "t.p",
            creates=[("bb", "rgba8", Size.backbuffer()), ("half", "rgba8", Size.scale("bb", 0.5)), ("in", "rgba8", INTERNAL)],
            side_effect=True,
        ),
        make_pass("t.q", reads=["bb", "half", "in"], fbs={"out": ([BACKBUFFER], None)}),
    ]
    graph = compile_(passes, prof="iphone4s")
    assert graph.resources["bb"].size == (480, 320)
    assert graph.resources["half"].size == (240, 160)
    assert graph.resources["in"].size == (360, 300)
    assert graph.resources[BACKBUFFER].size == (480, 320)


# --------------------------------------------------------------------------- declaration errors


def test_missing_producer_names_consumer_and_resource():
    sink = present("t.consumer", "ghost")
    with pytest.raises(PasskitError, match=r"pass 't\.consumer' reads resource 'ghost'.*pipeline 'test'") as info:
        compile_([sink])
    assert not isinstance(info.value, CapabilityError)


def test_missing_write_target_names_consumer_and_resource():
    w = make_pass("t.writer", writes=["ghost"], side_effect=True)
    with pytest.raises(PasskitError, match=r"pass 't\.writer' writes resource 'ghost'"):
        compile_([w])


def test_pipeline_naming_an_unregistered_pass():
    with pytest.raises(PasskitError, match=r"pipeline 'test' names pass 't\.nothere'"):
        compile_graph(Pipeline("test", ("t.nothere",)), {}, profile("desktop"), SETTINGS)


def test_cycle_lists_the_passes_on_it():
    a = make_pass("t.a", creates=[("ra", "rgba8", INTERNAL)], reads=["rb"], fbs={"f": (["ra"], None)})
    b = make_pass("t.b", creates=[("rb", "rgba8", INTERNAL)], reads=["ra"], fbs={"f": (["rb"], None)})
    sink = present("t.sink", "ra")
    with pytest.raises(PasskitError, match="cycle") as info:
        compile_([a, b, sink])
    msg = str(info.value)
    assert "t.a" in msg and "t.b" in msg
    assert "t.sink" not in msg  # downstream of the cycle, not on it
    assert msg.endswith("t.a -> t.b -> t.a")


def test_cycle_reported_when_a_downstream_pass_sorts_first():
    a = make_pass("z.a", creates=[("ra", "rgba8", INTERNAL)], reads=["rb"], fbs={"f": (["ra"], None)})
    b = make_pass("z.b", creates=[("rb", "rgba8", INTERNAL)], reads=["ra"], fbs={"f": (["rb"], None)})
    sink = present("a.sink", "ra")  # sorts before the passes on the cycle
    with pytest.raises(PasskitError, match=r"cycle: z\.a -> z\.b -> z\.a"):
        compile_([a, b, sink])


def test_duplicate_creator_names_both():
    a = make_pass("t.first", creates=[("a", "rgba8", INTERNAL)])
    b = make_pass("t.second", creates=[("a", "rgba8", INTERNAL)])
    with pytest.raises(PasskitError, match=r"pass 't\.second' creates resource 'a', which t\.first already creates"):
        compile_([a, b, present()])


def test_creating_the_back_buffer_is_refused():
    a = make_pass("t.first", creates=[(BACKBUFFER, "rgba8", INTERNAL)])
    with pytest.raises(PasskitError, match=r"pass 't\.first' creates resource 'backbuffer', which the graph already creates"):
        compile_([a])


def test_unknown_format_is_an_error():
    a = make_pass("t.a", creates=[("a", "rgb565", INTERNAL)])
    with pytest.raises(PasskitError, match="unknown render-target format 'rgb565'"):
        compile_([a, present()])


def test_depth_format_as_colour_attachment_is_an_error():
    a = make_pass("t.a", creates=[("d", "depth24", INTERNAL)], fbs={"f": (["d"], None)}, side_effect=True)
    with pytest.raises(PasskitError, match=r"pass 't\.a': framebuffer 'f': 'd' is a depth format"):
        compile_([a])


def test_framebuffer_mixing_sizes_is_an_error():
    a = make_pass(
        "t.a",
        creates=[("c", "rgba8", INTERNAL), ("d", "depth24", Size.fixed(16, 16))],
        fbs={"f": (["c"], "d")},
        side_effect=True,
    )
    with pytest.raises(PasskitError, match=r"pass 't\.a': framebuffer 'f' mixes attachment sizes"):
        compile_([a])


def test_setup_exception_becomes_passkit_error_naming_the_pass():
    class Broken(Pass):
        name = "t.broken"

        def setup(self, builder, settings, prof):
            raise KeyError("oops")

    with pytest.raises(PasskitError, match=r"pass 't\.broken' failed in setup: KeyError"):
        compile_([Broken])


def test_compare_read_of_a_colour_target_is_refused():
    a = make_pass("t.a", creates=[("a", "rgba8", INTERNAL)], fbs={"f": (["a"], None)})
    sink = make_pass("t.sink", reads=[("a", True)], fbs={"out": ([BACKBUFFER], None)})
    with pytest.raises(PasskitError, match="depth-compare sampler needs a depth format"):
        compile_([a, sink])


# --------------------------------------------------------------------------- capabilities


def _make_profile_toml(tmp_path, name, inherits, caps):
    body = "\n".join(f"{k} = {str(v).lower() if isinstance(v, bool) else v}" for k, v in caps.items())
    path = tmp_path / f"{name}.toml"
    path.write_text(f'name = "{name}"\ninherits = "{inherits}"\n\n[caps]\n{body}\n')
    return PROFILES.resolve(path)


def _format_graph(fmt):
    return [
        make_pass("t.make", creates=[("target", fmt, INTERNAL)], fbs={"f": (["target"], None)}),
        present("t.present", "target"),
    ]


def _mrt_graph():
    return [
        make_pass(
            "t.mrt",
            creates=[("c0", "rgba8", INTERNAL), ("c1", "rgba8", INTERNAL)],
            fbs={"gbuffer": (["c0", "c1"], None)},
        ),
        make_pass("t.resolve", reads=["c0", "c1"], fbs={"out": ([BACKBUFFER], None)}),
    ]


def _shadow_graph(compare=True):
    return [
        make_pass("t.shadow", creates=[("shadow_map", "depth24", Size.fixed(512, 512))], fbs={"f": ([], "shadow_map")}),
        make_pass("t.lit", reads=[("shadow_map", compare)], fbs={"out": ([BACKBUFFER], None)}),
    ]


def _big_graph():
    return [
        make_pass("t.big", creates=[("huge", "rgba8", Size.fixed(5000, 16))], fbs={"f": (["huge"], None)}),
        present("t.present", "huge"),
    ]


def _instancing_graph():
    return [make_pass("t.grass", requires=[("instancing", "instanced grass blades")], fbs={"out": ([BACKBUFFER], None)})]


# (graph, refused under, allowed under, pass, resource, capability)
CAPABILITY_CASES = {
    "rgba32f": (lambda: _format_graph("rgba32f"), "iphone4s", "desktop", "t.make", "target", "color_float"),
    "mrt": (_mrt_graph, "iphone4s", "desktop", "t.mrt", "gbuffer", "max_draw_buffers"),
    "shadow_compare": (_shadow_graph, "iphone4", "iphone4s", "t.shadow", "shadow_map", "shadow_samplers"),
    "max_texture_size": (_big_graph, "iphone4s", "desktop", "t.big", "huge", "max_texture_size"),
    "rgba16f": (lambda: _format_graph("rgba16f"), "iphone4", "iphone4s", "t.make", "target", "color_half_float"),
    "instancing": (_instancing_graph, "iphone4s", "desktop", "t.grass", "", "instancing"),
}


@pytest.mark.parametrize("case", list(CAPABILITY_CASES))
def test_capability_refused_and_allowed(case):
    make, refused, allowed, pass_name, resource, capability = CAPABILITY_CASES[case]
    compile_(make(), prof=allowed)  # no error
    with pytest.raises(CapabilityError) as info:
        compile_(make(), prof=refused)
    err = info.value
    msg = str(err)
    assert err.exit_code == 3
    assert (err.pass_name, err.capability, err.profile, err.resource) == (pass_name, capability, refused, resource)
    assert f"pass '{pass_name}'" in msg
    assert f"'{capability}'" in msg
    assert f"profile '{refused}'" in msg
    if resource:
        assert f"resource '{resource}'" in msg
    assert "\n" not in msg


def test_mrt_message_counts_attachments():
    with pytest.raises(CapabilityError, match=r"2 colour attachments in one framebuffer, the device allows 1"):
        compile_(_mrt_graph(), prof="iphone4s")


def test_max_draw_buffers_boundary(tmp_path):
    two = _make_profile_toml(tmp_path, "two_mrt", "iphone4s", {"max_draw_buffers": 2})
    compile_(_mrt_graph(), prof=two)
    three = [
        make_pass(
            "t.mrt",
            creates=[(f"c{i}", "rgba8", INTERNAL) for i in range(3)],
            fbs={"gbuffer": ([f"c{i}" for i in range(3)], None)},
        ),
        make_pass("t.resolve", reads=["c0", "c1", "c2"], fbs={"out": ([BACKBUFFER], None)}),
    ]
    with pytest.raises(CapabilityError, match="3 colour attachments.*allows 2.*profile 'two_mrt'"):
        compile_(three, prof=two)


def test_sampling_depth_refused_without_depth_texture(tmp_path):
    no_depth_tex = _make_profile_toml(tmp_path, "no_depth_tex", "iphone4s", {"depth_texture": False})
    with pytest.raises(CapabilityError) as info:
        compile_(_shadow_graph(compare=False), prof=no_depth_tex)
    err = info.value
    assert (err.pass_name, err.resource, err.capability, err.profile) == ("t.shadow", "shadow_map", "depth_texture", "no_depth_tex")
    assert "profile 'no_depth_tex'" in str(err)
    # the same profile is fine when the depth is never sampled: it becomes a renderbuffer
    unread = [
        make_pass("t.draw", creates=[("depth", "depth24", Size.backbuffer())], fbs={"out": ([BACKBUFFER], "depth")}),
    ]
    graph = compile_(unread, prof=no_depth_tex)
    assert not graph.resources["depth"].sampled


def test_max_texture_size_limit_is_inclusive():
    """iphone4s allows 4096 texels a side: a target of exactly 4096 compiles, 4097 is refused."""
    limit = profile("iphone4s").caps["max_texture_size"]
    assert limit == 4096

    def edge_graph(width):
        return [
            make_pass("t.big", creates=[("edge", "rgba8", Size.fixed(width, 16))], fbs={"f": (["edge"], None)}),
            present("t.present", "edge"),
        ]

    graph = compile_(edge_graph(limit), prof="iphone4s")
    assert graph.resources["edge"].size == (limit, 16)
    with pytest.raises(CapabilityError) as info:
        compile_(edge_graph(limit + 1), prof="iphone4s")
    err = info.value
    assert (err.capability, err.pass_name, err.resource, err.profile) == ("max_texture_size", "t.big", "edge", "iphone4s")
    assert "'max_texture_size'" in str(err) and f"{limit + 1}x16 exceeds {limit}" in str(err)


def test_stencil_needs_stencil_bits(tmp_path):
    no_stencil = _make_profile_toml(tmp_path, "no_stencil", "iphone4s", {"stencil_bits": 0})
    passes = [make_pass("t.s", creates=[("ds", "depth24_stencil8", Size.backbuffer())], fbs={"out": ([BACKBUFFER], "ds")})]
    compile_(passes, prof="iphone4s")
    with pytest.raises(CapabilityError, match="stencil_bits.*profile 'no_stencil'"):
        compile_(passes, prof=no_stencil)


def test_unknown_required_capability_is_a_plain_error():
    passes = [make_pass("t.x", requires=[("teleport", "why not")], fbs={"out": ([BACKBUFFER], None)})]
    with pytest.raises(PasskitError, match="pass 't.x' requires unknown capability 'teleport'") as info:
        compile_(passes)
    assert not isinstance(info.value, CapabilityError)


def test_culled_pass_capabilities_are_not_checked():
    a, sink = _source_and_sink()
    unused_mrt = _mrt_graph()[0]  # never read: culled, so iphone4s need not support it
    graph = compile_([a, unused_mrt, sink], prof="iphone4s")
    assert graph.culled == ["t.mrt"]


# --------------------------------------------------------------------------- depth kinds


def test_depth_is_renderbuffer_when_unread_and_texture_when_read():
    unread = compile_([make_pass("t.draw", creates=[("depth", "depth24", Size.backbuffer())], fbs={"out": ([BACKBUFFER], "depth")})])
    d = unread.resources["depth"]
    assert not d.sampled and not d.compare
    assert unread.as_dict()["resources"]["depth"]["kind"] == "depth renderbuffer"

    read = compile_(_shadow_graph(compare=False))
    assert read.resources["shadow_map"].sampled and not read.resources["shadow_map"].compare
    assert read.as_dict()["resources"]["shadow_map"]["kind"] == "depth texture"

    compared = compile_(_shadow_graph(compare=True), prof="iphone4s")
    assert compared.resources["shadow_map"].compare
    assert compared.as_dict()["resources"]["shadow_map"]["kind"] == "depth texture"
    assert compared.as_dict()["resources"][BACKBUFFER]["kind"] == "texture"


def test_depth_renderbuffer_and_depth_texture_do_not_alias():
    # same format and size, disjoint lifetimes, but one is sampled and one is not
    passes = [
        make_pass("t.p0", creates=[("d0", "depth24", Size.fixed(32, 32)), ("c0", "rgba8", Size.fixed(32, 32))], fbs={"f": (["c0"], "d0")}),
        make_pass("t.p1", reads=["c0"], creates=[("d1", "depth24", Size.fixed(32, 32))], fbs={"f": ([], "d1")}),
        make_pass("t.p2", reads=["d1"], fbs={"out": ([BACKBUFFER], None)}),
    ]
    graph = compile_(passes)
    r = graph.resources
    assert not r["d0"].sampled and r["d1"].sampled
    assert r["d0"].last < r["d1"].first
    assert r["d0"].slot != r["d1"].slot


# -- interfaces: a producer provides a resource under an interface name ------------------------------


def _interface_passes(consumer_reads="scene_depth", provide_as="d"):
    class Producer(Pass):
        name = "t.producer"

        def setup(self, builder, settings, profile):
            builder.create("d", "depth24", Size.internal())
            builder.create("c", "rgba8", Size.internal())
            builder.framebuffer("fb", color=["c"], depth="d")
            builder.provide("scene_depth", provide_as)

    class Consumer(Pass):
        name = "t.consumer"

        def setup(self, builder, settings, profile):
            Consumer.got = builder.read(consumer_reads), builder.format_of(consumer_reads)
            builder.write(BACKBUFFER)
            builder.framebuffer("out", color=[BACKBUFFER])

    return {"t.producer": Producer, "t.consumer": Consumer}, Consumer


def test_a_consumer_reads_the_resource_behind_an_interface():
    passes, consumer = _interface_passes()
    graph = compile_graph(Pipeline("test", tuple(passes)), passes, profile("desktop"), SETTINGS)
    assert consumer.got == ("d", "depth24")
    assert [n.name for n in graph.passes] == ["t.producer", "t.consumer"]  # ordered by the resource behind it


def test_providing_what_the_pass_does_not_make_is_refused():
    passes, _ = _interface_passes(provide_as="elsewhere")
    with pytest.raises(PasskitError, match="pass 't.producer' provides 'scene_depth' as 'elsewhere', which it neither creates nor writes"):
        compile_graph(Pipeline("test", tuple(passes)), passes, profile("desktop"), SETTINGS)


def test_an_interface_nobody_provides_names_the_consumer():
    passes, _ = _interface_passes(consumer_reads="scene_normals")
    with pytest.raises(PasskitError, match="scene_normals"):
        compile_graph(Pipeline("test", tuple(passes)), passes, profile("desktop"), SETTINGS)
