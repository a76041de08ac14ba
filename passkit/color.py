"""numpy twins of the shared colour GLSL: luminance (``common.glsl``), exposure and display encoding (``color.glsl``)."""

from __future__ import annotations

import numpy as np

__all__ = ["REC709", "display_encode", "gamma_uniform", "luminance", "parse_gamma", "srgb_encode"]

REC709 = np.array([0.2126, 0.7152, 0.0722])  # relative luminance weights of linear Rec.709


def luminance(c):
    """Relative luminance of linear Rec.709 colours (..., 3), as ``luminance()`` of common.glsl."""
    return np.asarray(c, dtype=np.float64) @ REC709


def srgb_encode(c):
    """IEC 61966-2-1 sRGB transfer function of linear values (clamped to [0, 1])."""
    c = np.clip(np.asarray(c, dtype=np.float64), 0.0, 1.0)
    return np.where(c < 0.0031308, c * 12.92, 1.055 * c ** (1 / 2.4) - 0.055)


def display_encode(c, gamma: float):
    """``c ** (1 / gamma)`` for ``gamma > 0``; the sRGB curve for ``gamma <= 0``."""
    if gamma > 0:
        return np.clip(np.asarray(c, dtype=np.float64), 0.0, 1.0) ** (1.0 / gamma)
    return srgb_encode(c)


def parse_gamma(value) -> str | float:
    """A ``post.gamma`` value: ``"srgb"`` (the sRGB curve) or a positive number."""
    if isinstance(value, str) and value.strip().lower() == "srgb":
        return "srgb"
    try:
        gamma = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"expected 'srgb' or a positive number, got {value!r}") from None
    if isinstance(value, bool) or gamma <= 0:
        raise ValueError(f"expected 'srgb' or a positive number, got {value!r}")
    return gamma


def gamma_uniform(gamma: str | float) -> float:
    """The shader's ``u_gamma``: the power, or 0 to select the sRGB curve."""
    return 0.0 if gamma == "srgb" else float(gamma)
