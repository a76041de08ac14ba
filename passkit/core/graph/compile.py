"""The render graph: passes declare resources, the graph orders, culls, validates and aliases.

Model (after Filament's FrameGraph): a resource has exactly one *creator*,
any number of *writers* (passes that draw into it after creation, in
pipeline order) and any number of *readers*. All writes of a resource come
before any read of it, so one resource has one version per frame.

Compiling (no GL involved, so ``passkit check`` can stop here):

1. run every pass's ``setup`` to collect declarations;
2. validate producers: every read or write names a created or imported
   resource (else: the consumer and the resource are named);
3. cull: keep passes with side effects or that produce a needed resource
   (the back buffer, requested AOVs, extra outputs), transitively;
4. order: topological sort of creator -> writers -> readers, ties broken by
   pipeline order; a cycle is reported as the list of passes on it;
5. validate capabilities of every resource, framebuffer and requirement
   against the profile (:mod:`passkit.core.gpu.device` checks);
6. alias: transient resources with the same format, size and kind whose
   lifetimes (first to last use, in pass order) are disjoint share one GL
   object; outputs and imports are never aliased;
7. total render-target bytes over the physical objects;
8. on demand, each framebuffer attachment's load and store action and each
   pass's tile memory traffic (:meth:`CompiledGraph.load_store`,
   :mod:`passkit.core.graph.loadstore`).
"""

from __future__ import annotations

import functools
import heapq
import inspect
from collections.abc import Collection
from dataclasses import dataclass, field
from typing import Any

from passkit.core.graph.capabilities import check_framebuffer, check_resource
from passkit.core.graph.loadstore import declare_framebuffer, plan_load_store  # the load/store rules (docs/loadstore.md)
from passkit.core.config.profile import Profile
from passkit.errors import CapabilityError, PasskitError
from passkit.passes import Pass, Pipeline
from passkit.resources import BACKBUFFER, Encoding, Size, format_info
from passkit.display import View, check_view, describe



@dataclass
class ResourceDecl:
    name: str
    format: str
    size: Size
    creator: str  # pass name, or "" for imports
    view: View = "color"  # how a display file shows it (passkit.display)
    encoding: Encoding = Encoding()  # how its values are stored (passkit.resources.Encoding)


@dataclass
class ProgramDecl:
    name: str
    vertex: str
    fragment: str
    defines: dict[str, Any]


@dataclass
class PassNode:
    """Everything one pass declared in ``setup``."""

    name: str
    instance: Pass
    index: int  # position in the pipeline list
    creates: list[str] = field(default_factory=list)
    reads: dict[str, bool] = field(default_factory=dict)  # resource -> compare sampler?
    writes: list[str] = field(default_factory=list)
    depth_tests: list[str] = field(default_factory=list)  # depth attached read-only: ordered like a read, not sampled
    framebuffers: dict[str, tuple[list[str], str | None]] = field(default_factory=dict)
    programs: dict[str, ProgramDecl] = field(default_factory=dict)
    requires: list[tuple[str, str]] = field(default_factory=list)
    side_effect: bool = False
    publishes: list[str] = field(default_factory=list)  # frame data this pass provides
    consumes: dict[str, bool] = field(default_factory=dict)  # frame data it reads -> optional?
    framebuffer_decls: dict[str, Any] = field(default_factory=dict)  # framebuffer -> loadstore.FramebufferDecl
    data: Any = None  # what setup returned: the pass's own data, handed to execute (plugin API 1.2)
    typed: bool = False  # its plugin declares API 1.2 or later: execute(ctx, data), else execute(ctx, scene)

    def execute(self, ctx) -> None:
        """Run the pass's ``execute`` as its plugin API asks: ``(ctx, data)`` (``(ctx)`` when it takes
        only the context) from API 1.2 on, ``(ctx, scene)`` for passes of plugins declaring 1.1 or less."""
        if not self.typed:
            self.instance.execute(ctx, ctx.scene)
        elif _takes_data(type(self.instance)):
            self.instance.execute(ctx, self.data)
        else:
            self.instance.execute(ctx)

    def touches(self) -> list[str]:
        return [*self.creates, *self.writes, *self.reads, *self.depth_tests]

    def uses_as_input(self, res: str) -> bool:
        return res in self.reads or res in self.depth_tests


