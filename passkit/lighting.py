"""numpy twins of ``shaders/lighting.glsl`` (same names, same conventions, float64).

Lambert diffuse + unnormalised Blinn-Phong specular; a light of colour ``c``
facing a white Lambertian surface shows ``c`` (no 1/pi, the convention of
"Extracting dominant light from Spherical Harmonics"). Vectors are unit, ``l`` points toward the light, ``v`` toward the eye.
"""

from __future__ import annotations

import numpy as np
from pxr import Usd, UsdLux

__all__ = [
    "FALLOFF_INVERSE_SQUARE", "INVERSE_SQUARE_MIN_D", "LOBES", "MAX_EXPOSURE", "MAX_LIGHT_VALUE", "NO_CONE", "blinn_phong",
    "clamp_light_color", "cone_smooth_start", "decode_entry", "emission_shape", "encode_entry", "falloff_inverse_quadratic",
    "falloff_inverse_square", "falloff_linear", "inverse_quadratic_radius", "light_color", "light_entries", "point_falloff",
    "quat_from_rotation", "quat_rotate_inverse", "shade_point", "shape_entry", "shape_row", "smoothstep_safe", "toward_eye"
]


def falloff_linear(d, light_range, exponent=1.0):
    """``saturate(1 - d / range) ** exponent``, and 0 from ``d >= range`` on for every exponent >= 0.

    Exponent 0 is no falloff inside the range: 1 for ``d < range``, 0 beyond (numpy's ``0 ** 0``
    would be 1, GLSL's ``pow(0, 0)`` is undefined; both are kept out of the power).
    """
    x = np.clip(1.0 - np.asarray(d, dtype=np.float64) / light_range, 0.0, 1.0)
    inside = x > 0.0
    return np.where(inside, np.where(inside, x, 1.0) ** exponent, 0.0)


def falloff_inverse_quadratic(d, k):
    """``1 / (1 + k d + k d^2)``."""
    d = np.asarray(d, dtype=np.float64)
    return 1.0 / (1.0 + k * d + k * d * d)


#: the exponent-slot value that marks a light with Storm's inverse-square falloff (GLSL
#: ``FALLOFF_INVERSE_SQUARE``): far above any linear exponent (at most 64)
FALLOFF_INVERSE_SQUARE = 1000.0
#: metres: the inverse-square falloff reads distances below this as this (GLSL ``INVERSE_SQUARE_MIN_D``)
INVERSE_SQUARE_MIN_D = 1e-3


def falloff_inverse_square(d, radius):
    """Storm's ``1 / d^2`` (``d`` in metres, clamped to >= :data:`INVERSE_SQUARE_MIN_D`) for ``d < radius``, else 0.

    The light's colour is then its intensity at 1 m (``docs/attributes.md`` 2.5); ``radius`` is where
    ``colour / d^2`` falls to 1/256 (:func:`passkit.core.scene.lights.derived_range`).
    """
    d = np.asarray(d, dtype=np.float64)
    r = np.maximum(d, INVERSE_SQUARE_MIN_D)
    return np.where(d < radius, 1.0 / (r * r), 0.0)


def point_falloff(d, radius, exponent_or_k, inverse_quadratic: bool = False):
    """A point light's falloff within ``radius`` (GLSL ``point_falloff``; :mod:`passkit.falloff`).

    Linear: :func:`falloff_linear` ``(d, radius, exponent)``; an exponent of
    :data:`FALLOFF_INVERSE_SQUARE` (read as any value above half of it): :func:`falloff_inverse_square`. Inverse-quadratic (every light):
    :func:`falloff_inverse_quadratic` ``(d, k)`` for ``d < radius``, else 0.
    """
    if inverse_quadratic:
        d = np.asarray(d, dtype=np.float64)
        return np.where(d < radius, falloff_inverse_quadratic(d, exponent_or_k), 0.0)
    if exponent_or_k > 0.5 * FALLOFF_INVERSE_SQUARE:  # as the shader reads it: above halfway (interpolated varyings)
        return falloff_inverse_square(d, radius)
    return falloff_linear(d, radius, exponent_or_k)


def inverse_quadratic_radius(k: float, threshold: float) -> float:
    """The distance where ``1 / (1 + k d + k d^2)`` falls to ``threshold`` (0 < threshold < 1).

    Solves ``k d^2 + k d + 1 - 1/threshold = 0`` for its positive root.
    """
    c = 1.0 - 1.0 / threshold
    return float((-k + np.sqrt(k * k - 4.0 * k * c)) / (2.0 * k))


