"""The stage-modifier contract.

A stage modifier edits the stage before extraction (for example: add a
dominant DistantLight computed from a DomeLight's spherical harmonics, or
override a SkelAnimation so feet rest on terrain). The core runs it with
the stage's *session layer* as edit target, so the files on disk, and the
layers in memory that came from them, are never modified; it checks that
afterwards and names the modifier that broke the rule.

Modifiers declare ``reads`` and ``writes`` as free-form aspect names
(``"lights"``, ``"skel.animation"``, ...). A modifier that reads an aspect
another writes runs after it; ties keep registration order.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, ClassVar

if TYPE_CHECKING:  # pragma: no cover
    from pxr import Usd

    from passkit.contract import SettingsView as Settings
    from passkit.passes import Setting

__all__ = ["StageModifier"]


class StageModifier:
    """Base class of stage modifiers."""

    name: ClassVar[str] = ""
    description: ClassVar[str] = ""
    reads: ClassVar[tuple[str, ...]] = ()
    writes: ClassVar[tuple[str, ...]] = ()
    settings: ClassVar[tuple["Setting", ...]] = ()

    def applies(self, stage: "Usd.Stage", settings: "Settings") -> bool:
        """Whether the stage opts in (default: always)."""
        return True

    def modify(self, stage: "Usd.Stage", time: Any, settings: "Settings") -> None:
        """Edit ``stage`` at ``time`` (a ``Usd.TimeCode``); the edit target is the session layer."""
        raise NotImplementedError
