"""The scene target: where pipelines accumulate linear radiance before post-processing.

With ``color_half_float`` (or ``color_float``) it is ``rgba16f`` holding linear
radiance as is. Without (``iphone4``) it is ``rgba8`` holding
``radiance / LDR_RANGE``: linear, range-encoded, so additive light batches
still sum correctly (they would not in gamma space). Radiance above
``LDR_RANGE`` clips there and the step is ``LDR_RANGE / 255`` (0.0157):
documented limits of the fallback, not silent ones. The creating pass declares
:func:`scene_encoding`; readers decode with ``ctx.encoding(SCENE).decode`` or
the GLSL include ``scene.glsl`` (``scene_decode(uv)``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from passkit.resources import Encoding

if TYPE_CHECKING:  # pragma: no cover
    from passkit.profile_view import ProfileView as Profile

SCENE = "scene_hdr"
LDR_RANGE = 4.0


def scene_format(profile: Profile) -> tuple[str, float]:
    """(format, scale): the scene target's format and the factor radiance is stored with."""
    if profile.caps["color_half_float"]:
        return "rgba16f", 1.0
    if profile.caps["color_float"]:
        return "rgba32f", 1.0
    return "rgba8", 1.0 / LDR_RANGE


def scene_encoding(profile: Profile) -> Encoding:
    """The scene target's declared :class:`~passkit.resources.Encoding` on ``profile`` (what readers decode with)."""
    return Encoding(scene_format(profile)[1])


def has_linear_hdr(profile: Profile) -> bool:
    return scene_format(profile)[1] == 1.0