class PassBuilder:
    """What ``Pass.setup`` receives: the declaration API of one pass."""

    def __init__(self, node: PassNode, resources: dict[str, ResourceDecl], interfaces: dict[str, str] | None = None):
        self._node = node
        self._resources = resources
        self._interfaces = interfaces if interfaces is not None else {}

    @property
    def pass_name(self) -> str:
        return self._node.name

    def create(self, name: str, format: str, size: Size, *, view: View = "color", encoding: Encoding | None = None) -> str:
        """Create a render target; depth formats become textures only if some pass reads them.

        ``view``: how ``--aov name`` shows it in a PNG/JPG/TIF, a built-in view
        name or a callable ``(pixels, info) -> rgb`` (:mod:`passkit.display`);
        an EXR gets the raw values. ``encoding``: how its values are stored
        (:class:`passkit.resources.Encoding`; default: as they are), what readers
        decode with.
        """
        format_info(format)
        check_view(view, self._node.name, name)
        if name in self._resources:
            other = self._resources[name].creator or "the graph"
            raise PasskitError(f"pass '{self._node.name}' creates resource '{name}', which {other} already creates")
        self._resources[name] = ResourceDecl(name, format, size, self._node.name, view, encoding or Encoding())
        self._node.creates.append(name)
        return name

    def read(self, name: str, *, compare: bool = False) -> str:
        """Sample ``name`` in this pass; ``compare`` asks for a depth-compare sampler.

        ``name`` may be an interface an earlier pass provides (:meth:`provide`, e.g.
        :data:`passkit.resources.SCENE_DEPTH`): the resource behind it is read, and its
        name returned (bind that one in ``execute``).
        """
        name = self._interfaces.get(name, name)
        self._node.reads[name] = self._node.reads.get(name, False) or compare
        return name

    def provide(self, interface: str, resource: str) -> str:
        """Offer ``resource`` (created or written by this pass) under the interface name ``interface``,
        so consumers need not know this pipeline's resource names."""
        if resource not in self._node.creates and resource not in self._node.writes:
            raise PasskitError(f"pass '{self._node.name}' provides '{interface}' as '{resource}', which it neither creates nor writes")
        other = self._interfaces.get(interface)
        if other is not None and other != resource:
            raise PasskitError(f"pass '{self._node.name}' provides '{interface}' as '{resource}'; an earlier pass provides it as '{other}'")
        self._interfaces[interface] = resource
        return resource

    def format_of(self, name: str) -> str:
        """The format of a resource (or interface) declared by an earlier pass."""
        decl = self._resources.get(self._interfaces.get(name, name))
        if decl is None:
            raise PasskitError(f"pass '{self._node.name}' asks for the format of '{name}', which no earlier pass declares")
        return decl.format

    def write(self, name: str) -> str:
        """Draw into a resource another pass created (or an import such as the back buffer)."""
        if name not in self._node.writes and name not in self._node.creates:
            self._node.writes.append(name)
        return name

    def framebuffer(
        self, name: str, color: list[str] | tuple[str, ...] = (), depth: str | None = None, *, depth_writes: bool = True,
        clear: bool | str | list[str] | tuple[str, ...] = False, overwrite: bool | str | list[str] | tuple[str, ...] = False,
        samples_after: bool | str | list[str] | tuple[str, ...] = False,
    ) -> str:
        """A framebuffer of this pass's created or written resources.

        ``depth_writes=False`` attaches ``depth`` for depth testing only (a pass
        re-rendering geometry against depth another pass wrote, or one that uses
        the stencil as scratch and restores it): the graph orders it as a reader
        of ``depth``, after every writer.

        What ``execute`` does to the attachments (``True``: all of them, or names):
        ``clear``, it clears them before drawing; ``overwrite``, it covers them
        entirely without reading them (a full-screen draw without blending);
        ``samples_after``, it samples them after drawing, from another of its
        framebuffers (a ping-pong blur, a downsample chain). The graph chooses each
        attachment's load and store action from these (:mod:`passkit.core.graph.loadstore`).
        """

        self._node.framebuffer_decls[name] = declare_framebuffer(self._node.name, name, color, depth, depth_writes, clear, overwrite, samples_after)
        for res in color:
            self.write(res)
        if depth and depth_writes:
            self.write(depth)
        elif depth and depth not in self._node.depth_tests:
            self._node.depth_tests.append(depth)
        self._node.framebuffers[name] = (list(color), depth)
        return name

    def program(self, name: str, vertex: str, fragment: str, defines: dict[str, Any] | None = None) -> str:
        """A shader program from ``<vertex>.vert.glsl`` and ``<fragment>.frag.glsl``."""
        self._node.programs[name] = ProgramDecl(name, vertex, fragment, dict(defines or {}))
        return name

    def require(self, capability: str, detail: str) -> None:
        """Refuse to compile unless the profile's ``capability`` is truthy."""
        self._node.requires.append((capability, detail))

    def side_effect(self) -> None:
        """Keep this pass even if nothing reads what it produces."""
        self._node.side_effect = True

    def publish(self, name: str) -> str:
        """Provide the per-frame value ``name`` (``ctx.publish(name, value)`` in ``execute``).

        Frame data are ordered like resources: every consumer runs after the one publisher.
        """
        if name not in self._node.publishes:
            self._node.publishes.append(name)
        return name

    def consume(self, name: str, *, optional: bool = False) -> str:
        """Read the per-frame value ``name`` another pass publishes (``ctx.consume(name)``).

        ``optional``: no publisher is fine (the value is then ``None``); otherwise a missing
        publisher is an error naming both.
        """
        self._node.consumes[name] = self._node.consumes.get(name, True) and optional
        return name


