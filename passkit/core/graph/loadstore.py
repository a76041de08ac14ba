"""Load and store actions of every framebuffer attachment, and a tile-based GPU's memory traffic.

A tile-based GPU (the PowerVR SGX of the iOS profiles; Apple, Mali and Adreno GPUs)
renders a framebuffer one screen tile at a time in on-chip memory. When a framebuffer
is bound, each attachment is *loaded* from memory into the tile (``load``), set to
its clear value (``clear``) or left undefined (``dont_care``); when rendering moves on,
each is *stored* back to memory (``store``) or thrown away (``discard``). Vulkan
(``VkAttachmentLoadOp``/``StoreOp``) and Metal (``MTLLoadAction``/``MTLStoreAction``)
take them as arguments; OpenGL ES infers them: a clear first is ``clear``,
``glInvalidateFramebuffer`` (``glDiscardFramebufferEXT`` on ES 2.0) before drawing
is ``dont_care``, after drawing ``discard``. Everything else is ``load``/``store``.

A pass declares what it does with an attachment, the graph decides the actions
(``builder.framebuffer(..., clear=..., overwrite=..., samples_after=...)``;
``docs/loadstore.md``):

load
    ``clear`` when the pass declares it clears the attachment first; ``dont_care``
    when it declares it overwrites every pixel without reading (a full-screen draw
    without blending), or when no earlier pass of the frame wrote the resource;
    ``load`` otherwise (the pass blends, tests depth against it, draws a part of it).
store
    ``store`` when the next pass touching the resource uses its contents (samples
    it, tests against it, draws over it without clearing), when it is an output
    (the back buffer, a requested AOV) and no later pass replaces it, or when the
    pass samples it after drawing it (``samples_after``: ``csm.blur``, ``post.bloom``);
    ``discard`` otherwise (depth after its last test, targets nothing reads again).

The tile model of the figures (``bytes_loaded``/``bytes_stored`` per pass): an
attachment costs ``width * height * bytes per texel`` of memory traffic when loaded
and when stored; ``clear``, ``dont_care`` and ``discard`` cost nothing. A resource a
pass samples (``builder.read``, ``samples_after``) costs its full size once per pass
(each texel read once). Each declared framebuffer is one render pass. No passkit
target is multisampled, so there is no resolve traffic.

:class:`passkit.core.gpu.invalidate.Invalidator` applies a plan on the GL context (setting ``graph.loadstore``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Sequence

from passkit.errors import PasskitError
from passkit.passes import Setting
from passkit.resources import format_info

if TYPE_CHECKING:  # pragma: no cover
    from passkit.core.graph.compile import CompiledGraph, PassNode

CLEAR, LOAD, DONT_CARE = "clear", "load", "dont_care"
STORE, DISCARD = "store", "discard"

SETTINGS = (
    Setting(
        "graph.loadstore",
        "invalidate",
        "How the executor applies the load/store actions (docs/loadstore.md): invalidate (glInvalidateFramebuffer, GL 4.3 / ES 3.0, "
        "for dont_care loads before a pass and discards after it, where the context has it), off (no calls), or poison (fill those "
        "attachments with garbage instead, as a tile-based GPU may leave them: a pass whose declarations are wrong then renders wrongly).",
        choices=("invalidate", "off", "poison"),
    ),
)

# what `poison` fills attachments with: far from any clear value a pass uses
POISON_COLOR = (8.0, -1.0, 8.0, 0.5)
POISON_DEPTH = 0.0
POISON_STENCIL = 0xA5


@dataclass(frozen=True)
class FramebufferDecl:
    """What a pass's ``execute`` does to the attachments of one framebuffer (``builder.framebuffer``'s keywords).

    ``starts``: attachment -> ``"clear"`` or ``"overwrite"``; ``samples_after``: the
    attachments the pass samples after drawing them, from another of its framebuffers.
    """

    starts: dict[str, str]
    samples_after: frozenset[str]


def declare_framebuffer(
    pass_name: str, framebuffer: str, color: Sequence[str], depth: str | None, depth_writes: bool,
    clear: bool | str | Sequence[str], overwrite: bool | str | Sequence[str], samples_after: bool | str | Sequence[str],
) -> FramebufferDecl:
    """Check ``builder.framebuffer``'s ``clear``, ``overwrite`` and ``samples_after``.

    Each is ``True`` (every attachment), ``False`` (none), a name or names. A depth
    attached with ``depth_writes=False`` keeps its contents and is not drawn, so it is none of them.
    """
    attached = [*color, *([depth] if depth else [])]
    where = f"pass '{pass_name}': framebuffer '{framebuffer}'"

    def names(what: str, given) -> list[str]:
        out = attached if given is True else [] if given is False else [given] if isinstance(given, str) else list(given)
        for name in out:
            if name not in attached:
                raise PasskitError(f"{where} {what} '{name}', which it does not attach (it attaches: {', '.join(attached) or 'nothing'})")
            if name == depth and not depth_writes:
                raise PasskitError(f"{where} {what} '{name}', which it attaches with depth_writes=False (for testing only: kept, not drawn)")
        return out

    starts: dict[str, str] = {}
    for start, given in (("clear", clear), ("overwrite", overwrite)):
        for name in names(f"{start}s", given):
            if name in starts:
                raise PasskitError(f"{where} declares '{name}' both cleared and overwritten")
            starts[name] = start
    return FramebufferDecl(starts, frozenset(names("samples after drawing", samples_after)))


@dataclass(frozen=True)
class AttachmentActions:
    """One attachment of one framebuffer of one pass.

    ``point``: ``color<i>``, ``depth`` or ``depth_stencil``. ``bytes``: width x height x
    bytes per texel. ``needed_after``: what it holds after the pass is used (by a later
    pass, or as an output).
    """

    resource: str
    point: str
    load: str
    store: str
    bytes: int
    needed_after: bool


@dataclass(frozen=True)
class FramebufferActions:
    name: str
    attachments: tuple[AttachmentActions, ...]


@dataclass(frozen=True)
class PassTraffic:
    """A pass's framebuffers with their actions, the resources it samples ``(name, bytes)``, and its traffic in bytes."""

    name: str
    framebuffers: tuple[FramebufferActions, ...]
    sampled: tuple[tuple[str, int], ...]

    @property
    def bytes_loaded(self) -> int:
        """Attachments loaded into tile memory plus every sampled resource once, in bytes."""
        return sum(a.bytes for fb in self.framebuffers for a in fb.attachments if a.load == LOAD) + sum(b for _, b in self.sampled)

    @property
    def bytes_stored(self) -> int:
        """Attachments stored from tile memory, in bytes."""
        return sum(a.bytes for fb in self.framebuffers for a in fb.attachments if a.store == STORE)

    def as_dict(self) -> dict:
        return {
            "load_store": {fb.name: {a.resource: {"point": a.point, "load": a.load, "store": a.store} for a in fb.attachments} for fb in self.framebuffers},
            "bytes_loaded": self.bytes_loaded,
            "bytes_stored": self.bytes_stored,
        }


