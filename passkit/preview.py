"""UsdPreviewSurface as Storm evaluates it: the numpy twin of ``passkit/core/shader/glsl/preview_surface.glsl``.

Storm's ``previewSurface.glslfx`` (OpenUSD 24.08, ``Preview.Lighting`` and
``Preview.LightIntegration``), read for its formulas (docs/attributes.md
"UsdPreviewSurface"). Every function takes arrays that broadcast: vectors in the
last axis (..., 3), unit length, ``l`` toward the light and ``e`` toward the eye.

Units: a light's colour is the radiance scale Storm's lights carry (colour x
intensity x 2^exposure ...); the diffuse lobe is ``albedo / pi``, so a white
Lambertian surface facing a light of colour ``c`` shows ``c / pi``. The ambient
(an environment's irradiance ``E`` as passkit's SH and Storm's irradiance map hold
it: what a white Lambertian surface shows) lights the diffuse ``albedo (1 - F0) E``.
"""

from __future__ import annotations

import numpy as np

PI = 3.14159265
EPSILON = 0.001


def _dot(a, b) -> np.ndarray:
    return np.sum(np.asarray(a, np.float64) * np.asarray(b, np.float64), axis=-1)


def fresnel(e_dot_h) -> np.ndarray:
    """Schlick's ``(1 - E.H)^5`` (E.H clamped to >= 0)."""
    return np.maximum(1.0 - np.asarray(e_dot_h, np.float64), 0.0) ** 5


def distribution(roughness, n_dot_h) -> np.ndarray:
    """GGX of ``alpha = roughness^2``: ``(alpha^2 + 0.001) / (pi (N.H^2 (alpha^2 - 1) + 1)^2)``."""
    a2 = np.asarray(roughness, np.float64) ** 4
    d = np.asarray(n_dot_h, np.float64) ** 2 * (a2 - 1.0) + 1.0
    return (a2 + EPSILON) / (PI * d * d)


def geometric(roughness, n_dot_l, n_dot_e) -> np.ndarray:
    """Schlick-GGX of ``k = alpha / 2`` for both directions."""
    k = np.asarray(roughness, np.float64) ** 2 * 0.5
    nl, ne = np.asarray(n_dot_l, np.float64), np.asarray(n_dot_e, np.float64)
    return ne / (ne * (1.0 - k) + k) * (nl / (nl * (1.0 - k) + k))


def specular_lobe(f0, f90, roughness, fr, n_dot_l, n_dot_e, n_dot_h) -> np.ndarray:
    """``mix(f0, f90, fr) D G / (4 N.L N.E + 0.001)``, roughness floored at 0.001; (..., 3)."""
    r = np.maximum(np.asarray(roughness, np.float64), EPSILON)
    dg = distribution(r, n_dot_h) * geometric(r, n_dot_l, n_dot_e)
    f = np.asarray(f0, np.float64) + (np.asarray(f90, np.float64) - np.asarray(f0, np.float64)) * np.asarray(fr, np.float64)[..., None]
    return f * (dg / (4.0 * np.asarray(n_dot_l) * np.asarray(n_dot_e) + EPSILON))[..., None]


def workflow(base, *, metallic=0.0, specular_color=None, ior=1.5, opacity=1.0):
    """``(albedo, f0, f90)`` of Storm's two workflows from the authored inputs (each (..., 3) or scalar).

    Metallic (``specular_color`` None): ``spec = mix(1, base, m)``, ``F0 = mix(R^2 spec, spec, m)``,
    ``F90 = spec``, ``albedo = base (1 - m)``, with ``R = (1 - ior) / (1 + ior)``; specular:
    ``F0 = specularColor``, ``F90 = 1``, ``albedo = base``. ``base`` is premultiplied by ``opacity``
    first, as Storm does.
    """
    b = np.asarray(base, np.float64) * np.asarray(opacity, np.float64)
    if specular_color is not None:
        return b, np.broadcast_to(np.asarray(specular_color, np.float64), b.shape), np.ones_like(b)
    m = np.asarray(metallic, np.float64)
    m = m[..., None] if m.ndim else m  # (...,) per pixel -> (..., 1)
    r2 = ((1.0 - ior) / (1.0 + ior)) ** 2
    spec = 1.0 + (b - 1.0) * m
    return b * (1.0 - m), r2 * spec + (spec - r2 * spec) * m, spec