@dataclass
class Resource:
    """A resource after compilation: resolved size, lifetime, physical slot."""

    decl: ResourceDecl
    size: tuple[int, int]
    first: int
    last: int
    sampled: bool
    compare: bool
    output: bool
    slot: int = -1

    @property
    def name(self) -> str:
        return self.decl.name

    @property
    def bytes(self) -> int:
        return self.size[0] * self.size[1] * format_info(self.decl.format).bytes_per_pixel


@dataclass
class CompiledGraph:
    pipeline: Pipeline
    profile: Profile
    settings: Any
    passes: list[PassNode]  # in execution order, culled ones removed
    culled: list[str]
    resources: dict[str, Resource]
    slots: list[list[str]]  # physical object -> the resources aliased onto it

    @property
    def total_bytes(self) -> int:
        return sum(self.resources[names[0]].bytes for names in self.slots)

    def load_store(self):
        """A :class:`passkit.core.graph.loadstore.LoadStorePlan`: every attachment's load/store action, each pass's tile memory traffic."""

        return plan_load_store(self)

    def as_dict(self) -> dict[str, Any]:
        plan = self.load_store()
        return {
            "pipeline": self.pipeline.name,
            "profile": self.profile.name,
            "passes": [
                {
                    "name": p.name,
                    "creates": p.creates,
                    "reads": list(p.reads),
                    "publishes": p.publishes,
                    "consumes": list(p.consumes),
                    "depth_tests": p.depth_tests,
                    "writes": p.writes,
                    "framebuffers": {k: {"color": c, "depth": d} for k, (c, d) in p.framebuffers.items()},
                    "programs": list(p.programs),
                    **plan.of(p.name).as_dict(),
                }
                for p in self.passes
            ],
            "culled": self.culled,
            "resources": {
                r.name: {
                    "format": r.decl.format,
                    "size": list(r.size),
                    "size_class": str(r.decl.size),
                    "kind": _kind(r),
                    "view": describe(r.decl.view),
                    "lifetime": [r.first, r.last],
                    "slot": r.slot,
                    "aliases": [n for n in self.slots[r.slot] if n != r.name],
                    "bytes": r.bytes,
                }
                for r in self.resources.values()
            },
            "total_bytes": self.total_bytes,
            "bytes_per_frame": plan.bytes_per_frame,
        }