@dataclass(frozen=True)
class LoadStorePlan:
    """Every pass's :class:`PassTraffic`, in execution order."""

    passes: tuple[PassTraffic, ...]

    def of(self, pass_name: str) -> PassTraffic:
        return next(t for t in self.passes if t.name == pass_name)

    @property
    def bytes_per_frame(self) -> int:
        """Bytes loaded plus bytes stored, summed over the passes."""
        return sum(t.bytes_loaded + t.bytes_stored for t in self.passes)


def plan_load_store(graph: "CompiledGraph") -> LoadStorePlan:
    """The actions of every framebuffer attachment of ``graph`` (module docstring: the rules)."""
    order = graph.passes
    written: set[str] = set()  # resources some earlier pass of the frame wrote
    out = []
    for i, node in enumerate(order):
        shared = _attached_more_than_once(node)
        resampled = [res for decl in node.framebuffer_decls.values() for res in sorted(decl.samples_after)]
        fbs = []
        for fb, (color, depth) in node.framebuffers.items():
            starts = node.framebuffer_decls[fb].starts
            actions = []
            for point, res in _points(graph, color, depth):
                start = starts.get(res)
                if start == "clear":
                    load = CLEAR
                elif start == "overwrite":
                    load = DONT_CARE
                else:
                    load = LOAD if res in written or res in shared else DONT_CARE
                after = _needed_after(order, i, res, graph.resources[res].output)
                store = STORE if after or res in shared or res in resampled else DISCARD
                actions.append(AttachmentActions(res, point, load, store, graph.resources[res].bytes, after))
            fbs.append(FramebufferActions(fb, tuple(actions)))
        sampled = tuple((r, graph.resources[r].bytes) for r in [*node.reads, *resampled])
        out.append(PassTraffic(node.name, tuple(fbs), sampled))
        written.update([*node.creates, *node.writes])
    return LoadStorePlan(tuple(out))