def toward_eye(eye, position):
    """Unit vectors from ``position`` (..., 3) toward ``eye``, a homogeneous (4,) point.

    ``eye`` is ``(position, 1)`` for a perspective camera, ``(backward axis, 0)`` for an
    orthographic one (:attr:`passkit.model.Camera.eye`): ``normalize(eye.xyz - p * eye.w)``.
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


def shade_point(position, normal, eye, albedo, specular, gloss, light_pos, light_color, light_range, exponent=1.0, shape=None):
    """Radiance of surface points lit by one point light, as the forward pass computes it.

    ``exponent``: the linear falloff's, or :data:`FALLOFF_INVERSE_SQUARE` (:func:`point_falloff`).
    ``eye``: the camera's homogeneous eye (:attr:`passkit.model.Camera.eye`).
    ``shape``: ``(frame, shape_row)`` of a shaped light (:func:`shape_entry`'s inputs:
    the light's (3, 3) local axes in world space and its :func:`shape_row`), else ``None``.
    """
    position = np.asarray(position, dtype=np.float64)
    to_light = np.asarray(light_pos, dtype=np.float64) - position
    d = np.linalg.norm(to_light, axis=-1, keepdims=True)
    l = to_light / np.maximum(d, 1e-6)
    ndl, spec = blinn_phong(normal, l, toward_eye(eye, position), gloss)
    att = point_falloff(d[..., 0], light_range, exponent)
    if shape is not None:
        frame, row = shape
        att = att * emission_shape(-l @ np.asarray(frame, dtype=np.float64), row)  # world -> light frame
    color = np.asarray(light_color, dtype=np.float64)
    return (ndl * att)[..., None] * color * np.asarray(albedo) + (spec * att)[..., None] * color * np.asarray(specular)


# -- Shaped point lights: the emitter's lobe and UsdLux.ShapingAPI ----------------------------
#
# A shaped light's emission toward a surface point is scaled by ``emission_shape(e, row)``,
# ``e`` the unit direction from the light to the point in the light's own frame (primary axis
# -Z, a cylinder's axis X) and ``row`` = (lobe, focus, cone angle, smooth start), the fourth
# vec4 of a shaped light (:func:`shape_row`). Twin: ``emission_shape`` in lighting.glsl.

LOBES = {"none": 0.0, "cosine": 1.0, "sine": 2.0}
#: cone angle (radians) of a light without a cone: above pi, so no direction is cut
NO_CONE = 4.0


def smoothstep_safe(edge0, edge1, x):
    """Hermite ``t^2 (3 - 2t)``, ``t = saturate((x - edge0) / (edge1 - edge0))``; a step at ``edge0`` when the edges meet."""
    t = np.clip((np.asarray(x, dtype=np.float64) - edge0) / max(edge1 - edge0, 1e-6), 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def emission_shape(direction, row):
    """The angular factor of a shaped point light toward ``direction`` (unit, light frame, last axis).

    ``row`` = (lobe, focus, cone angle, smooth start), :func:`shape_row`. With ``c = -e.z``,
    the cosine of the angle theta to the primary axis (local -Z):

    * lobe: 0 none = 1; 1 cosine = ``max(c, 0)`` (one-sided Lambertian emitter, rect and disk);
      2 sine = ``sqrt(1 - e.x^2)``, the sine of the angle to the local X axis (cylinder);
    * cone (UsdLux ShapingAPI): 0 where ``theta > cone angle``, else
      ``1 - smoothstep(smooth start, cone angle, theta)``;
    * focus (UsdLux ShapingAPI, focusTint black): ``|c| ** focus`` (1 when focus is 0).
    """
    e = np.asarray(direction, dtype=np.float64)
    lobe, focus, cone, start = (float(x) for x in row)
    c = -e[..., 2]
    if lobe == LOBES["cosine"]:
        shape = np.maximum(c, 0.0)
    elif lobe == LOBES["sine"]:
        shape = np.sqrt(np.maximum(1.0 - e[..., 0] ** 2, 0.0))
    else:
        shape = np.ones_like(c)
    theta = np.arccos(np.clip(c, -1.0, 1.0))
    shape = shape * np.where(theta > cone, 0.0, 1.0 - smoothstep_safe(start, cone, theta))
    if focus > 0.0:
        shape = shape * np.abs(c) ** focus
    return shape


def cone_smooth_start(cone_angle: float, softness: float) -> float:
    """UsdLux ``theta_smoothStart = lerp(softness, theta_cutoff, 0)``, softness clamped to [0, 1]."""
    return (1.0 - min(max(float(softness), 0.0), 1.0)) * float(cone_angle)


def shape_row(light) -> np.ndarray:
    """(lobe, focus, cone angle, smooth start) of a :class:`~passkit.model.Light`, angles in radians."""
    cone = NO_CONE if light.cone_angle is None else float(light.cone_angle)
    start = NO_CONE if light.cone_angle is None else cone_smooth_start(cone, light.cone_softness)
    return np.array([LOBES[light.lobe], max(float(light.focus), 0.0), cone, start])


def quat_from_rotation(r) -> np.ndarray:
    """The unit quaternion (x, y, z, w) of a (3, 3) rotation matrix (column-vector convention).

    Shepperd's method: solved from the largest of the trace and the diagonal, so it stays exact at
    180-degree turns.
    """
    r = np.asarray(r, dtype=np.float64)
    t = np.trace(r)
    k = int(np.argmax([t, r[0, 0], r[1, 1], r[2, 2]]))
    if k == 0:
        s = 2.0 * np.sqrt(1.0 + t)
        q = [(r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s, s / 4.0]
    elif k == 1:
        s = 2.0 * np.sqrt(1.0 + r[0, 0] - r[1, 1] - r[2, 2])
        q = [s / 4.0, (r[0, 1] + r[1, 0]) / s, (r[0, 2] + r[2, 0]) / s, (r[2, 1] - r[1, 2]) / s]
    elif k == 2:
        s = 2.0 * np.sqrt(1.0 - r[0, 0] + r[1, 1] - r[2, 2])
        q = [(r[0, 1] + r[1, 0]) / s, s / 4.0, (r[1, 2] + r[2, 1]) / s, (r[0, 2] - r[2, 0]) / s]
    else:
        s = 2.0 * np.sqrt(1.0 - r[0, 0] - r[1, 1] + r[2, 2])
        q = [(r[0, 2] + r[2, 0]) / s, (r[1, 2] + r[2, 1]) / s, s / 4.0, (r[1, 0] - r[0, 1]) / s]
    q = np.array(q)
    return q / np.linalg.norm(q)


def quat_rotate_inverse(q, v):
    """``v`` (last axis) rotated by the inverse of unit quaternion ``q`` (x, y, z, w): world -> the rotated frame."""
    q = np.asarray(q, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    u = -q[:3]
    t = 2.0 * np.cross(u, v)
    return v + q[3] * t + np.cross(u, t)


def shape_entry(light, rotation=None) -> np.ndarray:
    """The two extra vec4 of a shaped light's entry: its frame as a quaternion (in the space ``rotation``
    maps world to, e.g. the view's 3x3; identity: world) and :func:`shape_row`."""
    frame = np.asarray(light.frame, dtype=np.float64)
    if rotation is not None:
        frame = np.asarray(rotation, dtype=np.float64) @ frame
    return np.concatenate([quat_from_rotation(frame), shape_row(light)])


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


#: the largest light colour component passkit draws (colour * intensity * 2^exposure, linear): far above
#: any physical light in these units (the sun at noon is about 1e5), far below half-float infinity
#: times the light counts a pixel sums (65504 / 1e4 would clip; a float32 scene target holds it)
MAX_LIGHT_VALUE = 1e6
#: exposure stops passkit reads at most (either sign): Storm's clamp (HdStLight), and 2^50 already takes any colour past MAX_LIGHT_VALUE
MAX_EXPOSURE = 50.0


def light_color(prim: Usd.Prim, time) -> np.ndarray:
    """``L``: UsdLux colour times intensity times 2^exposure (times the blackbody colour when enabled).

    Computed in float64 with the exponent clamped to +-:data:`MAX_EXPOSURE` stops (so a huge exposure gives a huge
    value, not an overflow); :func:`clamp_light_color` takes it to the drawable range.
    """
    api = UsdLux.LightAPI(prim)
    color = np.asarray(api.GetColorAttr().Get(time) or (1.0, 1.0, 1.0), np.float64)
    intensity = float(api.GetIntensityAttr().Get(time) if api.GetIntensityAttr().Get(time) is not None else 1.0)
    exposure = float(api.GetExposureAttr().Get(time) or 0.0)
    with np.errstate(over="ignore", invalid="ignore"):
        out = color * intensity * np.exp2(np.clip(exposure, -MAX_EXPOSURE, MAX_EXPOSURE))
    if bool(api.GetEnableColorTemperatureAttr().Get(time)) and hasattr(UsdLux, "BlackbodyTemperatureAsRgb"):
        kelvin = float(api.GetColorTemperatureAttr().Get(time) or 6500.0)
        out = out * np.asarray(UsdLux.BlackbodyTemperatureAsRgb(kelvin), np.float64)
    return out


def clamp_light_color(color: np.ndarray) -> tuple[np.ndarray | None, str]:
    """The drawable colour of a light (float32), and what was wrong with the authored one ("" when nothing).

    Not finite (NaN, or infinite intensity or exposure): None, the light is skipped. Negative
    components (UsdLux defines no negative light): 0. Above :data:`MAX_LIGHT_VALUE`: that value.
    """
    color = np.asarray(color, np.float64)
    if not np.isfinite(color).all():
        return None, "colour * intensity * 2^exposure is not finite"
    problems = []
    if (color < 0).any():
        problems.append("negative components are 0")
    if (color > MAX_LIGHT_VALUE).any():
        problems.append(f"components above {MAX_LIGHT_VALUE:g} are {MAX_LIGHT_VALUE:g}")
    return np.clip(color, 0.0, MAX_LIGHT_VALUE).astype(np.float32), "; ".join(problems)