@functools.cache
def _takes_data(cls: type) -> bool:
    """Whether ``cls.execute`` takes a second positional argument after the context (the pass's data)."""
    params = list(inspect.signature(cls.execute).parameters.values())[1:]  # after self
    positional = [p for p in params if p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD)]
    return len(positional) >= 2 or any(p.kind is p.VAR_POSITIONAL for p in params)


def _kind(r: Resource) -> str:
    if not format_info(r.decl.format).depth:
        return "texture"
    return "depth texture" if r.sampled else "depth renderbuffer"


def compile_graph(
    pipeline: Pipeline,
    passes: dict[str, type[Pass]],
    profile: Profile,
    settings: Any,
    outputs: tuple[str, ...] = (),
    typed: Collection[str] = (),
) -> CompiledGraph:
    """Compile ``pipeline`` for ``profile``; ``outputs`` are extra resources to keep (AOVs, EXR radiance).

    ``typed``: the passes whose plugins declare plugin API 1.2 or later (``Registry.typed``): each
    one's ``setup`` returns its data, which the node keeps for ``execute`` (docs/plugins.md).
    """
    resources: dict[str, ResourceDecl] = {BACKBUFFER: ResourceDecl(BACKBUFFER, "rgba8", Size.backbuffer(), "")}
    nodes = _setup_nodes(pipeline, passes, profile, settings, resources, typed)
    _check_producers(pipeline, nodes, resources, outputs)
    _check_frame_data(pipeline, nodes)
    _check_feedback_loops(nodes)
    needed = {BACKBUFFER, *outputs}
    kept, culled = _cull(nodes, resources, needed)
    order = _order(kept, resources)
    compiled_resources = _resolve(order, resources, profile, needed)
    _check_caps(order, compiled_resources, profile)
    slots = _alias(compiled_resources)
    return CompiledGraph(pipeline, profile, settings, order, culled, compiled_resources, slots)


def declared_resources(pipeline: Pipeline, passes: dict[str, type[Pass]], profile: Profile, settings: Any) -> list[str]:
    """Every resource the passes of ``pipeline`` create under ``profile`` and ``settings``, in pipeline order, culled
    passes' included: the names ``outputs`` (``--aov``) may ask for. No validation beyond the passes' setup."""
    resources: dict[str, ResourceDecl] = {BACKBUFFER: ResourceDecl(BACKBUFFER, "rgba8", Size.backbuffer(), "")}
    _setup_nodes(pipeline, passes, profile, settings, resources)
    return list(resources)


def _setup_nodes(pipeline, passes, profile, settings, resources, typed: Collection[str] = ()) -> list[PassNode]:
    nodes = []
    interfaces: dict[str, str] = {}  # interface name -> resource (PassBuilder.provide)
    for index, name in enumerate(pipeline.passes):
        cls = passes.get(name)
        if cls is None:
            raise PasskitError(f"pipeline '{pipeline.name}' names pass '{name}', which no installed plugin registers")
        node = PassNode(name, cls(), index, typed=name in typed)
        try:
            node.data = node.instance.setup(PassBuilder(node, resources, interfaces), settings, profile)
        except PasskitError:
            raise
        except Exception as err:
            raise PasskitError(f"pass '{name}' failed in setup: {type(err).__name__}: {err}") from err
        nodes.append(node)
    return nodes


def _check_feedback_loops(nodes) -> None:
    """A pass may not sample a resource attached to one of its own framebuffers.

    Sampling a texture while it is attached to the bound framebuffer is a feedback
    loop: undefined in GL ES 2.0 and in GL, whether or not writes to it are masked
    (tile-based GPUs in particular owe the sampled values nothing). A pass that needs
    both reads a copy (``lpp.depth_copy``) or another encoding.
    """
    for node in nodes:
        for fb, (colors, depth) in node.framebuffers.items():
            for res in (*colors, *([depth] if depth else [])):
                if res in node.reads:
                    raise PasskitError(
                        f"pass '{node.name}' samples '{res}' while it is attached to its framebuffer '{fb}': "
                        "a feedback loop (undefined in GL and GL ES 2.0); sample a copy or another encoding"
                    )


