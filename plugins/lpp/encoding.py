"""numpy twins of the light pre-pass encodings (``shaders/gbuffer.glsl``, ``shaders/lightbuffer.glsl``).

Normals (``packed`` layout): the spheremap transform of "A bit more deferred -
CryEngine 3" (Mittring 2009), with z negated because OpenGL view space has
visible normals pointing toward +Z (the original is written for a view space
whose visible normals have z < 0)::

    encode: enc = normalize(n.xy) * sqrt(n.z * 0.5 + 0.5);  stored as enc * 0.5 + 0.5
    decode: e = stored * 2 - 1;  n.z = 2 |e|^2 - 1;  n.xy = normalize(e) * sqrt(1 - n.z^2)

It is exact up to storage precision except at n.z = -1 (facing straight away
from the camera, never visible), and n.xy = 0 encodes as (1, 0) * 1.

Normals (``depth`` layout) are stored "without encoding": ``n`` as is in a
16-bit float target, ``n * 0.5 + 0.5`` in an 8-bit one (a range remap, no
compression).

The G-buffer's A holds the specular lobe's parameter of the surface model
(``surface.model``, :mod:`passkit.surface_model`): UsdPreviewSurface's roughness
as is (``preview``, 1/255 steps in 8 bits), or the Blinn-Phong exponent (1 to
2048) as ``log2(gloss) / 11`` (``blinn-phong``), so 8-bit targets keep a 1.5%
step over the range.

Light buffer: RGB = sum ``N.L * att * colour * diffuse``, A = sum ``spec * att
* luminance(colour) * specular`` with ``spec`` = ``(N.H)^gloss * N.L`` (blinn-phong) or
UsdPreviewSurface's specular lobe without its fresnel colour, ``D G / (4 N.L N.E + 0.001) N.L``
(:func:`preview_lobe`; the material pass multiplies it by F0) (Rec.709 luminance; ``diffuse`` / ``specular`` the light's UsdLux
multipliers, carried in point-light rows as signs: :func:`passkit.lighting.encode_entry`). In an rgba8 light buffer (no half-float
targets) every value is stored divided by ``LIGHT_RANGE``: linear, so additive
blending still sums, clipping above ``LIGHT_RANGE`` with a step of ``LIGHT_RANGE / 255``.
"""

from __future__ import annotations

import numpy as np

GLOSS_LOG2_MAX = 11.0  # log2(2048)
LIGHT_RANGE = 4.0
LUMINANCE = np.array([0.2126, 0.7152, 0.0722])


def encode_normal(n):
    n = np.asarray(n, dtype=np.float64)
    xy = n[..., :2]
    length = np.linalg.norm(xy, axis=-1, keepdims=True)
    direction = np.where(length > 1e-8, xy / np.maximum(length, 1e-30), np.array([1.0, 0.0]))
    enc = direction * np.sqrt(np.clip(n[..., 2:3] * 0.5 + 0.5, 0.0, None))
    return enc * 0.5 + 0.5


def decode_normal(stored):
    e = np.asarray(stored, dtype=np.float64) * 2.0 - 1.0
    length2 = np.sum(e * e, axis=-1, keepdims=True)
    z = 2.0 * length2 - 1.0
    xy = e / np.maximum(np.sqrt(length2), 1e-8) * np.sqrt(np.clip(1.0 - z * z, 0.0, None))
    return np.concatenate([xy, z], axis=-1)


def encode_gloss(gloss, model: str = "blinn-phong"):
    """The G-buffer's A for the lobe parameter: ``log2(gloss) / 11`` (blinn-phong) or the roughness clamped to [0, 1] (preview)."""
    if model == "preview":
        return np.clip(np.asarray(gloss, dtype=np.float64), 0.0, 1.0)
    return np.log2(np.clip(np.asarray(gloss, dtype=np.float64), 1.0, 2.0**GLOSS_LOG2_MAX)) / GLOSS_LOG2_MAX


def decode_gloss(stored, model: str = "blinn-phong"):
    if model == "preview":
        return np.asarray(stored, dtype=np.float64)
    return 2.0 ** (np.asarray(stored, dtype=np.float64) * GLOSS_LOG2_MAX)


