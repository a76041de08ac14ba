"""numpy twins of ``shaders/lighting.glsl`` (same names, same conventions, float64).

Lambert diffuse + unnormalised Blinn-Phong specular; a light of colour ``c``
facing a white Lambertian surface shows ``c`` (no 1/pi, the SH post's
convention). Vectors are unit, ``l`` points toward the light, ``v`` toward the eye.
"""

from __future__ import annotations

import numpy as np


def falloff_linear(d, light_range, exponent=1.0):
    """``saturate(1 - d / range) ** exponent``."""
    return np.clip(1.0 - np.asarray(d, dtype=np.float64) / light_range, 0.0, 1.0) ** exponent


def falloff_inverse_quadratic(d, k):
    """``1 / (1 + k d + k d^2)``."""
    d = np.asarray(d, dtype=np.float64)
    return 1.0 / (1.0 + k * d + k * d * d)


def inverse_quadratic_radius(k: float, threshold: float) -> float:
    """The distance where ``1 / (1 + k d + k d^2)`` falls to ``threshold`` (0 < threshold < 1).

    Solves ``k d^2 + k d + 1 - 1/threshold = 0`` for its positive root.
    """
    c = 1.0 - 1.0 / threshold
    return float((-k + np.sqrt(k * k - 4.0 * k * c)) / (2.0 * k))


def toward_eye(eye, position):
    """Unit vectors from ``position`` (..., 3) toward ``eye``, a homogeneous (4,) point.

    ``eye`` is ``(position, 1)`` for a perspective camera, ``(backward axis, 0)`` for an
    orthographic one (:attr:`passkit.core.scene.model.Camera.eye`): ``normalize(eye.xyz - p * eye.w)``.
    """
    e = np.asarray(eye, dtype=np.float64)
    v = e[:3] - np.asarray(position, dtype=np.float64) * e[3]
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def blinn_phong(n, l, v, gloss):
    """(N.L, (N.H)^gloss * N.L) along the last axis."""
    n, l, v = (np.asarray(x, dtype=np.float64) for x in (n, l, v))
    ndl = np.clip(np.sum(n * l, axis=-1), 0.0, 1.0)
    h = l + v
    h = h / np.linalg.norm(h, axis=-1, keepdims=True)
    spec = np.where(ndl > 0, np.clip(np.sum(n * h, axis=-1), 0.0, 1.0) ** gloss * ndl, 0.0)
    return ndl, spec


def shade_point(position, normal, eye, albedo, specular, gloss, light_pos, light_color, light_range, exponent=1.0):
    """Radiance of surface points lit by one point light, as the forward pass computes it.

    ``eye``: the camera's homogeneous eye (:attr:`passkit.core.scene.model.Camera.eye`).
    """
    position = np.asarray(position, dtype=np.float64)
    to_light = np.asarray(light_pos, dtype=np.float64) - position
    d = np.linalg.norm(to_light, axis=-1, keepdims=True)
    l = to_light / np.maximum(d, 1e-6)
    ndl, spec = blinn_phong(normal, l, toward_eye(eye, position), gloss)
    att = falloff_linear(d[..., 0], light_range, exponent)
    color = np.asarray(light_color, dtype=np.float64)
    return (ndl * att)[..., None] * color * np.asarray(albedo) + (spec * att)[..., None] * color * np.asarray(specular)


# -- UsdLux diffuse / specular multipliers in the light arrays -----------------------------
#
# Both pipelines pass a light as (position or direction, range) + (colour, exponent), with no room
# for two more numbers, so the multipliers ``Light.diffuse`` / ``Light.specular`` travel as signs:
# a light becomes one entry ``colour * diffuse`` lighting both terms when the multipliers are
# equal, else a diffuse-only entry ``colour * diffuse`` and a specular-only entry
# ``colour * specular``. A specular-only entry stores its colour negated; a diffuse-only entry
# stores its exponent (or k) as ``-1 - exponent``. Twins: forward.frag.glsl, lightbuffer.glsl.


def light_entries(color, diffuse: float = 1.0, specular: float = 1.0) -> list[tuple[np.ndarray, bool, bool]]:
    """``[(colour, lights_diffuse, lights_specular)]`` for one light and its multipliers (>= 0)."""
    color = np.asarray(color, dtype=np.float64)
    d, s = max(float(diffuse), 0.0), max(float(specular), 0.0)
    if d == s:
        return [(color * d, True, True)] if d > 0 else []
    out = []
    if d > 0:
        out.append((color * d, True, False))
    if s > 0:
        out.append((color * s, False, True))
    return out


def encode_entry(color, exponent: float, lights_diffuse: bool, lights_specular: bool) -> tuple[np.ndarray, float]:
    """(rgb, a) of one entry: negated colour = specular only, ``-1 - exponent`` = diffuse only."""
    rgb = np.asarray(color, dtype=np.float64)
    e = max(float(exponent), 0.0)
    if lights_specular and not lights_diffuse:
        rgb = -rgb
    if lights_diffuse and not lights_specular:
        e = -1.0 - e
    return rgb, e


def decode_entry(rgb, a) -> tuple[np.ndarray, float, float, float]:
    """(colour, exponent, diffuse weight, specular weight): the shaders' reading of an entry."""
    rgb = np.asarray(rgb, dtype=np.float64)
    spec_only = float(np.min(rgb) < 0.0)
    diff_only = float(a < 0.0)
    return np.abs(rgb), (-1.0 - a if a < 0.0 else float(a)), 1.0 - spec_only, 1.0 - diff_only
