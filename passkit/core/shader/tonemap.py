"""numpy twins of ``shaders/tonemap.glsl``: Hable's filmic curve, the photo filter, the post grade.

The display encode (gamma or sRGB) is :func:`passkit.color.display_encode`.

* Filmic (John Hable): ``f(x) = (x (A x + C B) + D E) / (x (A x + B) + D F) - E / F`` and
  ``ldr = f(bias * hdr) / f(W)`` with A = 0.15, B = 0.50, C = 0.10, D = 0.20, E = 0.02,
  F = 0.30, W = 11.2; ``hdr`` is exposed linear radiance (radiance * 2^exposure).
  ``post.tonemap.curve = none`` (the default) applies no curve: the exposed radiance is clipped
  to [0, 1] (:func:`tone_curve`), as usdrecord writes Storm's colour buffer to an 8-bit image.
* Photo filter, luminosity preserved: ``t = mix(c, c * tint, density)``,
  ``out = t * L(c) / max(L(t), 1e-5)`` with Rec.709 luminance ``L``.
"""

from __future__ import annotations

import numpy as np

from passkit.color import display_encode, luminance

A, B, C, D, E, F = 0.15, 0.50, 0.10, 0.20, 0.02, 0.30
WHITE = 11.2


def hable_curve(x):
    x = np.asarray(x, dtype=np.float64)
    return (x * (A * x + C * B) + D * E) / (x * (A * x + B) + D * F) - E / F


def tonemap_filmic(hdr, bias: float = 2.0):
    """Exposed linear radiance -> tone-mapped linear; 1 at ``hdr = WHITE / bias``."""
    return hable_curve(bias * np.maximum(np.asarray(hdr, dtype=np.float64), 0.0)) / hable_curve(WHITE)


def photo_filter(c, tint, density: float):
    """Tint ``c`` (..., 3) toward ``c * tint`` by ``density``, keeping its luminance."""
    c = np.asarray(c, dtype=np.float64)
    filtered = c + (c * np.asarray(tint, dtype=np.float64) - c) * density
    return filtered * (luminance(c) / np.maximum(luminance(filtered), 1e-5))[..., None]


TONE_CURVES = ("none", "filmic")


def tone_curve(hdr, bias: float = 2.0, curve: str = "none"):
    """The curve ``post.tonemap.curve`` names: ``filmic`` (:func:`tonemap_filmic`) or ``none`` (clipped to [0, 1])."""
    if curve == "filmic":
        return tonemap_filmic(hdr, bias)
    if curve == "none":
        return np.clip(np.asarray(hdr, dtype=np.float64), 0.0, 1.0)
    raise ValueError(f"unknown tone curve {curve!r}; expected one of {TONE_CURVES}")


def post_grade(hdr, bias: float, tint, density: float, curve: str = "none"):
    """Tone curve, then photo filter (before the display encode)."""
    return photo_filter(tone_curve(hdr, bias, curve), tint, density)


def post_display(radiance, *, exposure: float = 0.0, curve: str = "none", bias: float = 2.0, tint=(1.0, 1.0, 1.0), density: float = 0.0, gamma: float = 0.0):
    """Linear radiance (..., 3) -> display-encoded [0, 1], as ``post.present`` does (no bloom): gamma <= 0 is sRGB.

    ``exposure`` in stops: ``post.exposure`` plus ``log2`` of the camera's exposure scale; ``curve``
    is ``post.tonemap.curve``. The defaults are the post chain's: no curve, no photo filter.
    """
    hdr = np.asarray(radiance, dtype=np.float64) * 2.0**exposure
    return display_encode(post_grade(hdr, bias, tint, density, curve), gamma)