def preview_lobe(n, l, v, roughness):
    """``(N.L, D G / (4 N.L N.E + 0.001) N.L)``: what one light of unit colour writes to RGB and A under
    ``surface.model = preview`` (lightbuffer.glsl), unit vectors in the last axis."""
    from passkit import preview

    n, l, v = (np.asarray(x, np.float64) for x in (n, l, v))
    h = l + v
    h = h / np.maximum(np.linalg.norm(h, axis=-1, keepdims=True), 1e-6)
    ndl = np.maximum(np.sum(n * l, -1), 0.0)
    nde = np.maximum(np.sum(n * v, -1), 0.0)
    ndh = np.maximum(np.sum(n * h, -1), 0.0)
    spec = preview.specular_lobe(np.ones(3), np.ones(3), roughness, np.zeros_like(ndl), ndl, nde, ndh)[..., 0]
    return ndl, spec * ndl


def accumulate(ndl, spec, att, color, diffuse=1.0, specular=1.0):
    """One light's light-buffer contribution: (N.L att c diffuse, spec att luminance(c) specular) as RGBA.

    ``diffuse`` / ``specular``: the light's UsdLux multipliers (``light_terms`` in lightbuffer.glsl).
    """
    color = np.asarray(color, dtype=np.float64)
    rgb = (np.asarray(ndl) * np.asarray(att) * diffuse)[..., None] * color
    a = np.asarray(spec) * np.asarray(att) * float(color @ LUMINANCE) * specular
    return np.concatenate([rgb, a[..., None]], axis=-1)


def specular_chroma(lights) -> np.ndarray:
    """``u_spec_chroma``: the unit-luminance colour of the lights that light specular but not diffuse.

    Luminance-weighted over those lights (their summed colour over its luminance); white when there are none.
    """
    total = np.zeros(3)
    for light in lights:
        if light.kind in ("distant", "point") and light.diffuse <= 0.0 and light.specular > 0.0:
            total += np.asarray(light.color, np.float64) * light.specular
    lum = float(total @ LUMINANCE)
    return total / lum if lum > 0 else np.ones(3)


def resolve(light, albedo, specular, emissive=0.0, ambient=0.0, eps=1e-4, spec_chroma=(1.0, 1.0, 1.0)):
    """The material pass: ``albedo * diffuse + specular * A * chroma(diffuse) + emissive + albedo * ambient``.

    ``chroma(diffuse) = diffuse / max(lum, eps) + spec_chroma * saturate(1 - lum / eps)`` with
    ``lum = luminance(diffuse)``: the single-channel specular takes the colour of the diffuse
    light at the pixel, exact for one light of any colour (and for several lights of one colour)
    wherever ``lum >= eps``; where there is no diffuse light (specular-only lights) it takes
    ``spec_chroma`` (:func:`specular_chroma`).
    ``ambient`` is the SH ambient at the pixel (``passkit.sh.eval_packed``) or a constant.
    """
    light = np.asarray(light, dtype=np.float64)
    diffuse, spec = light[..., :3], light[..., 3:4]
    lum = (diffuse @ LUMINANCE)[..., None]
    chroma = diffuse / np.maximum(lum, eps) + np.asarray(spec_chroma, np.float64) * np.clip(1.0 - lum / eps, 0.0, 1.0)
    albedo = np.asarray(albedo, dtype=np.float64)
    return albedo * diffuse + np.asarray(specular) * spec * chroma + emissive + albedo * ambient


def copy_depth(d):
    """numpy twin of ``depth_copy.frag.glsl``: window depths (...) in [0, 1] -> the rgba8 copy (..., 4) as floats.

    RGB: ``pack_unit3(d)`` (24 bits), A: 1 where geometry was drawn (``d < 1``); the background is all 0.
    """
    from passkit.packing import pack_unit3

    d = np.asarray(d, np.float64)
    covered = d < 1.0
    rgb = np.where(covered[..., None], pack_unit3(np.where(covered, d, 0.0)), 0.0)
    return np.concatenate([rgb, covered[..., None].astype(np.float64)], axis=-1)
