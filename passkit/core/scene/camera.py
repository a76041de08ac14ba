"""Cameras: an authored ``UsdGeom.Camera`` or the default camera framing the scene bounds.

Default camera rule (also in ``docs/attributes.md``): a 50 mm lens on a
36 x 24 mm aperture, looking at the centre ``c`` of the world bounds from the
direction ``DEFAULT_DIRECTION = normalize(1, 1, 2)`` (front-right, above:
26.6 degrees azimuth right of +Z, 24.1 degrees elevation), at the distance
``d = r / sin(fov_v / 2)`` where ``r`` is the bounds' half diagonal (the
bounding sphere then fits the vertical field of view), up = +Y;
``near = (d - r) / 2``, ``far = 2 (d + r)``. Empty bounds frame the unit cube.
"""

from __future__ import annotations

import math

import numpy as np
from pxr import Gf, Sdf, Usd, UsdGeom

from passkit.errors import PasskitError

from passkit.model import Camera

DEFAULT_FOCAL_LENGTH = 50.0
DEFAULT_HORIZONTAL_APERTURE = 36.0
DEFAULT_VERTICAL_APERTURE = 24.0
DEFAULT_DIRECTION = np.array([1.0, 1.0, 2.0]) / math.sqrt(6.0)
#: scene units per aperture unit: apertures and their offsets are tenths of a scene unit
APERTURE_UNIT = Gf.Camera.APERTURE_UNIT


def look_at(eye: np.ndarray, target: np.ndarray, up=(0.0, 1.0, 0.0)) -> np.ndarray:
    """World -> view matrix (GL: camera looks down -Z)."""
    eye, target, up = (np.asarray(v, np.float64) for v in (eye, target, up))
    f = target - eye
    f /= np.linalg.norm(f)
    s = np.cross(f, up)
    if np.linalg.norm(s) < 1e-9:
        s = np.cross(f, (0.0, 0.0, -1.0))
    s /= np.linalg.norm(s)
    u = np.cross(s, f)
    view = np.eye(4)
    view[0, :3], view[1, :3], view[2, :3] = s, u, -f
    view[:3, 3] = -view[:3, :3] @ eye
    return view


def rigid(world: np.ndarray) -> np.ndarray:
    """``world`` with the scale removed from its axes (so view space stays in metres)."""
    m = np.array(world, np.float64)
    for k in range(3):
        n = np.linalg.norm(m[:3, k])
        if n > 0:
            m[:3, k] /= n
    return m


def default_camera(bounds: np.ndarray | None) -> Camera:
    """The camera of the default rule (module docstring) for world ``bounds`` ((min, max), or None)."""
    return framing_camera(bounds)


def orbit_direction(azimuth: float, elevation: float) -> np.ndarray:
    """Unit vector from the target to the eye: ``azimuth`` degrees from +Z towards +X about +Y, ``elevation``
    degrees above the XZ plane. ``DEFAULT_DIRECTION`` is azimuth ``atan2(1, 2)`` = 26.57, elevation ``asin(1 / sqrt 6)`` = 24.09."""
    a, e = math.radians(azimuth), math.radians(elevation)
    return np.array([math.cos(e) * math.sin(a), math.sin(e), math.cos(e) * math.cos(a)])


def framing_camera(
    bounds: np.ndarray | None, direction: np.ndarray = DEFAULT_DIRECTION, distance: float = 1.0, pan: tuple[float, float] = (0.0, 0.0)
) -> Camera:
    """A free camera about world ``bounds``: the default camera's lens, looking at the bounds' centre from ``direction``
    (unit vector, target to eye; up +Y) at ``distance`` times the framing distance ``d = r / sin(fov_v / 2)``, the
    target moved by ``pan`` (right, up) bounding radii in the view plane. ``near = max((d - r) / 2, r / 1000)``,
    ``far = 2 (d + r)`` for the camera's actual ``d``; the defaults give :func:`default_camera`.
    """
    if bounds is None or not np.all(np.isfinite(bounds)) or np.any(bounds[1] < bounds[0]):
        bounds = np.array([[-0.5, -0.5, -0.5], [0.5, 0.5, 0.5]])
    centre = (bounds[0] + bounds[1]) / 2
    r = float(np.linalg.norm(bounds[1] - bounds[0]) / 2)
    if r <= 1e-9:
        r = 1.0
    half_fov = math.atan(DEFAULT_VERTICAL_APERTURE / 2 / DEFAULT_FOCAL_LENGTH)
    d = r / math.sin(half_fov) * distance
    view = look_at(centre + direction * d, centre)
    if pan[0] or pan[1]:
        shift = (view[0, :3] * pan[0] + view[1, :3] * pan[1]) * r  # the view's right and up axes, in world space
        view = look_at(centre + shift + direction * d, centre + shift)
    return Camera(
        path=None,
        view=view,
        focal_length=DEFAULT_FOCAL_LENGTH,
        horizontal_aperture=DEFAULT_HORIZONTAL_APERTURE,
        vertical_aperture=DEFAULT_VERTICAL_APERTURE,
        near=max((d - r) / 2, r / 1000),
        far=2 * (d + r),
    )


