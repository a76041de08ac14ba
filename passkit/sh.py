"""Real spherical harmonics, bands 0 to 2, and the SH ambient of the shaders (numpy twin of ``shaders/sh.glsl``).

Conventions (fixed; derivations in ``docs/sh.md``):

* Coefficient index ``i = l*l + l + m`` (``l`` = 0..2, ``m`` = -l..l); coefficient
  arrays have shape ``(9, 3)`` (coefficient, RGB).
* Real SH *with* the Condon-Shortley phase, the convention of Sloan's "Stupid SH
  Tricks" and of Google's spherical-harmonics library::

      y0 = 1/(2 sqrt(pi))                    y4 =  sqrt(15/pi)/2 * x*y
      y1 = -sqrt(3/(4 pi)) * y               y5 = -sqrt(15/pi)/2 * y*z
      y2 =  sqrt(3/(4 pi)) * z               y6 =  sqrt(5/pi)/4 * (3 z^2 - 1)
      y3 = -sqrt(3/(4 pi)) * x               y7 = -sqrt(15/pi)/2 * x*z
                                             y8 =  sqrt(15/pi)/4 * (x^2 - y^2)

  i.e. ``y_lm = sqrt(2) Re(Y_l^m)`` for m > 0 and ``sqrt(2) Im(Y_l^|m|)`` for m < 0 of
  the complex harmonics that include the Condon-Shortley phase (scipy's). The
  formulas are applied to the components of the direction as given: passkit
  stores coefficients in passkit world space (right-handed, +Y up), so the
  ``m`` indexing has world +Z as its pole. Irradiance is rotation invariant, so
  this is only a naming convention.
* Radiance convention: a light's colour is the colour a white Lambertian surface
  facing it shows (no 1/pi). The ambient a surface of albedo ``a`` shows is
  therefore ``a * E(n) / pi`` where ``E`` is the irradiance; in SH,
  ``E(n) / pi = sum_lm (A_l / pi) L_lm y_lm(n)`` with Ramamoorthi and Hanrahan's
  clamped-cosine factors ``A_0 = pi, A_1 = 2 pi / 3, A_2 = pi / 4``, so the
  factors used are ``A_l / pi = 1, 2/3, 1/4`` (:data:`COSINE_LOBE`). A constant
  environment of radiance ``c`` shows ``a * c``: the DomeLight-constant ambient.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "BAND", "COSINE_LOBE", "K", "convolve_cosine", "eval_packed", "irradiance", "pack_irradiance", "scene_sh_uniform",
    "sh_basis"
]

#: y_lm = K[i] * polynomial_i(x, y, z), Condon-Shortley phase included in the sign
K = np.array(
    [
        0.5 / math.sqrt(math.pi),
        -math.sqrt(3.0 / (4.0 * math.pi)),
        math.sqrt(3.0 / (4.0 * math.pi)),
        -math.sqrt(3.0 / (4.0 * math.pi)),
        0.5 * math.sqrt(15.0 / math.pi),
        -0.5 * math.sqrt(15.0 / math.pi),
        0.25 * math.sqrt(5.0 / math.pi),
        -0.5 * math.sqrt(15.0 / math.pi),
        0.25 * math.sqrt(15.0 / math.pi),
    ]
)
#: band of each coefficient
BAND = np.array([0, 1, 1, 1, 2, 2, 2, 2, 2])
#: clamped-cosine convolution over pi, per band (A_l / pi with A = pi, 2 pi / 3, pi / 4)
COSINE_LOBE = np.array([1.0, 2.0 / 3.0, 0.25])


def sh_basis(directions) -> np.ndarray:
    """The 9 real SH basis functions at unit ``directions`` ``(..., 3)``: an array ``(..., 9)`` (float64)."""
    d = np.asarray(directions, dtype=np.float64)
    x, y, z = d[..., 0], d[..., 1], d[..., 2]
    poly = np.stack(
        [np.ones_like(x), y, z, x, x * y, y * z, 3.0 * z * z - 1.0, x * z, x * x - y * y],
        axis=-1,
    )
    return poly * K


def convolve_cosine(coeffs) -> np.ndarray:
    """Radiance coefficients ``(9, C)`` -> ``E / pi`` coefficients: each band times ``COSINE_LOBE``."""
    c = np.asarray(coeffs, dtype=np.float64)
    return c * COSINE_LOBE[BAND].reshape((9,) + (1,) * (c.ndim - 1))


def irradiance(coeffs, normals) -> np.ndarray:
    """``max(E(n) / pi, 0)`` for radiance coefficients ``(9, 3)`` at unit ``normals`` ``(..., 3)``: the shaders' ambient factor."""
    e = convolve_cosine(coeffs)
    return np.maximum(sh_basis(normals) @ e, 0.0)


def pack_irradiance(coeffs=None, ambient=None) -> np.ndarray:
    """The ``u_sh`` uniform of ``sh.glsl``: ``(7, 4)`` float32.

    From radiance coefficients ``coeffs`` (9, 3), convolved with the clamped
    cosine; without them, the constant ``ambient`` (3,) (it lands in the
    constant term unchanged, so the DomeLight-constant ambient is exact).
    Layout (Sloan, "Stupid SH Tricks", appendix: 7 vec4 per environment), per
    channel ``c`` of R, G, B:

    * ``u_sh[c]``     = A_c, dotted with ``(x, y, z, 1)``;
    * ``u_sh[3 + c]`` = B_c, dotted with ``(x y, y z, z z, z x)``;
    * ``u_sh[6].rgb`` = C, times ``x x - y y``.
    """
    out = np.zeros((7, 4), np.float64)
    if coeffs is None:
        if ambient is not None:
            out[0:3, 3] = np.asarray(ambient, np.float64)[:3]
        return out.astype(np.float32)
    e = convolve_cosine(np.asarray(coeffs, np.float64).reshape(9, 3)) * K[:, None]  # (9, 3): K_i E_i
    for c in range(3):
        out[c] = [e[3, c], e[1, c], e[2, c], e[0, c] - e[6, c]]
        out[3 + c] = [e[4, c], e[5, c], 3.0 * e[6, c], e[7, c]]
    out[6, :3] = e[8]
    return out.astype(np.float32)


def eval_packed(packed, normals) -> np.ndarray:
    """numpy twin of ``sh_irradiance(n)`` in ``sh.glsl``, on a :func:`pack_irradiance` array."""
    p = np.asarray(packed, np.float64)
    n = np.asarray(normals, np.float64)
    n1 = np.concatenate([n, np.ones(n.shape[:-1] + (1,))], axis=-1)
    b = n[..., [0, 1, 2, 2]] * n[..., [1, 2, 2, 0]]
    r = np.stack([n1 @ p[c] + b @ p[3 + c] for c in range(3)], axis=-1)
    r = r + p[6, :3] * (n[..., 0] ** 2 - n[..., 1] ** 2)[..., None]
    return np.maximum(r, 0.0)


def scene_sh_uniform(scene) -> np.ndarray:
    """``u_sh`` for a :class:`~passkit.model.Scene`: its SH ambient when set, else its constant ambient."""
    sh = getattr(scene, "sh", None)
    if sh is not None:
        return pack_irradiance(sh)
    return pack_irradiance(None, scene.ambient)