def coat_f0(ior=1.5) -> float:
    """The clearcoat's F0: ``((1 - ior) / (1 + ior))^2``."""
    return ((1.0 - ior) / (1.0 + ior)) ** 2


def light(albedo, f0, f90, roughness, n, l, e, *, coat=(0.0, 0.01, 0.04), occlusion=1.0):
    """(diffuse, specular) a light of unit colour along ``l`` adds, N.L and occlusion included; each (..., 3)."""
    n, l, e = (np.asarray(x, np.float64) for x in (n, l, e))
    hv = e + l
    h = hv / np.maximum(np.linalg.norm(hv, axis=-1, keepdims=True), 1e-6)
    nl, ne, nh = (np.maximum(_dot(n, x), 0.0) for x in (l, e, h))
    fr = fresnel(np.maximum(_dot(e, h), 0.0))
    spec = specular_lobe(f0, f90, roughness, fr, nl, ne, nh)
    amount, coat_roughness, cf0 = coat
    if amount > 0.0:
        spec = spec + amount * specular_lobe(np.full(3, cf0), np.ones(3), coat_roughness, fr, nl, ne, nh)
    f = np.asarray(f0, np.float64) + (np.asarray(f90, np.float64) - np.asarray(f0, np.float64)) * fr[..., None]
    occ = np.asarray(occlusion, np.float64)[..., None] if np.ndim(occlusion) else occlusion
    diffuse = occ * nl[..., None] * np.asarray(albedo, np.float64) / PI * (1.0 - f)
    return diffuse, occ * nl[..., None] * spec


def env_brdf(roughness, n_dot_e) -> np.ndarray:
    """Karis's analytic fit of the split-sum table: (..., 2) = (scale of F0, bias)."""
    r = np.asarray(roughness, np.float64)[..., None] * np.array([-1.0, -0.0275, -0.572, 0.022]) + np.array([1.0, 0.0425, 1.04, -0.04])
    a004 = np.minimum(r[..., 0] ** 2, np.exp2(-9.28 * np.asarray(n_dot_e, np.float64))) * r[..., 0] + r[..., 1]
    return np.stack([-1.04 * a004 + r[..., 2], 1.04 * a004 + r[..., 3]], axis=-1)


def ambient(albedo, f0, roughness, n, e, e_n, e_r, *, coat=(0.0, 0.01, 0.04), occlusion=1.0):
    """(diffuse, specular) of the ambient: ``albedo (1 - F0) E(n)`` and ``E(r) (F0 A + B)`` (+ clearcoat), occluded."""
    ne = np.maximum(_dot(n, e), 0.0)
    ab = env_brdf(np.maximum(np.asarray(roughness, np.float64), EPSILON), ne)
    e_r = np.asarray(e_r, np.float64)
    spec = e_r * (np.asarray(f0, np.float64) * ab[..., :1] + ab[..., 1:])
    amount, _coat_roughness, cf0 = coat
    if amount > 0.0:
        spec = spec + e_r * (amount * cf0 * ab[..., :1] + ab[..., 1:])
    occ = np.asarray(occlusion, np.float64)[..., None] if np.ndim(occlusion) else occlusion
    return occ * np.asarray(albedo, np.float64) * (1.0 - np.asarray(f0, np.float64)) * np.asarray(e_n, np.float64), occ * spec


def reflect(e, n) -> np.ndarray:
    """The mirror direction of ``e`` (toward the eye) about ``n``: ``2 (n.e) n - e``."""
    e, n = np.asarray(e, np.float64), np.asarray(n, np.float64)
    return 2.0 * _dot(n, e)[..., None] * n - e
