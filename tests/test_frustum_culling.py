"""View-frustum culling of draws (``scene.frustum_culling``): it skips draws, never a visible pixel.

A stage with meshes wholly outside the view (left, right, above, behind the camera, past
the far plane), meshes straddling the frustum's edges, a blended mesh half in view and a
PointInstancer with copies inside and outside, rendered with culling on and off under
both pipelines and under a profile with and one without instancing: the back buffers are
equal bit for bit, and culling drew fewer meshes.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, UsdLux, UsdShade

from passkit import BACKBUFFER
from passkit.core.scene.culling import box_corners, outside_frustum
from passkit.core.renderer import Session

from scenes import tiny_profile

W, H = 64, 48
# (x, y, z) centres of unit cubes: in view, straddling an edge, and wholly outside
IN_VIEW = [(0, 0.5, 0), (1.5, 0.5, -2)]
STRADDLING = [(4.2, 0.5, -2), (0, 3.2, -1)]  # cut by the right and the top planes
OUTSIDE = [(-14, 0.5, 0), (14, 0.5, -2), (0, 12, 0), (0, 0.5, 12), (0, 0.5, -200)]


def _cube(stage, path: str, centre, material=None) -> None:
    cube = UsdGeom.Cube.Define(stage, path)
    cube.CreateSizeAttr(1.0)
    cube.AddTranslateOp().Set(Gf.Vec3d(*centre))
    if material is not None:
        UsdShade.MaterialBindingAPI.Apply(cube.GetPrim()).Bind(material)


def _material(stage, path: str, color, opacity: float = 1.0) -> UsdShade.Material:
    mat = UsdShade.Material.Define(stage, path)
    shader = UsdShade.Shader.Define(stage, path + "/S")
    shader.CreateIdAttr("UsdPreviewSurface")
    shader.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).Set(Gf.Vec3f(*color))
    shader.CreateInput("opacity", Sdf.ValueTypeNames.Float).Set(opacity)
    mat.CreateSurfaceOutput().ConnectToSource(shader.ConnectableAPI(), "surface")
    return mat


def culling_stage(path: Path) -> Path:
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    ground = UsdGeom.Mesh.Define(stage, "/Ground")
    ground.CreatePointsAttr([(-30, 0, -30), (30, 0, -30), (30, 0, 30), (-30, 0, 30)])
    ground.CreateFaceVertexCountsAttr([4])
    ground.CreateFaceVertexIndicesAttr([0, 3, 2, 1])
    ground.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    red = _material(stage, "/Looks/Red", (0.8, 0.2, 0.1))
    glass = _material(stage, "/Looks/Glass", (0.2, 0.4, 0.9), opacity=0.5)
    for i, centre in enumerate(IN_VIEW + STRADDLING + OUTSIDE):
        _cube(stage, f"/Cubes/C{i}", centre, red if i % 2 else None)
    _cube(stage, "/Glass", (-2.6, 0.8, 0.5), glass)  # blended, in view
    _cube(stage, "/GlassOut", (-15, 0.8, 0.5), glass)  # blended, outside
    inst = UsdGeom.PointInstancer.Define(stage, "/Rocks")
    proto = UsdGeom.Sphere.Define(stage, "/Rocks/Protos/Ball")
    proto.CreateRadiusAttr(0.3)
    inst.CreatePrototypesRel().SetTargets([proto.GetPath()])
    spots = [(-1.5, 0.3, 1.0), (2.5, 0.3, 1.5), (-20, 0.3, 0), (20, 0.3, 0), (0, 0.3, 30)]
    inst.CreateProtoIndicesAttr([0] * len(spots))
    inst.CreatePositionsAttr([Gf.Vec3f(*p) for p in spots])
    sun = UsdLux.DistantLight.Define(stage, "/Sun")
    sun.CreateIntensityAttr(2.0)
    sun.AddRotateXYZOp().Set(Gf.Vec3f(-50, 30, 0))
    UsdLux.ShadowAPI.Apply(sun.GetPrim()).CreateShadowEnableAttr(True)
    lamp = UsdLux.SphereLight.Define(stage, "/Lamp")
    lamp.CreateIntensityAttr(20.0)
    lamp.CreateRadiusAttr(0.1)
    lamp.AddTranslateOp().Set(Gf.Vec3d(0.5, 1.5, 1.0))
    cam = UsdGeom.Camera.Define(stage, "/Cam")
    cam.CreateFocalLengthAttr(24)
    cam.CreateHorizontalApertureAttr(36)
    cam.CreateVerticalApertureAttr(27)
    cam.CreateClippingRangeAttr(Gf.Vec2f(0.1, 60))
    cam.AddTranslateOp().Set(Gf.Vec3d(0, 2.5, 7))
    cam.AddRotateXYZOp().Set(Gf.Vec3f(-12, 0, 0))
    stage.GetRootLayer().Save()
    return path


def frame(stage: Path, profile: Path, pipeline: str, culling: bool) -> tuple[np.ndarray, int, int]:
    """The back buffer, the meshes the frame holds and the ones frustum culling keeps."""
    session = Session(str(stage), str(profile), pipeline, camera="/Cam", overrides={"scene.frustum_culling": culling})
    graph = session.compile()
    session.prepare(graph)
    try:
        scene = session.scene_at(session.default_time())
        session.draw(graph, scene)
        pixels = np.array(session.read(BACKBUFFER))
        view_proj = scene.camera.projection(W / H) @ scene.camera.view
        geometry = session._geometry
        return pixels, len(geometry.meshes(scene)), len(geometry.visible(scene, view_proj))
    finally:
        session.close()


@pytest.mark.gl
@pytest.mark.parametrize("pipeline", ["lpp", "forward"])
@pytest.mark.parametrize("inherits", ["desktop", "iphone4s"])
def test_culling_on_and_off_draw_the_same_pixels(tmp_path, pipeline, inherits):
    stage = culling_stage(tmp_path / "culling.usda")
    profile = tiny_profile(tmp_path, W, H, inherits=inherits)
    on, meshes, kept = frame(stage, profile, pipeline, True)
    off, _, _ = frame(stage, profile, pipeline, False)
    assert kept < meshes  # something was culled: the comparison below is not vacuous
    assert on.shape == off.shape and np.array_equal(on, off)
    assert on.std() > 0  # the frame shows something


def test_outside_frustum_keeps_straddling_boxes_and_drops_outside_ones():
    # an identity view-projection: the clip cube is [-1, 1]^3
    boxes = np.array([
        [(-0.5, -0.5, -0.5), (0.5, 0.5, 0.5)],  # inside
        [(0.9, -0.1, -0.1), (1.5, 0.1, 0.1)],  # straddles x = 1
        [(1.1, -0.1, -0.1), (1.5, 0.1, 0.1)],  # beyond x = 1
        [(-0.1, -0.1, -3.0), (0.1, 0.1, -1.01)],  # beyond z = -1 (near)
        [(1.05, 1.05, -0.1), (3.0, 3.0, 0.1)],  # beyond x = 1 and y = 1 both
        [(-3.0, 0.8, -0.1), (-0.8, 3.0, 0.1)],  # across the corner x = -1, y = 1: kept
    ])
    assert outside_frustum(box_corners(boxes), np.eye(4)).tolist() == [False, False, True, True, True, False]
