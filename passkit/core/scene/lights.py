"""UsdLux lights -> :class:`~passkit.model.Light` in passkit world space.

Rules (specified, with worked examples, in ``docs/attributes.md`` 2.5). Every light is
weighed as Storm (OpenUSD's HdStLight) turns it into the simple light it shades with,
unless it authors ``passkit:range`` or ``passkit:falloffExponent`` (a *passkit light*,
the windowed falloff of "Light Pre Pass Renderer on iPhone"):

* ``L`` = ``inputs:color * inputs:intensity * 2**inputs:exposure`` (exposure clamped to
  +-50 stops, as Storm does), times ``UsdLux.BlackbodyTemperatureAsRgb(inputs:colorTemperature)``
  when ``inputs:enableColorTemperature`` is on.
* Storm's area factor ``A`` (:func:`storm_area`), used unless ``inputs:normalize`` is on:
  rect ``width * height``, disk and sphere ``pi radius^2``, cylinder ``length * radius``
  (authored sizes, the prim's scale not included), distant the solid angle of
  ``inputs:angle``, ``2 pi (1 - cos(angle / 2))``; dome 1. Colour ``L * A``.
* DistantLight: colour ``L * A``; ``direction`` = the light's world +Z axis, normalised.
* SphereLight, RectLight, DiskLight, CylinderLight: a point light (kind ``"point"``) at
  the light's world origin. Storm's lights fall off with ``1 / d^2``, ``d`` in scene units:
  ``falloff = "inverse-square"`` and colour ``L * A * metersPerUnit^2`` (the intensity at
  1 m), cut at ``derived_range``. Rect and disk lights emit into the half space below them
  (a cone of ``inputs:shaping:cone:angle``, fallback 90 degrees), sphere and cylinder
  lights every way. A passkit light keeps passkit's own rule instead (:func:`emitter`:
  colour ``L`` times the area relative to the schema-default light's, a cosine or sine lobe,
  the linear falloff).
* ``passkit:`` properties (``PasskitLightAPI``) are read through the schema
  (:mod:`passkit.schema.values`): their fallbacks are the schema's.
* ``range`` = ``passkit:range`` (scene units, converted to metres with
  ``metersPerUnit``), else ``max(sqrt(256 * max(colour)), 1e-3)`` metres: where an
  inverse-square light of that colour falls to 1/256 of its brightest channel.
* DomeLight: constant ambient ``L`` (colour only; a ``texture:file`` warns once unless the
  scene has an SH environment, ``passkit:sh:ambient``, which replaces it in the shaders);
  ``texture`` the resolved map and ``frame`` the dome's lat-long frame (:mod:`passkit.dome`),
  for the ``shlight.dome`` background.
* ``passkit:falloffExponent`` (float, default 1).
* ``inputs:diffuse`` / ``inputs:specular`` (UsdLux multipliers, fallback 1,
  negative values clamped to 0) -> ``Light.diffuse`` / ``Light.specular``.
* Shadows: ``casts_shadow`` is true only where ``UsdLux.ShadowAPI`` is applied
  and ``inputs:shadow:enable`` (USD fallback true) is on.
* PortalLight, GeometryLight, plugin lights and other light types: one warning
  naming the prim, skipped.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pxr import Usd, UsdLux

from passkit.dome import dome_frame
from passkit.lighting import clamp_light_color, light_color
from passkit.model import Light, basis_from_direction
from passkit.schema import properties, values
from passkit.stage import stage_up_axis

RANGE_THRESHOLD = 256.0  # 1/256: one 8-bit step
MIN_RANGE = 1e-3
MAX_RANGE = 1e5  # metres: a light reaching farther is drawn as reaching this far
MAX_FALLOFF_EXPONENT = properties()["passkit:falloffExponent"].maximum  # 64: saturate(1 - d/range)^64 is already a hard edge


def derived_range(color: np.ndarray) -> float:
    """Metres at which ``max(color) / d**2`` falls to 1/256."""
    peak = float(np.max(color)) if len(color) else 0.0
    return max(math.sqrt(max(peak, 0.0) * RANGE_THRESHOLD), MIN_RANGE)


def casts_shadow(prim: Usd.Prim, time) -> bool:
    if not prim.HasAPI(UsdLux.ShadowAPI):
        return False
    value = UsdLux.ShadowAPI(prim).GetShadowEnableAttr().Get(time)
    return True if value is None else bool(value)


def light_multipliers(prim: Usd.Prim, time) -> dict[str, float]:
    """UsdLux ``inputs:diffuse`` and ``inputs:specular`` (fallback 1), clamped to >= 0."""
    api = UsdLux.LightAPI(prim)
    out = {}
    for key, attr in (("diffuse", api.GetDiffuseAttr()), ("specular", api.GetSpecularAttr())):
        v = attr.Get(time) if attr else None
        out[key] = max(float(v), 0.0) if v is not None else 1.0
    return out


def _get(attr, time, default: float) -> float:
    v = attr.Get(time) if attr else None
    return default if v is None else float(v)


# -- Storm's weights (HdStLight::_ApproximateAreaLight) -------------------------------------------


def storm_area(prim: Usd.Prim, time) -> float:
    """Storm's area factor of a light: what ``L`` is multiplied by when ``inputs:normalize`` is off.

    The largest facing profile in square scene units, from the authored sizes (the prim's
    transform not included): RectLight ``width * height``, DiskLight and SphereLight ``pi r^2``
    (``treatAsPoint`` does not change it), CylinderLight ``length * radius``; DistantLight the
    solid angle (steradians) of its ``inputs:angle`` cone, ``2 pi (1 - cos(angle / 2))``; any
    other light 1. Returns 1 with ``inputs:normalize`` on (Storm then draws ``L`` as it is).
    """
    if bool(UsdLux.LightAPI(prim).GetNormalizeAttr().Get(time)):
        return 1.0
    if prim.IsA(UsdLux.RectLight):
        light = UsdLux.RectLight(prim)
        return _get(light.GetWidthAttr(), time, 1.0) * _get(light.GetHeightAttr(), time, 1.0)
    if prim.IsA(UsdLux.DiskLight):
        r = _get(UsdLux.DiskLight(prim).GetRadiusAttr(), time, 0.5)
        return math.pi * r * r
    if prim.IsA(UsdLux.SphereLight):
        r = _get(UsdLux.SphereLight(prim).GetRadiusAttr(), time, 0.5)
        return math.pi * r * r
    if prim.IsA(UsdLux.CylinderLight):
        light = UsdLux.CylinderLight(prim)
        return _get(light.GetLengthAttr(), time, 1.0) * _get(light.GetRadiusAttr(), time, 0.5)
    if prim.IsA(UsdLux.DistantLight):
        angle = math.radians(_get(UsdLux.DistantLight(prim).GetAngleAttr(), time, 0.53))
        return 2.0 * math.pi * (1.0 - math.cos(angle / 2.0))
    return 1.0


def is_passkit_light(prim: Usd.Prim) -> bool:
    """Whether a light authors ``passkit:range`` or ``passkit:falloffExponent``: it keeps passkit's linear falloff and area rule."""
    for name in ("passkit:range", "passkit:falloffExponent"):
        attr = prim.GetAttribute(name)
        if attr and attr.HasAuthoredValue():
            return True
    return False


