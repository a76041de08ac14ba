"""Dominant light from spherical harmonics (``passkit_shlight``): the stage modifier ``shlight``.

After the blog post "Extracting dominant light from Spherical Harmonics": the
stage's environment (DomeLights: lat-long texture, authored
``passkit:sh:coefficients`` or constant colour) is projected into real SH
bands 0 to 2; a dominant DistantLight is extracted for specular, and the SH
is given to the material shaders as ambient diffuse irradiance. Everything
is written to the session layer (``docs/sh.md``):

* ``/passkit/Environment`` (Scope with ``PasskitSHAPI``): ``passkit:sh:ambient`` (float3[9]), the
  ambient radiance coefficients in passkit world space, read by extraction
  into ``Scene.sh``; ``passkit:sh:environment`` (float3[9]), the full
  environment, for reference; ``passkit:glossinessOverride`` (float).
* ``/passkit/DominantLight`` (DistantLight): the extracted direction and
  colour, ``inputs:specular = 1``, ``inputs:diffuse = 1`` only with
  ``shlight.light_diffuse`` (else 0).
* ``shlight.turntable``: a ``xformOp:transform:shlightTurntable`` op
  prepended to the model's prims (the default prim or the root prims with
  geometry that contain no DomeLight or camera).

Public math: :func:`project_latlong`, :func:`sh_basis`, :func:`dominant_light`
(and :func:`project_directional`, :func:`project_constant`, :func:`rotate`,
:data:`NORMALISATION` = 16 pi / 17).
"""

from __future__ import annotations

import logging
import os
from collections import OrderedDict

import numpy as np
from pxr import Gf, Sdf, Tf, Usd, UsdGeom, UsdLux, Vt

from passkit import PasskitError, Setting, StageModifier, hookimpl
from passkit import dome
from passkit.dome import nearest_rotation
from passkit.model import basis_from_direction
from passkit.lighting import clamp_light_color, light_color
from passkit.textures import load_texture
from passkit.sh import irradiance, sh_basis
from passkit.schema import values
from passkit.stage import stage_up_axis, stage_up_axis_matrix

from .background import DomeBackground, background_uv
from .projection import (
    LUMINANCE_WEIGHTS,
    NORMALISATION,
    DominantLight,
    dominant_light,
    latlong_directions,
    project_constant,
    project_directional,
    project_latlong,
    rotate,
)

__all__ = [
    "LUMINANCE_WEIGHTS",
    "NORMALISATION",
    "DominantLight",
    "DomeBackground",
    "SHLightModifier",
    "background_uv",
    "dominant_light",
    "environment_sh",
    "irradiance",
    "latlong_directions",
    "project_constant",
    "project_directional",
    "project_latlong",
    "rotate",
    "sh_basis",
]

log = logging.getLogger("passkit")

ROOT = "/passkit"
_ROOT_PATH = Sdf.Path(ROOT)
ENVIRONMENT = "/passkit/Environment"
LIGHT = "/passkit/DominantLight"
COEFFS_ATTR = "passkit:sh:coefficients"
SH_API = "PasskitSHAPI"  # the schema of the coefficients and of what /passkit/Environment holds
TURNTABLE_OP = "xformOp:transform:shlightTurntable"

_DOME_TYPES = tuple(t for t in (getattr(UsdLux, "DomeLight", None), getattr(UsdLux, "DomeLight_1", None)) if t is not None)


class ProjectionCache:
    """Decoded lat-long textures and their SH projections, least recently used first out.

    Keyed by resolved path and modification time (and, for projections, the dome's
    frame): a DomeLight's texture is decoded and projected once, re-projected only when
    the file or the dome's orientation changes. Owned by a :class:`SHLightModifier`
    (one per registry), bounded by ``entries``.
    """

    def __init__(self, entries: int = 16):
        self.entries = entries
        self._items: OrderedDict[tuple, np.ndarray] = OrderedDict()

    def get(self, key: tuple, make) -> np.ndarray | None:
        found = self._items.get(key)
        if found is None:
            found = make()
            if found is None:
                return None
            self._items[key] = found
            while len(self._items) > self.entries:
                self._items.popitem(last=False)
        else:
            self._items.move_to_end(key)
        return found

    def __len__(self) -> int:
        return len(self._items)


def _is_dome(prim: Usd.Prim) -> bool:
    return any(prim.IsA(t) for t in _DOME_TYPES)