def _check_producers(pipeline, nodes, resources, outputs) -> None:
    for node in nodes:
        for res in [*node.reads, *node.depth_tests, *node.writes]:
            if res not in resources:
                verb = "writes" if res in node.writes else "reads"
                raise PasskitError(f"pass '{node.name}' {verb} resource '{res}', which no pass of pipeline '{pipeline.name}' creates")
        for req_name in node.framebuffers:
            color, _ = node.framebuffers[req_name]
            for res in color:
                if format_info(resources[res].format).depth:
                    raise PasskitError(f"pass '{node.name}': framebuffer '{req_name}': '{res}' is a depth format, attach it as depth")
    for res in outputs:
        if res not in resources:
            known = ", ".join(sorted(r for r in resources if r != BACKBUFFER))
            raise PasskitError(f"unknown output '{res}': pipeline '{pipeline.name}' has no such resource (it has: {known})")


def _check_frame_data(pipeline, nodes) -> None:
    """One publisher per frame-data name; a required name needs one."""
    publishers: dict[str, str] = {}
    for node in nodes:
        for name in node.publishes:
            if name in publishers:
                raise PasskitError(f"passes '{publishers[name]}' and '{node.name}' both publish frame data '{name}'")
            publishers[name] = node.name
    for node in nodes:
        for name, optional in node.consumes.items():
            if name not in publishers and not optional:
                raise PasskitError(f"pass '{node.name}' consumes frame data '{name}', which no pass of pipeline '{pipeline.name}' publishes")


def _cull(nodes, resources, needed) -> tuple[list[PassNode], list[str]]:
    producers: dict[str, list[PassNode]] = {}
    for node in nodes:
        for res in [*node.creates, *node.writes]:
            producers.setdefault(res, []).append(node)
        for name in node.publishes:
            producers.setdefault(("frame data", name), []).append(node)
    kept: set[str] = set()
    want = list(needed)
    work = [n for n in nodes if n.side_effect]
    seen_res: set[str] = set()
    while want or work:
        while want:
            res = want.pop()
            if res in seen_res:
                continue
            seen_res.add(res)
            work.extend(producers.get(res, []))
        while work:
            node = work.pop()
            if node.name in kept:
                continue
            kept.add(node.name)
            want.extend(node.reads)
            want.extend(node.depth_tests)
            want.extend(node.writes)
            want.extend(("frame data", name) for name in node.consumes)
    return [n for n in nodes if n.name in kept], [n.name for n in nodes if n.name not in kept]


def _order(nodes: list[PassNode], resources) -> list[PassNode]:
    by_name = {n.name: n for n in nodes}
    edges: dict[str, set[str]] = {n.name: set() for n in nodes}
    for node in nodes:  # frame data: publisher before consumers
        for other in nodes:
            if other is not node and any(name in other.consumes for name in node.publishes):
                edges[node.name].add(other.name)
    for res, decl in resources.items():
        writers = sorted((n for n in nodes if res in n.writes), key=lambda n: n.index)
        readers = [n for n in nodes if n.uses_as_input(res)]
        chain = ([by_name[decl.creator]] if decl.creator in by_name else []) + writers
        for a, b in zip(chain, chain[1:]):
            edges[a.name].add(b.name)
        for reader in readers:
            for producer in chain:
                if producer is not reader:
                    edges[producer.name].add(reader.name)
    indegree = {name: 0 for name in edges}
    for targets in edges.values():
        for t in targets:
            indegree[t] += 1
    ready = [(by_name[n].index, n) for n, d in indegree.items() if d == 0]
    heapq.heapify(ready)
    order: list[PassNode] = []
    while ready:
        _, name = heapq.heappop(ready)
        order.append(by_name[name])
        for t in edges[name]:
            indegree[t] -= 1
            if indegree[t] == 0:
                heapq.heappush(ready, (by_name[t].index, t))
    if len(order) != len(nodes):
        raise PasskitError(f"render graph has a cycle: {' -> '.join(_find_cycle(edges, {n.name for n in order}))}")
    return order


