"""The pass contract: what a plugin author subclasses and declares.

A pass is a class with

* ``name``: dotted, ``<plugin>.<pass>`` (``forward.shade``);
* ``settings``: the :class:`Setting` s it reads, each typed, with a default
  and documentation. Every ``--set`` key must be declared by some pass, so a
  typo is an error, not a silently ignored option;
* ``setup(builder, settings, profile)``: declares the resources it creates,
  reads and writes, its framebuffers, its programs and any capability it
  needs, through the :class:`~passkit.contract.Builder`. No GL here:
  ``passkit check`` runs ``setup`` only. Each created resource declares how
  ``--aov`` shows it in a PNG/JPG/TIF: ``builder.create(name, format, size,
  view=...)`` with a built-in view (``"color"``, the default: as stored;
  ``"radiance"``; ``"normal"``; ``"depth"``; ``"mask"``) or a numpy callable
  ``(pixels, info) -> rgb``, the twin of the pass's own encoding
  (:mod:`passkit.display`, ``docs/aovs.md``). An EXR gets the raw values.
  Each framebuffer declares what ``execute`` does to its attachments:
  ``builder.framebuffer(name, color, depth, clear=..., overwrite=..., samples_after=...)``
  (cleared first; covered entirely without being read; sampled after drawing, from
  another of its framebuffers), from which the graph picks load and store actions
  (``docs/loadstore.md``); undeclared attachments keep their contents;
* ``setup`` returns the pass's data (plugin API 1.2): whatever ``execute`` needs
  from it (a dataclass the pass defines, holding what it decided from the
  settings and profile, the names it declared, caches for its frames), or
  ``None``. The graph keeps it as long as the compiled graph lives; a pass keeps
  no per-graph state on ``self``. A pass whose ``setup`` declares nothing is culled;
* ``execute(ctx, data)``: draws, through the context only: ``ctx.use`` /
  ``ctx.clear`` a declared framebuffer, ``ctx.program(name)`` (a handle the pass
  hands back to the context), ``ctx.set`` / ``ctx.uniforms`` / ``ctx.set_matrix``,
  ``ctx.bind``, ``ctx.draw_fullscreen``, ``ctx.geometry``; the scene is
  ``ctx.scene``. A pass never creates GL objects, nor touches moderngl. Passes of
  plugins declaring API 1.1 or less get ``execute(ctx, scene)`` as before.

:func:`declare_fullscreen` declares the usual full-screen pass (inputs, output,
framebuffer, program) and returns the :class:`FullscreenDraw` that runs it.

A :class:`Pipeline` is a named list of pass names with default settings, or
another registered pipeline with passes added before or after named passes of
it, replacing or removing some (``extends=``), resolved when the registry is
built, so a pass the base pipeline gains later reaches every extension.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, ClassVar, Mapping

from passkit.errors import PasskitError

if TYPE_CHECKING:  # pragma: no cover
    from passkit.contract import Builder, Context, ProfileView, SettingsView
    from passkit.model import Scene

__all__ = ["INPUT_FILTERS", "FullscreenDraw", "Pass", "Pipeline", "Setting", "declare_fullscreen"]


def _parse_bool(value: Any) -> bool:
    if isinstance(value, bool):
        return value
    text = str(value).strip().lower()
    if text in ("1", "true", "yes", "on"):
        return True
    if text in ("0", "false", "no", "off"):
        return False
    raise ValueError(f"expected a boolean (true/false), got {value!r}")


def _parse_number(kind: type) -> Callable[[Any], Any]:
    def parse(value: Any):
        if isinstance(value, bool):
            raise ValueError(f"expected a {kind.__name__}, got {value!r}")
        try:
            number = kind(value)
        except (TypeError, ValueError):
            raise ValueError(f"expected a {kind.__name__}, got {value!r}") from None
        if kind is int and isinstance(value, float) and value != number:
            raise ValueError(f"expected an integer, got {value!r}")
        return number

    return parse


@dataclass(frozen=True)
class Setting:
    """One declared option of a pass.

    ``kind`` is ``bool``, ``int``, ``float`` or ``str``; ``choices`` restricts
    the value; ``parse`` overrides the conversion (it receives a string from
    ``--set`` or a typed value from a profile or stage and raises
    ``ValueError`` with a message on bad input).
    """

    key: str
    default: Any
    doc: str
    kind: type = str
    choices: tuple[Any, ...] | None = None
    minimum: float | None = None
    maximum: float | None = None
    parse: Callable[[Any], Any] | None = None

    def coerce(self, value: Any, origin: str) -> Any:
        """The typed value, or :class:`PasskitError` naming ``origin`` (``--set``, a profile file, a stage prim)."""
        convert = self.parse or {bool: _parse_bool, int: _parse_number(int), float: _parse_number(float), str: str}[self.kind]
        try:
            out = convert(value)
        except ValueError as err:
            raise PasskitError(f"{origin}: setting '{self.key}': {err}") from None
        if self.choices is not None and out not in self.choices:
            raise PasskitError(f"{origin}: setting '{self.key}' must be one of {', '.join(map(str, self.choices))}, got {value!r}")
        if self.minimum is not None and out < self.minimum or self.maximum is not None and out > self.maximum:
            raise PasskitError(f"{origin}: setting '{self.key}' must be within [{self.minimum}, {self.maximum}], got {value!r}")
        return out


class Pass:
    """Base class of every render pass (see the module docstring for the contract)."""

    name: ClassVar[str] = ""
    description: ClassVar[str] = ""
    settings: ClassVar[tuple[Setting, ...]] = ()
    #: Folder of this pass's ``*.vert.glsl``/``*.frag.glsl``; searched before the shared includes.
    shader_dir: ClassVar[Path | None] = None

    def setup(self, builder: "Builder", settings: "SettingsView", profile: "ProfileView") -> Any:
        """Declare through ``builder``; return the pass's data for ``execute`` (or ``None``)."""
        raise NotImplementedError

    def execute(self, ctx: "Context", data: Any) -> None:
        """Draw one frame with what ``setup`` returned (API 1.1 passes: ``execute(ctx, scene)``)."""
        raise NotImplementedError