def _points(graph, color, depth) -> list[tuple[str, str]]:
    points = [(f"color{k}", res) for k, res in enumerate(color)]
    if depth:
        points.append(("depth_stencil" if format_info(graph.resources[depth].decl.format).stencil else "depth", depth))
    return points


def _attached_more_than_once(node: "PassNode") -> set[str]:
    """Resources in more than one framebuffer of ``node``: the pass may bind them in any order, so each keeps its contents."""
    seen: set[str] = set()
    twice: set[str] = set()
    for color, depth in node.framebuffers.values():
        for res in {*color, *([depth] if depth else [])}:
            (twice if res in seen else seen).add(res)
    return twice


def _needed_after(order, i: int, res: str, output: bool) -> bool:
    """Whether what ``res`` holds after pass ``i`` is used: by the next pass touching it, else as an output."""
    for node in order[i + 1 :]:
        if res in node.touches():
            return _uses_contents(node, res)
    return output


def _uses_contents(node: "PassNode", res: str) -> bool:
    """Whether ``node`` uses what ``res`` holds when it starts: samples it, tests against it, or draws over it without a declared clear/overwrite."""
    if res in node.reads or res in node.depth_tests:
        return True
    uses = [fb for fb, (color, depth) in node.framebuffers.items() if res in color or res == depth]
    if not uses:
        return True  # written some other way (a texture upload, a copy): assume it keeps what is there
    return any(res not in node.framebuffer_decls[fb].starts for fb in uses)


def api_note(graph: "CompiledGraph") -> str:
    """One line for ``passkit check``: the frame's clears, ``dont_care`` loads and discards, and the GL call each is on the profile's API."""
    plan = graph.load_store()
    actions = [a for t in plan.passes for fb in t.framebuffers for a in fb.attachments]
    clears = sum(a.load == CLEAR for a in actions)
    dont_care = sum(a.load == DONT_CARE for a in actions)
    discards = sum(a.store == DISCARD for a in actions)
    if graph.profile.caps["shading_language"] == "glsl_es_100":
        call = "on OpenGL ES 2.0 each dont_care and discard is glDiscardFramebufferEXT (GL_EXT_discard_framebuffer), on ES 3.0 glInvalidateFramebuffer"
    else:
        call = "each dont_care and discard is glInvalidateFramebuffer (GL 4.3 / ES 3.0)"
    plural = lambda n, word: f"{n} {word}" + ("" if n == 1 else "s")  # noqa: E731
    return (
        f"load/store per frame: {plural(clears, 'clear')}, {plural(dont_care, 'dont_care load')}, {plural(discards, 'discard')}; {call}; "
        f"{plan.bytes_per_frame / 2**20:.1f} MiB of tile memory traffic (docs/loadstore.md)"
    )
