"""The point-light falloff every pipeline honours: the ``lpp.falloff`` settings, resolved.

Two settings (GLSL ``point_falloff`` in ``shaders/lighting.glsl``, numpy twin
:func:`passkit.lighting.point_falloff`):

* ``linear`` (default): each light's own falloff (``Light.falloff``): Storm's
  inverse square ``1 / d^2`` for a UsdLux light that authors neither
  ``passkit:range`` nor ``passkit:falloffExponent``, else ``saturate(1 - d /
  range) ** exponent`` with those (``docs/attributes.md`` 2.5);
* ``inverse-quadratic``: ``1 / (1 + k d + k d^2)`` (``lpp.falloff.k``, per metre),
  cut to 0 where it drops below ``lpp.falloff.threshold``, at the same radius for
  every light (:func:`passkit.lighting.inverse_quadratic_radius`: 15.5 m for
  k = 1 and 1/256). The "Light Pre Pass Renderer on iPhone" comparison: a physically
  plausible falloff needs light volumes far larger than the lit area.

The keys keep the ``lpp.`` prefix of the light pre-pass, which introduced them, and are
declared, identically, by every pass that lights point lights (``lpp.lights``,
``forward.shade``, ``forward.transparent``): one stage setting lights the same under
either pipeline, so ``forward`` stays the reference of ``lpp`` with either falloff.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

from passkit.lighting import FALLOFF_INVERSE_SQUARE, inverse_quadratic_radius
from passkit.passes import Setting

__all__ = ["LINEAR", "SETTINGS", "PointFalloff"]

SETTINGS = (
    Setting("lpp.falloff", "linear", "Point-light falloff of every pipeline (lpp and forward): linear saturate(1 - d/range)^exponent, or inverse-quadratic 1/(1 + k d + k d^2).", choices=("linear", "inverse-quadratic")),
    Setting("lpp.falloff.k", 1.0, "k of the inverse-quadratic falloff, 1/metres.", kind=float, minimum=1e-6),
    Setting("lpp.falloff.threshold", 1.0 / 256.0, "The inverse-quadratic falloff is cut to 0 (and light volumes end) where it drops below this.", kind=float, minimum=1e-6, maximum=0.5),
)


@dataclass(frozen=True)
class PointFalloff:
    """The resolved falloff: what a pass puts in a point light's (radius, exponent-or-k) slots."""

    inverse_quadratic: bool = False
    k: float = 1.0
    threshold: float = 1.0 / 256.0

    @classmethod
    def from_settings(cls, settings: Mapping[str, Any]) -> "PointFalloff":
        return cls(settings["lpp.falloff"] == "inverse-quadratic", float(settings["lpp.falloff.k"]), float(settings["lpp.falloff.threshold"]))

    def defines(self) -> dict[str, int]:
        return {"FALLOFF_INVERSE_QUADRATIC": int(self.inverse_quadratic)}

    def radius(self, light) -> float:
        """Metres from the light where its falloff reaches 0: its range, or the inverse-quadratic cut-off."""
        return inverse_quadratic_radius(self.k, self.threshold) if self.inverse_quadratic else float(light.range)

    def parameter(self, light) -> float:
        """The falloff's second number: the light's exponent (linear), :data:`~passkit.lighting.FALLOFF_INVERSE_SQUARE`
        (a light with Storm's inverse-square falloff) or k (inverse-quadratic, every light)."""
        if self.inverse_quadratic:
            return self.k
        return FALLOFF_INVERSE_SQUARE if getattr(light, "falloff", "linear") == "inverse-square" else float(light.falloff_exponent)


LINEAR = PointFalloff()