def _gf_to_np(m) -> np.ndarray:
    return np.array(m, np.float64).T


def _up_rotation(stage: Usd.Stage) -> np.ndarray:
    """Stage space -> passkit world space, rotation only (metersPerUnit removed)."""
    return nearest_rotation(stage_up_axis_matrix(stage)[:3, :3])


def dome_frame(prim: Usd.Prim, time, xforms: UsdGeom.XformCache | None = None) -> np.ndarray:
    """3x3 rotation from the dome's lat-long frame to passkit world space (:func:`passkit.dome.dome_frame`, as the
    extracted DomeLight's frame)."""
    stage = prim.GetStage()
    xforms = xforms or UsdGeom.XformCache(time)
    local = _gf_to_np(xforms.GetLocalToWorldTransform(prim))[:3, :3]
    if not np.isfinite(local).all():
        raise PasskitError(f"{prim.GetPath()}: the DomeLight's transform is not finite; its environment has no orientation")
    return dome.dome_frame(stage_up_axis_matrix(stage)[:3, :3] @ local, prim, stage_up_axis(stage))


def _read_latlong(prim: Usd.Prim, time, cache: ProjectionCache) -> tuple[str, np.ndarray] | None:
    attr = prim.GetAttribute("inputs:texture:file")
    value = attr.Get(time) if attr and attr.HasValue() else None
    if not value or not value.path:
        return None
    fmt = prim.GetAttribute("inputs:texture:format")
    fmt = str(fmt.Get(time)) if fmt and fmt.Get(time) else "automatic"
    if fmt not in ("automatic", "latlong"):
        log.warning("%s: DomeLight texture format %s is not supported (latlong only); using the light's colour", prim.GetPath(), fmt)
        return None
    resolved = value.resolvedPath or value.path
    key = ("tex", resolved, os.path.getmtime(resolved) if os.path.isfile(resolved) else 0.0)

    def decode():
        tex = load_texture(resolved, "auto", display=value.path)
        return None if tex is None else np.ascontiguousarray(tex.pixels[::-1])  # top row first

    pixels = cache.get(key, decode)
    return None if pixels is None else (resolved, pixels)


def _authored_coefficients(prim: Usd.Prim, time) -> np.ndarray | None:
    authored = values.value(prim, COEFFS_ATTR, time)
    if authored is None:
        return None
    value = np.asarray(authored, np.float64)
    if value.shape != (9, 3):
        log.warning("%s: %s must hold 9 float3 values; ignored", prim.GetPath(), COEFFS_ATTR)
        return None
    return value


def _environment_prims(stage: Usd.Stage, time) -> list[Usd.Prim]:
    out = []
    for prim in stage.Traverse():
        if str(prim.GetPath()).startswith(ROOT + "/") or str(prim.GetPath()) == ROOT:
            continue
        if not (_is_dome(prim) or values.readable(prim, COEFFS_ATTR)):
            continue
        if prim.IsA(UsdGeom.Imageable):
            img = UsdGeom.Imageable(prim)
            if img.ComputeVisibility(time) == UsdGeom.Tokens.invisible:
                continue
            if img.ComputePurpose() in (UsdGeom.Tokens.proxy, UsdGeom.Tokens.guide):
                continue
        out.append(prim)
    return out


def environment_sh(stage: Usd.Stage, time=Usd.TimeCode.Default(), cache: ProjectionCache | None = None) -> np.ndarray | None:
    """(9, 3) radiance coefficients of the stage's environment in passkit world space, or ``None`` without one.

    Per DomeLight (and any prim with ``passkit:sh:coefficients``): the authored
    coefficients (in the dome's lat-long frame), else the lat-long texture,
    else the constant colour; scaled by ``color * intensity * 2**exposure``
    (lights only), rotated to world space; summed over the environments.
    ``cache`` keeps decoded textures and projections between calls (default: none kept).
    """
    cache = cache if cache is not None else ProjectionCache()
    if not isinstance(time, Usd.TimeCode):
        time = Usd.TimeCode(float(time))
    prims = _environment_prims(stage, time)
    if not prims:
        return None
    xforms = UsdGeom.XformCache(time)
    total = np.zeros((9, 3))
    for prim in prims:
        is_light = prim.HasAPI(UsdLux.LightAPI)
        scale = clamp_light_color(light_color(prim, time))[0] if is_light else np.ones(3)
        if scale is None:  # not finite: the scene extraction skips the light and says so
            continue
        scale = np.asarray(scale, np.float64)
        frame = dome_frame(prim, time, xforms)
        coeffs = _authored_coefficients(prim, time)
        if coeffs is not None:
            total += rotate(coeffs, frame) * scale
            continue
        tex = _read_latlong(prim, time, cache) if _is_dome(prim) else None
        if tex is not None:
            resolved, pixels = tex
            key = ("sh", resolved, os.path.getmtime(resolved) if os.path.isfile(resolved) else 0.0, frame.round(12).tobytes())
            total += cache.get(key, lambda: project_latlong(pixels, frame)) * scale
        elif is_light:
            total += project_constant(scale)
    return total