def _find_cycle(edges: dict[str, set[str]], done: set[str]) -> list[str]:
    """One cycle among the passes the topological sort could not place (depth-first search)."""
    remaining = {n for n in edges if n not in done}
    state: dict[str, int] = {}  # 1: on the current path, 2: finished
    path: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        path.append(node)
        for succ in sorted(t for t in edges[node] if t in remaining):
            if state.get(succ) == 1:
                return path[path.index(succ):] + [succ]
            if succ not in state:
                found = visit(succ)
                if found:
                    return found
        state[node] = 2
        path.pop()
        return None

    for start in sorted(remaining):
        if start not in state:
            found = visit(start)
            if found:
                return found
    return sorted(remaining)  # unreachable: Kahn's leftovers always contain a cycle


def _resolve(order, decls, profile: Profile, needed) -> dict[str, Resource]:
    used = {res for node in order for res in node.touches()} | (set(needed) & set(decls))
    sizes: dict[str, tuple[int, int]] = {}

    def size_of(name: str, stack: tuple[str, ...] = ()) -> tuple[int, int]:
        if name in sizes:
            return sizes[name]
        size = decls[name].size
        if size.kind == "backbuffer":
            out = profile.backbuffer
        elif size.kind == "internal":
            out = profile.internal
        elif size.kind == "fixed":
            out = (size.width, size.height)
        else:
            if size.of not in decls or size.of in stack:
                raise PasskitError(f"resource '{name}' is sized as a scale of '{size.of}', which is {'undeclared' if size.of not in decls else 'circular'}")
            w, h = size_of(size.of, (*stack, name))
            out = (max(1, round(w * size.factor)), max(1, round(h * size.factor)))
        sizes[name] = out
        return out

    out: dict[str, Resource] = {}
    last_index = len(order)
    for name in sorted(used, key=lambda n: (n != BACKBUFFER, n)):
        touching = [i for i, node in enumerate(order) if name in node.touches()]
        first = touching[0] if touching else 0
        last = last_index if (name in needed or not decls[name].creator) else touching[-1]
        readers = [node for node in order if name in node.reads]
        out[name] = Resource(
            decl=decls[name],
            size=size_of(name),
            first=first,
            last=last,
            sampled=bool(readers),
            compare=any(node.reads[name] for node in readers),
            output=name in needed or not decls[name].creator,
        )
    return out


def _check_caps(order, resources: dict[str, Resource], profile: Profile) -> None:
    for node in order:
        for capability, detail in node.requires:
            if capability not in profile.caps:
                raise PasskitError(f"pass '{node.name}' requires unknown capability '{capability}'")
            if not profile.caps[capability]:
                raise CapabilityError.refuse(profile=profile.name, pass_name=node.name, capability=capability, detail=detail)
        for res in node.creates:
            r = resources[res]
            check_resource(profile, node.name, res, r.decl.format, r.size, sampled=r.sampled, compare=r.compare)
        for fb, (color, depth) in node.framebuffers.items():
            check_framebuffer(profile, node.name, fb, len(color))
            sizes = {resources[n].size for n in [*color, *([depth] if depth else [])]}
            if len(sizes) > 1:
                raise PasskitError(f"pass '{node.name}': framebuffer '{fb}' mixes attachment sizes {sorted(sizes)}")


def _alias(resources: dict[str, Resource]) -> list[list[str]]:
    slots: list[list[str]] = []
    slot_end: list[int] = []
    slot_key: list[tuple] = []
    for r in sorted(resources.values(), key=lambda r: (r.first, r.name)):
        key = (r.decl.format, r.size, _kind(r))
        reuse = None
        if not r.output:
            for i, (k, end) in enumerate(zip(slot_key, slot_end)):
                if k == key and end < r.first and not any(resources[n].output for n in slots[i]):
                    reuse = i
                    break
        if reuse is None:
            slots.append([r.name])
            slot_end.append(r.last)
            slot_key.append(key)
            r.slot = len(slots) - 1
        else:
            slots[reuse].append(r.name)
            slot_end[reuse] = r.last
            r.slot = reuse
    return slots