#: Storm's spot cutoff of rect and disk lights without an authored cone (degrees): the half space below them
STORM_AREA_CONE = 90.0


# -- passkit lights: area lights as point lights relative to the default size ----------------------


#: the largest projected area of each light at its UsdLux schema-default size (square scene
#: units): rect 1 x 1, disk radius 0.5, cylinder radius 0.5 x length 1, sphere radius 0.5
DEFAULT_PROJECTED_AREA = {"rect": 1.0, "disk": math.pi / 4, "cylinder": 1.0, "sphere": math.pi / 4}


@dataclass(frozen=True)
class Emitter:
    """A UsdLux area light's shape, for its point-light approximation (sizes in scene units).

    ``projected_area``: the largest area it shows from any direction; ``ratio``: that over
    its surface area (rect and disk 1, cylinder 1/pi, sphere 1/4: a constant of the shape);
    ``default_area``: ``projected_area`` at the schema-default size; ``lobe``: see
    :class:`~passkit.model.Light`.
    """

    projected_area: float
    ratio: float
    default_area: float
    lobe: str

    def color_scale(self, normalize: bool) -> float:
        """The emitter's radiant intensity relative to the schema-default light's (docs/attributes.md 2.5).

        ``A_proj / A_default``, or with ``inputs:normalize`` (luminance divided by the surface
        area) ``(A_proj / A_surface) / A_default``: power grows with the area, or stays put.
        """
        return (self.ratio if normalize else self.projected_area) / self.default_area