#: the sampler filters of :func:`declare_fullscreen` inputs: ``ctx.bind``'s, and ``compare`` (``ctx.bind_compare``)
INPUT_FILTERS = ("linear", "nearest", "compare")


@dataclass(frozen=True)
class FullscreenDraw:
    """One full-screen program drawn over one framebuffer, as :func:`declare_fullscreen` declared it.

    ``inputs``: (sampler, resource, filter) bound on texture units 0, 1, ... in order;
    ``clear``: the (r, g, b, a) the framebuffer is cleared to first, or ``None`` (drawn over).
    """

    framebuffer: str
    program: str
    inputs: tuple[tuple[str, str, str], ...] = ()
    clear: tuple[float, float, float, float] | None = None

    def target(self, ctx: "Context") -> None:
        """Draw into the framebuffer from now on (cleared first when ``clear`` is declared)."""
        if self.clear is None:
            ctx.use(self.framebuffer)
        else:
            ctx.clear(self.framebuffer, color=self.clear)

    def begin(self, ctx: "Context") -> Any:
        """:meth:`target`, then the inputs bound; returns the program, for more uniforms before ``ctx.draw_fullscreen``."""
        self.target(ctx)
        prog = ctx.program(self.program)
        for unit, (sampler, resource, filter) in enumerate(self.inputs):
            if filter == "compare":
                ctx.bind_compare(prog, sampler, resource, unit)
            else:
                ctx.bind(prog, sampler, resource, unit, filter=filter)
        return prog

    def run(self, ctx: "Context", **uniforms: Any) -> None:
        """The whole draw: :meth:`begin`, the ``uniforms`` (``ctx.uniforms``), one full-screen triangle."""
        prog = self.begin(ctx)
        ctx.uniforms(prog, **uniforms)
        ctx.draw_fullscreen(prog)


def declare_fullscreen(
    builder: "Builder",
    fragment: str,
    output: str,
    *,
    inputs: Sequence[tuple[str, str] | tuple[str, str, str]] = (),
    create: Mapping[str, Any] | None = None,
    defines: dict[str, Any] | None = None,
    framebuffer: str = "out",
    program: str | None = None,
    clear: tuple[float, float, float, float] | None = None,
    overwrite: bool = True,
) -> FullscreenDraw:
    """Declare a full-screen pass in ``setup``: it samples ``inputs`` and draws ``fragment`` over ``output``.

    In declaration order: each input ``(sampler, resource[, filter])`` is read (``filter``
    ``linear``, the default, ``nearest`` or ``compare``: a depth-compare sampler; ``resource``
    may be an interface such as :data:`passkit.resources.SCENE_DEPTH`); ``output`` is created
    with ``builder.create(output, **create)`` when ``create`` is given (``format``, ``size``,
    ``view``, ``encoding``), else it is another pass's (or the back buffer); framebuffer
    ``framebuffer`` holds it, declared ``clear`` when a clear colour is given, else
    ``overwrite`` (the triangle covers it without blending; pass ``False`` for a draw that
    blends); program ``program`` (default: ``fragment``) is ``fullscreen.vert`` with
    ``<fragment>.frag.glsl`` and ``defines``. Returns the :class:`FullscreenDraw` for ``execute``.
    """
    bound = []
    for item in inputs:
        sampler, resource, *rest = item
        filter = rest[0] if rest else "linear"
        if filter not in INPUT_FILTERS:
            raise PasskitError(f"pass '{builder.pass_name}': input '{sampler}' filter must be one of {', '.join(INPUT_FILTERS)}, got {filter!r}")
        bound.append((sampler, builder.read(resource, compare=filter == "compare"), filter))
    if create is not None:
        builder.create(output, **create)
    builder.framebuffer(framebuffer, color=[output], clear=clear is not None, overwrite=clear is None and overwrite)
    name = program or fragment
    builder.program(name, "fullscreen", fragment, defines)
    return FullscreenDraw(framebuffer, name, tuple(bound), None if clear is None else tuple(clear))