def _light_transform(direction_stage: np.ndarray) -> Gf.Matrix4d:
    """Row-vector matrix whose +Z row is ``direction_stage`` (a right-handed orthonormal frame)."""
    m = np.eye(4)
    m[:3, :3] = basis_from_direction(direction_stage)
    return Gf.Matrix4d(*m.ravel().tolist())


def _vec3_array(values: np.ndarray) -> Vt.Vec3fArray:
    return Vt.Vec3fArray([Gf.Vec3f(*map(float, v)) for v in np.asarray(values).reshape(-1, 3)])


def _contains(prim: Usd.Prim, predicate) -> bool:
    return any(predicate(p) for p in Usd.PrimRange(prim))


def turntable_targets(stage: Usd.Stage) -> list[Usd.Prim]:
    """The model: the default prim, or the root prims, descending into any that hold a DomeLight or a camera."""
    stays = lambda p: _is_dome(p) or p.IsA(UsdGeom.Camera) or str(p.GetPath()).startswith(ROOT)  # noqa: E731

    def pick(prim: Usd.Prim) -> list[Usd.Prim]:
        if prim.IsPseudoRoot() or _contains(prim, stays):
            return [q for child in prim.GetChildren() for q in pick(child)]
        if prim.IsA(UsdGeom.Xformable) and _contains(prim, lambda p: p.IsA(UsdGeom.Gprim)):
            return [prim]
        return []

    default = stage.GetDefaultPrim()
    return pick(default if default and default.IsValid() else stage.GetPseudoRoot())


def _turntable(stage: Usd.Stage, time, degrees_per_frame: float) -> None:
    """Turn the model ``degrees_per_frame`` per frame from the start time code (0: take the op out again)."""
    start = stage.GetStartTimeCode() if stage.HasAuthoredTimeCodeRange() else 0.0
    t = start if time.IsDefault() else float(time.GetValue())
    angle = degrees_per_frame * (t - start)
    up_stage = np.array([0.0, 0.0, 1.0]) if stage_up_axis(stage) == "Z" else np.array([0.0, 1.0, 0.0])
    xforms = UsdGeom.XformCache(time)
    bboxes = UsdGeom.BBoxCache(time, [UsdGeom.Tokens.default_, UsdGeom.Tokens.render], useExtentsHint=True)
    for prim in turntable_targets(stage):
        xf = UsdGeom.Xformable(prim)
        order = [str(op) for op in xf.GetXformOpOrderAttr().Get() or []]
        own = [op for op in order if op != TURNTABLE_OP]
        reset = own[:1] == ["!resetXformStack!"]
        if reset:
            own = own[1:]
        # the prim's own local transform, without the turntable op
        local = Gf.Matrix4d(1.0)
        for name in own:  # xformOpOrder [A, B, C] is A @ B @ C (column vectors): C * B * A in Gf rows
            op = UsdGeom.XformOp(prim.GetAttribute(name.replace("!invert!", "")), name.startswith("!invert!"))
            local = op.GetOpTransform(time) * local
        centre_local = bboxes.ComputeUntransformedBound(prim).ComputeAlignedRange().GetMidpoint()
        pivot = local.Transform(Gf.Vec3d(centre_local))
        parent = prim.GetParent()
        parent_world = Gf.Matrix4d(1.0) if reset or parent.IsPseudoRoot() else xforms.GetLocalToWorldTransform(parent)
        axis = parent_world.GetInverse().TransformDir(Gf.Vec3d(*up_stage))
        axis = axis.GetNormalized() if axis.GetLength() > 0 else Gf.Vec3d(*up_stage)
        m = (
            Gf.Matrix4d().SetTranslate(-pivot)
            * Gf.Matrix4d().SetRotate(Gf.Rotation(axis, angle))
            * Gf.Matrix4d().SetTranslate(pivot)
        )
        attr = prim.GetAttribute(TURNTABLE_OP) or prim.CreateAttribute(TURNTABLE_OP, Sdf.ValueTypeNames.Matrix4d, False)
        attr.Set(m)
        new_order = (["!resetXformStack!"] if reset else []) + ([TURNTABLE_OP] if degrees_per_frame != 0.0 else []) + own
        if new_order != order:
            xf.GetXformOpOrderAttr().Set(Vt.TokenArray(new_order))