def authored_camera(stage: Usd.Stage, path: str, stage_to_world: np.ndarray, meters_per_unit: float, time) -> Camera:
    """The ``UsdGeom.Camera`` at ``path`` in passkit world space (``PasskitError`` naming it when unusable).

    Read through ``Gf.Camera`` (``UsdGeom.Camera.GetCamera``): projection, apertures and
    offsets (tenths of a scene unit), focal length, clipping range (scene units, times
    ``metersPerUnit``), and ``ComputeLinearExposureScale`` (``exposure`` and the
    ``exposure:iso/time/fStop/responsivity`` attributes). Perspective cameras need a
    positive focal length; orthographic ones ignore it.
    """
    prim = _camera_prim(stage, path)
    cam = UsdGeom.Camera(prim)
    gf = cam.GetCamera(time)
    local_to_stage = np.array(UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(time), np.float64).T
    world = rigid(stage_to_world @ local_to_stage)
    where = f"camera {prim.GetPath()}"
    if not np.isfinite(world).all() or abs(np.linalg.det(world[:3, :3])) < 1e-9:
        raise PasskitError(f"{where}: its transform is singular or not finite (a zero scale?); no view can be made of it")
    clip = gf.clippingRange
    near = float(clip.min) * meters_per_unit
    far = float(clip.max) * meters_per_unit
    orthographic = gf.projection == Gf.Camera.Orthographic
    if not (near > 0 and far > near):
        raise PasskitError(f"{where}: clippingRange ({clip.min:g}, {clip.max:g}) must satisfy 0 < near < far")
    lens = (gf.focalLength, gf.horizontalAperture, gf.verticalAperture, gf.horizontalApertureOffset, gf.verticalApertureOffset)
    if not all(math.isfinite(v) for v in lens):
        raise PasskitError(f"{where}: focalLength, apertures and aperture offsets must be finite (got {', '.join(f'{v:g}' for v in lens)})")
    if not (gf.horizontalAperture > 1e-6 and gf.verticalAperture > 1e-6):
        raise PasskitError(f"{where}: horizontalAperture and verticalAperture must be positive (got {gf.horizontalAperture:g}, {gf.verticalAperture:g})")
    if not orthographic and not gf.focalLength > 1e-6:
        raise PasskitError(f"{where}: a perspective camera needs a positive focalLength (got {gf.focalLength:g})")
    exposure_scale = float(cam.ComputeLinearExposureScale(time))
    if not (math.isfinite(exposure_scale) and exposure_scale > 0):
        raise PasskitError(f"{where}: exposure attributes give a linear exposure scale of {exposure_scale:g}; it must be finite and positive (check exposure:fStop)")
    return Camera(
        path=str(prim.GetPath()),
        view=np.linalg.inv(world),
        focal_length=float(gf.focalLength),
        horizontal_aperture=float(gf.horizontalAperture),
        vertical_aperture=float(gf.verticalAperture),
        near=near,
        far=far,
        horizontal_aperture_offset=float(gf.horizontalApertureOffset),
        vertical_aperture_offset=float(gf.verticalApertureOffset),
        orthographic=orthographic,
        aperture_unit=APERTURE_UNIT * meters_per_unit,
        exposure_scale=exposure_scale,
    )


def _camera_prim(stage: Usd.Stage, path: str) -> Usd.Prim:
    """The Camera prim at ``path``; an explicit choice may be invisible or of any purpose, not inactive."""
    where = f"camera {path}"
    prim = stage.GetPrimAtPath(path) if path else None
    if not prim:
        parent = Sdf.Path(path).GetParentPath() if path and Sdf.Path.IsValidPathString(path) else None
        while parent and parent != Sdf.Path.absoluteRootPath and not stage.GetPrimAtPath(parent):
            parent = parent.GetParentPath()
        ancestor = stage.GetPrimAtPath(parent) if parent else None
        if ancestor and ancestor.GetPath() != Sdf.Path.absoluteRootPath and not ancestor.IsActive():
            raise PasskitError(f"{where}: it lies under the inactive prim {ancestor.GetPath()}")
        raise PasskitError(f"{where}: no such prim in {stage.GetRootLayer().identifier}")
    if not prim.IsA(UsdGeom.Camera):
        raise PasskitError(f"{where}: prim is a {prim.GetTypeName() or 'typeless prim'}, not a Camera")
    if not prim.IsActive():
        raise PasskitError(f"{where}: the prim is inactive (active = false)")
    return prim


def stage_cameras(stage: Usd.Stage, time) -> list[str]:
    """Paths of the cameras the stage shows: the candidates of the only-camera rule.

    Active, defined, non-abstract Camera prims (instance proxies included) whose computed
    visibility at ``time`` is ``inherited`` and whose computed purpose is ``default`` or
    ``render``: the same prims passkit's traversal would draw were they geometry.
    """
    found = []
    for prim in Usd.PrimRange.Stage(stage, Usd.TraverseInstanceProxies(Usd.PrimDefaultPredicate)):
        if not prim.IsA(UsdGeom.Camera):
            continue
        imageable = UsdGeom.Imageable(prim)
        if imageable.ComputeVisibility(time) == UsdGeom.Tokens.invisible:
            continue
        if imageable.ComputePurpose() in (UsdGeom.Tokens.guide, UsdGeom.Tokens.proxy):
            continue
        found.append(str(prim.GetPath()))
    return found