def emitter(prim: Usd.Prim, m3: np.ndarray, time) -> Emitter | None:
    """The :class:`Emitter` of a Rect/Disk/Cylinder/SphereLight; ``None`` for a point (``treatAsPoint`` or zero radius).

    ``m3``: the upper 3x3 of the light's stage-space world matrix (``metersPerUnit`` not folded
    in), so its columns are the lengths of the local unit axes in scene units. Rect and disk
    areas scale with ``|X x Y|`` (exact for any linear map); a cylinder's length with ``|X|`` and its
    radius with ``sqrt(|Y x Z|)``, a sphere's radius with ``cbrt(|det|)`` (exact for uniform scale).
    """
    x, y, z = m3[:, 0], m3[:, 1], m3[:, 2]
    if prim.IsA(UsdLux.RectLight):
        light = UsdLux.RectLight(prim)
        area = _get(light.GetWidthAttr(), time, 1.0) * _get(light.GetHeightAttr(), time, 1.0) * np.linalg.norm(np.cross(x, y))
        return Emitter(float(abs(area)), 1.0, DEFAULT_PROJECTED_AREA["rect"], "cosine")
    if prim.IsA(UsdLux.DiskLight):
        r = _get(UsdLux.DiskLight(prim).GetRadiusAttr(), time, 0.5)
        return Emitter(float(math.pi * r * r * np.linalg.norm(np.cross(x, y))), 1.0, DEFAULT_PROJECTED_AREA["disk"], "cosine")
    if prim.IsA(UsdLux.CylinderLight):
        light = UsdLux.CylinderLight(prim)
        length = abs(_get(light.GetLengthAttr(), time, 1.0)) * float(np.linalg.norm(x))
        r = abs(_get(light.GetRadiusAttr(), time, 0.5)) * math.sqrt(float(np.linalg.norm(np.cross(y, z))))
        return Emitter(2.0 * r * length, 1.0 / math.pi, DEFAULT_PROJECTED_AREA["cylinder"], "sine")
    light = UsdLux.SphereLight(prim)
    r = abs(_get(light.GetRadiusAttr(), time, 0.5)) * abs(float(np.linalg.det(m3))) ** (1.0 / 3.0)
    if bool(light.GetTreatAsPointAttr().Get(time)) or r == 0.0:
        return None
    return Emitter(math.pi * r * r, 0.25, DEFAULT_PROJECTED_AREA["sphere"], "none")


def light_frame(m3: np.ndarray) -> np.ndarray:
    """(3, 3) orthonormal columns: the light's -Z emission axis kept, X orthogonalised to it (scale and shear removed)."""
    z = m3[:, 2] if np.linalg.norm(m3[:, 2]) > 1e-12 else np.cross(m3[:, 0], m3[:, 1])
    if np.linalg.norm(z) < 1e-12:
        return np.eye(3)
    z = z / np.linalg.norm(z)
    x = m3[:, 0] - np.dot(m3[:, 0], z) * z
    if np.linalg.norm(x) < 1e-12:
        x = basis_from_direction(z)[0]
    x = x / np.linalg.norm(x)
    return np.stack([x, np.cross(z, x), z], axis=1)


def shaping(prim: Usd.Prim, time, warn_once) -> dict:
    """``UsdLux.ShapingAPI`` cone and focus as :class:`Light` fields (``docs/attributes.md`` 2.5).

    The cone applies where ``inputs:shaping:cone:angle`` is authored (its fallback, 90, would cut
    the back half of sphere and cylinder lights, which the schema's focus notes say emit both
    ways); angle clamped to [0, 180] degrees, softness to [0, 1]; focus < 0 is ignored. A
    non-black ``focusTint`` and IES profiles are not supported: one warning naming the prim.
    """
    api = UsdLux.ShapingAPI(prim)
    out: dict = {}
    angle = api.GetShapingConeAngleAttr()
    if angle and angle.HasAuthoredValue():
        out["cone_angle"] = math.radians(min(max(_get(angle, time, 90.0), 0.0), 180.0))
        out["cone_softness"] = min(max(_get(api.GetShapingConeSoftnessAttr(), time, 0.0), 0.0), 1.0)
    out["focus"] = max(_get(api.GetShapingFocusAttr(), time, 0.0), 0.0)
    path = str(prim.GetPath())
    tint = api.GetShapingFocusTintAttr()
    if out["focus"] > 0.0 and tint and tint.HasAuthoredValue() and any(float(c) != 0.0 for c in tint.Get(time)):
        warn_once(("focus-tint", path), "%s: shaping:focusTint is not supported; the focus fades to black", path)
    ies = api.GetShapingIesFileAttr()
    if ies and ies.HasAuthoredValue() and ies.Get(time) and ies.Get(time).path:
        warn_once(("ies", path), "%s: IES profile %s is not supported; ignored", path, ies.Get(time).path)
    return out


POINT_LIKE = (UsdLux.SphereLight, UsdLux.RectLight, UsdLux.DiskLight, UsdLux.CylinderLight)