class _Watch:
    """What the modifier knows about one stage between frames, kept up to date by its ``ObjectsChanged`` notices.

    ``stale`` goes up when an environment prim (a DomeLight, a prim with
    coefficients, or an ancestor of one) is edited or the stage's structure
    changes (passkit's own ``/passkit`` prims aside); ``varies`` when any of
    their attributes or transforms is animated. A frame with neither, the
    same settings and passkit's prims still in the session layer needs no work.
    """

    def __init__(self, stage: Usd.Stage):
        self.stage = stage
        self.stale = True
        self.done: tuple | None = None  # the settings the session layer holds the result of
        self.environments: list[Usd.Prim] = []
        self._environment_paths: list[Sdf.Path] = []
        self.varies = False
        self.turned = False  # a prim has the turntable op (from an earlier frame or file)
        self._listener = Tf.Notice.Register(Usd.Notice.ObjectsChanged, self._changed, stage)

    def _changed(self, notice, sender) -> None:
        resynced = list(notice.GetResyncedPaths())
        for path in [*resynced, *notice.GetChangedInfoOnlyPaths()]:
            prim_path = path.GetPrimPath()
            if prim_path.HasPrefix(_ROOT_PATH):
                continue
            structural = not path.IsPropertyPath() and path in resynced
            if not structural and not path.IsPropertyPath():
                continue  # prim metadata (an over spec created by an edit): no value changed
            if structural or any(p.HasPrefix(prim_path) for p in self._environment_paths):
                self.stale, self.done = True, None
                return

    def refresh(self) -> None:
        """Find the environment prims again (after an edit or a structural change)."""
        self.environments = [p for p in self.stage.Traverse() if (_is_dome(p) or values.readable(p, COEFFS_ATTR)) and not str(p.GetPath()).startswith(ROOT)]
        self._environment_paths = [p.GetPath() for p in self.environments]
        self.varies = any(_varies(p) for p in self.environments)
        self.turned = any(p.HasAttribute(TURNTABLE_OP) for p in self.stage.Traverse())
        self.stale = False

    def current(self, key: tuple) -> bool:
        """Whether the session layer already holds this frame's result for settings ``key``."""
        return not self.stale and not self.varies and self.done == key and bool(self.stage.GetSessionLayer().GetPrimAtPath(ENVIRONMENT))


def _varies(prim: Usd.Prim) -> bool:
    chain = prim
    while chain and not chain.IsPseudoRoot():
        if chain.IsA(UsdGeom.Xformable) and UsdGeom.Xformable(chain).TransformMightBeTimeVarying():
            return True
        chain = chain.GetParent()
    return any(a.ValueMightBeTimeVarying() for a in prim.GetAttributes())


