"""The surface model both pipelines light materials with: setting ``surface.model``.

``preview`` (default): UsdPreviewSurface as Storm evaluates it (:mod:`passkit.preview`,
``preview_surface.glsl``): albedo / pi diffuse weighted by 1 - F, GGX specular with
Schlick fresnel between F0 and F90, clearcoat, occlusion on every lobe, a DomeLight's
ambient on diffuse and specular. The light pre-pass approximates it within what its
light buffer holds (docs/attributes.md "UsdPreviewSurface", docs/lpp.md).

``blinn-phong``: Lambert + unnormalised Blinn-Phong, the model of "Light Pre Pass
Renderer on iPhone": a light of colour ``c`` facing a white surface shows ``c``, the
specular is ``specularColor (N.H)^n N.L`` with the exponent from roughness, occlusion
scales the ambient only. Stages and profiles that reproduce that look ask for it.

Declared alike by every pass that shades (``forward.shade``, ``forward.transparent``,
``lpp.gbuffer``, ``lpp.lights``, ``lpp.material``), so both pipelines honour it.
"""

from __future__ import annotations

import numpy as np

from passkit import preview
from passkit.passes import Setting

PREVIEW, BLINN_PHONG = "preview", "blinn-phong"

SETTINGS = (
    Setting(
        "surface.model",
        PREVIEW,
        "How materials are lit: preview (UsdPreviewSurface as Storm evaluates it; the light pre-pass approximates it) "
        "or blinn-phong (Lambert + Blinn-Phong, 'Light Pre Pass Renderer on iPhone': a light of colour c on a white surface shows c).",
        choices=(PREVIEW, BLINN_PHONG),
    ),
)


def defines(settings) -> dict[str, int]:
    """The shader define of the model (``SURFACE_BLINN_PHONG``, surface.glsl)."""
    return {"SURFACE_BLINN_PHONG": int(settings["surface.model"] == BLINN_PHONG)}


def blinn_phong(n, l, v, gloss) -> tuple[np.ndarray, np.ndarray]:
    """``(N.L, (N.H)^gloss N.L)`` for unit vectors in the last axis (twin of ``blinn_phong`` in lighting.glsl)."""
    n, l, v = (np.asarray(x, np.float64) for x in (n, l, v))
    ndl = np.clip(np.sum(n * l, -1), 0.0, 1.0)
    h = l + v
    h = h / np.maximum(np.linalg.norm(h, axis=-1, keepdims=True), 1e-20)
    spec = np.where(ndl > 0, np.clip(np.sum(n * h, -1), 0.0, 1.0) ** np.asarray(gloss, np.float64) * ndl, 0.0)
    return ndl, spec


def light(model: str, s: dict, n, l, v) -> tuple[np.ndarray, np.ndarray]:
    """(diffuse, specular) a light of unit colour adds to a surface ``s`` (the keys of ``Surface``, numpy), (..., 3)."""
    if model == BLINN_PHONG:
        ndl, spec = blinn_phong(n, l, v, s["gloss"])
        return np.asarray(s["diffuse"]) * ndl[..., None], np.asarray(s["specular"]) * spec[..., None]
    return preview.light(s["diffuse"], s["specular"], s["f90"], s["roughness"], n, l, v, coat=s["coat"], occlusion=s["occlusion"])


def ambient(model: str, s: dict, n, v, e_n, e_r) -> tuple[np.ndarray, np.ndarray]:
    """(diffuse, specular) of the ambient of irradiance ``e_n`` along n and ``e_r`` along the reflection of v."""
    if model == BLINN_PHONG:
        return np.asarray(s["diffuse"]) * s["occlusion"] * np.asarray(e_n), np.zeros(np.broadcast(np.asarray(e_n), np.asarray(s["diffuse"])).shape)
    return preview.ambient(s["diffuse"], s["specular"], s["roughness"], n, v, e_n, e_r, coat=s["coat"], occlusion=s["occlusion"])


def glossiness_from_roughness(r: float) -> float:
    """Blinn-Phong exponent for a UsdPreviewSurface ``roughness``.

    The exponent whose Blinn-Phong lobe matches a Beckmann lobe of
    ``alpha = r**2`` (Walter et al. 2007, "Microfacet models for refraction",
    ``n = 2 / alpha**2 - 2``), clamped to ``[1, 2048]``; ``r`` is floored at 0.01.
    Twin of ``gloss_from_roughness`` in ``lighting.glsl``.
    """
    r = max(float(r), 0.01)
    return float(min(max(2.0 / r**4 - 2.0, 1.0), 2048.0))
