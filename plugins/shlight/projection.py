"""SH projection of environments and the dominant light (derivations: ``docs/sh.md``).

Conventions are those of :mod:`passkit.sh`: index ``i = l*l + l + m``,
arrays ``(9, 3)``, real SH with the Condon-Shortley phase (Sloan, Google's
spherical-harmonics library).

Lat-long images follow UsdLux's DomeLight rule, the OpenEXR latitude-longitude
map: in the dome's frame +Y is up (top row, latitude +pi/2), the image centre
(longitude 0) looks down +Z, longitude +pi/2 is +X, and longitude runs from
+pi at the left edge to -pi at the right edge. Texel ``(row i, column j)`` of
an ``H x W`` image (row 0 at the top, as files store it) covers polar angle
``theta`` in ``[pi i / H, pi (i + 1) / H]`` and longitude
``[pi - 2 pi j / W, pi - 2 pi (j + 1) / W]``; its exact solid angle is
``(2 pi / W) (cos theta_i - cos theta_(i+1))``, and its radiance is taken at
the centre direction.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from passkit.sh import sh_basis

#: c, the factor that makes a projected unit directional light the colour a white Lambertian
#: surface facing it shows: 1 / sum_l (A_l / pi) (2 l + 1) / (4 pi) = 16 pi / 17
NORMALISATION = 16.0 * math.pi / 17.0
#: the luminance weights of "Extracting dominant light from Spherical Harmonics" (and of Sloan), to combine the per-channel directions
LUMINANCE_WEIGHTS = np.array([0.3, 0.59, 0.11])


class DominantLight(NamedTuple):
    """The extracted light: ``direction`` (unit, toward the light), ``color`` (3,), ``valid``."""

    direction: np.ndarray
    color: np.ndarray
    valid: bool


def latlong_directions(height: int, width: int) -> tuple[np.ndarray, np.ndarray]:
    """Centre directions ``(H, W, 3)`` of a lat-long image's texels (dome frame) and each row's texel solid angle ``(H,)``."""
    edges = np.linspace(0.0, math.pi, height + 1)
    theta = (np.arange(height) + 0.5) * math.pi / height
    phi = math.pi - (np.arange(width) + 0.5) * 2.0 * math.pi / width
    st, ct = np.sin(theta)[:, None], np.cos(theta)[:, None]
    d = np.stack(
        [st * np.sin(phi)[None, :], np.broadcast_to(ct, (height, width)), st * np.cos(phi)[None, :]],
        axis=-1,
    )
    solid = (2.0 * math.pi / width) * (np.cos(edges[:-1]) - np.cos(edges[1:]))
    return d, solid


def project_latlong(pixels, rotation=None) -> np.ndarray:
    """(9, 3) radiance coefficients of a lat-long image ``(H, W)``, ``(H, W, 1)`` or ``(H, W, C >= 3)``.

    Rows top first (file order). ``rotation`` (3x3) maps the dome frame to the
    frame the coefficients are wanted in (passkit world space); default identity.
    """
    px = np.asarray(pixels, np.float64)
    if px.ndim == 2:
        px = px[:, :, None]
    if px.shape[2] < 3:
        px = np.repeat(px[:, :, :1], 3, axis=2)
    px = px[:, :, :3]
    h, w = px.shape[:2]
    dirs, solid = latlong_directions(h, w)
    if rotation is not None:
        dirs = dirs @ np.asarray(rotation, np.float64).T
    out = np.zeros((9, 3))
    # row by row keeps the temporary (W, 9) small for large maps
    for i in range(h):
        out += sh_basis(dirs[i]).T @ (px[i] * solid[i])
    return out


def project_constant(color) -> np.ndarray:
    """(9, 3) coefficients of a constant radiance ``color``: only ``L_00 = color * sqrt(4 pi)``."""
    out = np.zeros((9, 3))
    out[0] = np.asarray(color, np.float64)[:3] * math.sqrt(4.0 * math.pi)
    return out


def project_directional(direction, color=(1.0, 1.0, 1.0)) -> np.ndarray:
    """(9, 3) coefficients of a directional light of ``color`` from unit ``direction``, normalised by :data:`NORMALISATION`.

    ``c * y_i(d) * color``: the light shows ``color`` on a white Lambertian
    surface facing it, when shaded with the clamped-cosine convolution up to band 2.
    """
    d = np.asarray(direction, np.float64)
    d = d / np.linalg.norm(d)
    return NORMALISATION * sh_basis(d)[:, None] * np.asarray(color, np.float64)[None, :3]


def rotate(coeffs, rotation) -> np.ndarray:
    """Coefficients of the environment rotated by ``rotation`` (3x3): ``L'(w) = L(R^T w)``.

    Exact for bands 0 to 2 (a rotation does not mix bands): the rotated function
    is sampled at 64 directions and refitted by least squares.
    """
    c = np.asarray(coeffs, np.float64).reshape(9, -1)
    r = np.asarray(rotation, np.float64)
    k = np.arange(64) + 0.5
    z = 1.0 - 2.0 * k / 64.0
    a = math.pi * (3.0 - math.sqrt(5.0)) * k
    w = np.stack([np.sqrt(1.0 - z * z) * np.cos(a), np.sqrt(1.0 - z * z) * np.sin(a), z], axis=-1)
    values = sh_basis(w @ r) @ c  # L(R^T w): row vectors w @ R = (R^T w)^T
    fit, *_ = np.linalg.lstsq(sh_basis(w), values, rcond=None)
    return fit


def band1_direction(coeffs) -> np.ndarray:
    """Per channel, the (unnormalised) direction the l = 1 band is largest along: ``(-L_3, -L_1, L_2)``, shape (3, C)."""
    c = np.asarray(coeffs, np.float64).reshape(9, -1)
    return np.stack([-c[3], -c[1], c[2]])


def dominant_light(coeffs, weights=LUMINANCE_WEIGHTS) -> DominantLight:
    """The dominant directional light of radiance coefficients ``(9, 3)``.

    Direction: per channel the l = 1 direction, normalised; combined with the
    luminance ``weights`` (0.3, 0.59, 0.11) and normalised. A channel with no
    l = 1 energy is skipped. Colour: the least-squares fit ``s = (L . y) / (y . y)``
    per channel, ``y`` the projected unit light times ``c`` (:data:`NORMALISATION`);
    that is ``s = 17/36 * sum_i L_i y_i(d)``. Negative channels are clamped to 0.
    With no l = 1 energy at all, ``valid`` is False and direction and colour are zero.
    """
    c = np.asarray(coeffs, np.float64).reshape(9, 3)
    none = DominantLight(np.zeros(3), np.zeros(3), False)
    scale = float(np.max(np.abs(c))) if c.size else 0.0
    if not np.isfinite(scale) or scale == 0.0:
        return none
    per = band1_direction(c)  # (3 xyz, 3 channels)
    lengths = np.linalg.norm(per, axis=0)
    use = lengths > 1e-9 * scale
    if not use.any():
        return none
    combined = (per[:, use] / lengths[use]) @ np.asarray(weights, np.float64)[use]
    n = float(np.linalg.norm(combined))
    if n <= 1e-12:
        return none
    d = combined / n
    y = project_directional(d)[:, 0]  # c * y_i(d)
    color = (y @ c) / float(y @ y)
    return DominantLight(d, np.maximum(color, 0.0), True)