class SHLightModifier(StageModifier):
    name = "shlight"
    description = "Dominant DistantLight and SH ambient from the DomeLight environment (docs/sh.md)."
    reads = ("environment",)
    writes = ("lights", "sh", "transforms")
    settings = (
        Setting("shlight.enable", True, "Run the shlight modifier on stages with a DomeLight or passkit:sh:coefficients.", kind=bool),
        Setting("shlight.mode", "both", "diffuse: SH ambient only; specular: the dominant light's specular only; both: SH ambient + dominant-light specular.", choices=("both", "diffuse", "specular")),
        Setting("shlight.glossiness", 0.0, "> 0: the Blinn-Phong exponent of every material (the demo slider of 'Extracting dominant light from Spherical Harmonics'); 0: the materials' own.", kind=float, minimum=0.0, maximum=2048.0),
        Setting("shlight.turntable", 0.0, "Degrees per frame the model turns about the up axis (0: still).", kind=float),
        Setting("shlight.subtract", False, "Remove the extracted light from the SH ambient (mode both) so it is not counted twice; meant with shlight.light_diffuse.", kind=bool),
        Setting("shlight.light_diffuse", False, "The dominant light also lights diffuse (inputs:diffuse = 1; mode both).", kind=bool),
    )

    def __init__(self):
        self._watches: dict[tuple, _Watch] = {}
        self.projections = ProjectionCache()

    def watch(self, stage: Usd.Stage) -> _Watch:
        key = (stage.GetRootLayer().identifier, stage.GetSessionLayer().identifier)
        found = self._watches.get(key)
        if found is None or found.stage != stage:
            if len(self._watches) >= 8:
                self._watches.pop(next(iter(self._watches)))
            found = self._watches[key] = _Watch(stage)
        if found.stale:
            found.refresh()
        return found

    def applies(self, stage: Usd.Stage, settings) -> bool:
        if not settings["shlight.enable"]:
            return False
        return bool(self.watch(stage).environments)

    def modify(self, stage: Usd.Stage, time, settings) -> None:
        """Author the frame's environment and dominant light (only when they changed) and the turntable."""
        watch = self.watch(stage)
        key = tuple(settings[s.key] for s in self.settings if s.key != "shlight.turntable")
        if not watch.current(key):
            self._environment(stage, time, settings)
            watch.done = key
        degrees = float(settings["shlight.turntable"])
        if degrees != 0.0 or watch.turned:
            _turntable(stage, time, degrees)
            watch.turned = degrees != 0.0

    def _environment(self, stage: Usd.Stage, time, settings) -> None:
        mode = settings["shlight.mode"]
        env = environment_sh(stage, time, self.projections)
        if env is None:
            env = np.zeros((9, 3))
        light = dominant_light(env)
        draw_light = light.valid and mode in ("both", "specular")
        ambient = env.copy()
        if mode == "specular":
            ambient[:] = 0.0
        elif mode == "both" and draw_light and settings["shlight.subtract"]:
            ambient = env - project_directional(light.direction, light.color)

        UsdGeom.Scope.Define(stage, ROOT)
        scope = UsdGeom.Scope.Define(stage, ENVIRONMENT).GetPrim()
        if not scope.HasAPI(SH_API):
            scope.ApplyAPI(SH_API)
        scope.CreateAttribute("passkit:sh:ambient", Sdf.ValueTypeNames.Float3Array, True).Set(_vec3_array(ambient))
        scope.CreateAttribute("passkit:sh:environment", Sdf.ValueTypeNames.Float3Array, True).Set(_vec3_array(env))
        gloss = float(settings["shlight.glossiness"])
        if gloss > 0 or scope.GetAttribute("passkit:glossinessOverride").HasAuthoredValue():
            scope.CreateAttribute("passkit:glossinessOverride", Sdf.ValueTypeNames.Float, True).Set(gloss)

        if draw_light:
            self._author_light(stage, light, diffuse=1.0 if (mode == "both" and settings["shlight.light_diffuse"]) else 0.0)
        elif stage.GetPrimAtPath(LIGHT):
            stage.RemovePrim(LIGHT)

    @staticmethod
    def _author_light(stage: Usd.Stage, light: DominantLight, diffuse: float) -> None:
        dl = UsdLux.DistantLight.Define(stage, LIGHT)
        d_stage = _up_rotation(stage).T @ light.direction
        xf = UsdGeom.Xformable(dl.GetPrim())
        op = dl.GetPrim().GetAttribute("xformOp:transform")
        if not op:
            xf.AddTransformOp().Set(_light_transform(d_stage))
        else:
            op.Set(_light_transform(d_stage))
        peak = float(np.max(light.color))
        color = light.color / peak if peak > 0 else np.ones(3)
        dl.CreateColorAttr().Set(Gf.Vec3f(*map(float, color)))
        dl.CreateIntensityAttr().Set(peak)
        dl.CreateExposureAttr().Set(0.0)
        dl.CreateNormalizeAttr().Set(True)  # the colour is the extracted one: no solid-angle factor (docs/attributes.md 2.5)
        dl.CreateDiffuseAttr().Set(float(diffuse))
        dl.CreateSpecularAttr().Set(1.0)


PASSKIT_API = "1.2"  # the passkit plugin API this plugin is written for (docs/plugins.md)


@hookimpl
def passkit_stage_modifiers():
    return [SHLightModifier()]


@hookimpl
def passkit_passes():
    return [DomeBackground]