def extract_light(prim: Usd.Prim, world: np.ndarray, meters_per_unit: float, time, warn_once) -> Light | None:
    """A :class:`Light` for a supported UsdLux prim (``world``: its passkit world matrix), else ``None``."""
    path = str(prim.GetPath())
    point_like = any(prim.IsA(t) for t in POINT_LIKE)
    finite = np.isfinite(np.asarray(world, np.float64)).all()
    m3 = np.asarray(world[:3, :3], np.float64) if finite else np.eye(3)
    lobe, falloff_kind, factor = "none", "linear", 1.0
    if prim.IsA(UsdLux.DistantLight):
        factor = storm_area(prim, time)
    elif point_like and is_passkit_light(prim):
        shape = emitter(prim, m3 / meters_per_unit, time)  # sizes in scene units
        if shape is not None:
            factor = shape.color_scale(bool(UsdLux.LightAPI(prim).GetNormalizeAttr().Get(time)))
            lobe = shape.lobe
    elif point_like:  # Storm: L * A / d^2 with d in scene units = (L * A * mpu^2) / d_metres^2
        factor = storm_area(prim, time) * meters_per_unit * meters_per_unit
        falloff_kind = "inverse-square"
    with np.errstate(over="ignore", invalid="ignore"):
        color, problem = clamp_light_color(light_color(prim, time) * factor)
    if color is None:
        warn_once(("light", path), "%s: %s; skipped", path, problem)
        return None
    if problem:
        warn_once(("light-range", path), "%s: %s (docs/attributes.md 2.7)", path, problem)
    if not finite:
        warn_once(("light", path), "%s: its transform is not finite; skipped", path)
        return None
    falloff = float(values.value(prim, "passkit:falloffExponent", time, warn_once))
    if not (math.isfinite(falloff) and 0.0 <= falloff <= MAX_FALLOFF_EXPONENT):
        kept = min(max(falloff, 0.0), MAX_FALLOFF_EXPONENT) if not math.isnan(falloff) else float(values.fallback("passkit:falloffExponent"))
        warn_once(("light-range", path, "falloff"), "%s: passkit:falloffExponent %g is read as %g (0 to %g; docs/attributes.md 2.7)", path, falloff, kept, MAX_FALLOFF_EXPONENT)
        falloff = kept
    shadow = casts_shadow(prim, time)
    terms = light_multipliers(prim, time)
    if prim.IsA(UsdLux.DistantLight):
        d = np.asarray(world[:3, 2], np.float64)
        n = np.linalg.norm(d)
        d = d / n if n > 0 else np.array([0.0, 0.0, 1.0])
        return Light(path, "distant", color, direction=d.astype(np.float32), falloff_exponent=falloff, casts_shadow=shadow, **terms)
    if point_like:
        shaped = shaping(prim, time, warn_once)
        if falloff_kind == "inverse-square":
            if (prim.IsA(UsdLux.RectLight) or prim.IsA(UsdLux.DiskLight)) and "cone_angle" not in shaped:
                shaped["cone_angle"] = math.radians(STORM_AREA_CONE)
                shaped["cone_softness"] = 0.0
        authored = values.value(prim, "passkit:range", time, warn_once)  # no fallback: derived below
        authored = None if authored is None else float(authored) * meters_per_unit
        if authored is not None and not (math.isfinite(authored) and MIN_RANGE <= authored <= MAX_RANGE):
            kept = min(max(authored, MIN_RANGE), MAX_RANGE) if not math.isnan(authored) else None
            warn_once(("light-range", path, "range"), "%s: passkit:range %g m is read as %s (%g to %g m; docs/attributes.md 2.7)",
                      path, authored, "the derived range" if kept is None else f"{kept:g} m", MIN_RANGE, MAX_RANGE)
            authored = kept
        rng = derived_range(color) if authored is None else authored
        pos = np.asarray(world[:3, 3], np.float32)
        return Light(
            path, "point", color, position=pos, range=rng, falloff_exponent=falloff, falloff=falloff_kind, casts_shadow=shadow,
            frame=light_frame(m3), lobe=lobe, **shaped, **terms,
        )
    if prim.IsA(UsdLux.DomeLight) or (hasattr(UsdLux, "DomeLight_1") and prim.IsA(UsdLux.DomeLight_1)):
        tex = prim.GetAttribute("inputs:texture:file")
        asset = tex.Get(time) if tex and tex.HasAuthoredValue() else None
        texture = None
        if asset and asset.path:
            texture = asset.resolvedPath or asset.path
            warn_once(
                ("dome-texture",),
                "%s: DomeLight texture %s: no SH environment (the shlight stage modifier did not run); passkit uses only the light's colour",
                path,
                asset.path,
            )
        frame = dome_frame(m3, prim, stage_up_axis(prim.GetStage()))
        return Light(path, "dome", color, falloff_exponent=falloff, casts_shadow=shadow, frame=frame, texture=texture, **terms)
    type_name = str(prim.GetTypeName()) or "LightAPI"
    if prim.IsA(UsdLux.PortalLight):
        warn_once(("light", path), "%s: PortalLight emits no light of its own (it guides a DomeLight's sampling); skipped", path)
    else:
        warn_once(("light", path), "%s: light type %s is not supported; skipped", path, type_name)
    return None