#: The edits an extending pipeline may make to its base (its fields of that name).
_EDITS = ("before", "after", "replace", "remove")


@dataclass(frozen=True)
class Pipeline:
    """A named, ordered list of passes with default settings, or an extension of another pipeline.

    Order here only breaks ties: the graph orders passes by their resource
    dependencies, and culls those whose outputs nothing uses.

    The list form names every pass: ``Pipeline("mine", ("lpp.gbuffer", ..., "mine.x"))``.
    The extending form names a registered pipeline and how it differs from it::

        Pipeline("mine", ("mine.x",), extends="lpp")                  # lpp, then mine.x
        Pipeline("mine", extends="lpp", after={"lpp.material": "mine.x"},
                 before={"post.tonemap": ["mine.y", "mine.z"]},
                 replace={"post.bloom": "mine.bloom"}, remove=("post.photofilter",))

    It resolves, when the registry is built, to the base pipeline's resolved
    passes, each preceded by its ``before`` passes, replaced by its ``replace``
    passes (or dropped if listed in ``remove``) and followed by its ``after``
    passes; then ``passes``, appended. Anchors (the keys of ``before``,
    ``after`` and ``replace``, the names in ``remove``) are passes of the base;
    a value is one pass name or a sequence of them. The base may itself extend
    a pipeline (a chain). ``settings`` override the base's, and an empty
    ``description`` is the base's. An unknown base, an unknown anchor, a cycle
    of extensions or a pass listed twice is a :class:`PasskitError` naming the
    pipeline, its plugin and the name at fault (``docs/plugins.md``, "Extending
    a pipeline").
    """

    name: str
    passes: tuple[str, ...] = ()
    description: str = ""
    settings: dict[str, Any] = field(default_factory=dict)
    #: name of the registered pipeline this one extends; None: ``passes`` is the whole list
    extends: str | None = None
    #: base pass -> the passes inserted just before it
    before: Mapping[str, tuple[str, ...]] = field(default_factory=dict)
    #: base pass -> the passes inserted just after it
    after: Mapping[str, tuple[str, ...]] = field(default_factory=dict)
    #: base pass -> the passes that take its place
    replace: Mapping[str, tuple[str, ...]] = field(default_factory=dict)
    #: base passes left out
    remove: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        where = f"pipeline '{self.name}'"
        object.__setattr__(self, "passes", _names(self.passes, f"{where}: passes"))
        object.__setattr__(self, "remove", _names(self.remove, f"{where}: remove"))
        for edit in ("before", "after", "replace"):
            given = getattr(self, edit)
            if not isinstance(given, Mapping):
                raise PasskitError(f"{where}: {edit} must map a pass of the base pipeline to pass names, got {given!r}")
            object.__setattr__(self, edit, {str(k): _names(v, f"{where}: {edit}[{k!r}]") for k, v in given.items()})
        edits = [edit for edit in _EDITS if getattr(self, edit)]
        if self.extends is None:
            if edits:
                raise PasskitError(f"{where}: {', '.join(f'{e}=' for e in edits)} edits a base pipeline; name the base with extends='PIPELINE'")
            return
        if not isinstance(self.extends, str) or not self.extends:
            raise PasskitError(f"{where}: extends must name a pipeline, got {self.extends!r}")
        for anchor in self.remove:
            if anchor in self.replace:
                raise PasskitError(f"{where}: pass '{anchor}' is both replaced and removed")
        for anchor, names in self.replace.items():
            if not names:
                raise PasskitError(f"{where}: replace['{anchor}'] names no pass (to leave a pass out, list it in remove)")


def _names(value: Any, where: str) -> tuple[str, ...]:
    """One pass name or a sequence of them, as a tuple; :class:`PasskitError` naming ``where`` otherwise."""
    if isinstance(value, str):
        value = (value,)
    try:
        names = tuple(value)
    except TypeError:
        names = None
    if names is None or not all(isinstance(n, str) and n for n in names):
        raise PasskitError(f"{where}: expected a pass name or a sequence of pass names, got {value!r}")
    return names
