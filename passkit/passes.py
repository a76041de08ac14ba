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
* ``execute(ctx, scene)``: draws, with the GL objects the graph allocated
  for it (``ctx.texture(name)``, ``ctx.framebuffer(name)``, ``ctx.program(name)``).
  A pass never creates GL objects itself.

A :class:`Pipeline` is a named list of pass names with default settings.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, ClassVar

from passkit.errors import PasskitError

if TYPE_CHECKING:  # pragma: no cover
    from passkit.contract import Builder, Context, ProfileView, SettingsView
    from passkit.model import Scene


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

    def setup(self, builder: "Builder", settings: "SettingsView", profile: "ProfileView") -> None:
        raise NotImplementedError

    def execute(self, ctx: "Context", scene: "Scene") -> None:
        raise NotImplementedError


@dataclass(frozen=True)
class Pipeline:
    """A named, ordered list of passes with default settings.

    Order here only breaks ties: the graph orders passes by their resource
    dependencies, and culls those whose outputs nothing uses.
    """

    name: str
    passes: tuple[str, ...]
    description: str = ""
    settings: dict[str, Any] = field(default_factory=dict)
