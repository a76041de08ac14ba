"""Small stages and image checks shared by the pipeline tests (forward, lpp).

``y_up_stage`` writes a 6x6 m plane (y = 0, UsdPreviewSurface) seen by a camera at
(0, 3, 3) looking at the origin, with the lights you pass; ``plane_points`` is the
plane point under each pixel centre and ``expected_radiance`` its closed-form
radiance (numpy twins of the shaders).
"""

from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np

from passkit import lighting
from passkit.core.renderer import Session


def tiny_profile(tmp_path: Path, w: int = 96, h: int = 64, inherits: str = "desktop", extra: str = "") -> Path:
    path = tmp_path / f"tiny_{inherits}.toml"
    path.write_text(f'inherits = "{inherits}"\n{extra}\n[resolution]\nbackbuffer = [{w}, {h}]\ninternal = [{w}, {h}]\n')
    return path


PLANE_STAGE = """\
#usda 1.0
(
    upAxis = "{up}"
    metersPerUnit = {mpu}
)
def Mesh "Plane" (
    prepend apiSchemas = ["MaterialBindingAPI"]
)
{{
    uniform token subdivisionScheme = "none"
    int[] faceVertexCounts = [4]
    int[] faceVertexIndices = [0, 1, 2, 3]
    point3f[] points = {points}
    rel material:binding = </Looks/Matte>
}}
def Scope "Looks"
{{
    def Material "Matte"
    {{
        token outputs:surface.connect = </Looks/Matte/S.outputs:surface>
        def Shader "S"
        {{
            uniform token info:id = "UsdPreviewSurface"
            color3f inputs:diffuseColor = (0.6, 0.5, 0.4)
            int inputs:useSpecularWorkflow = 1
            color3f inputs:specularColor = {specular}
            float inputs:roughness = 0.5
            token outputs:surface
        }}
    }}
}}
{lights}
def Camera "Cam"
{{
    float focalLength = 30
    float horizontalAperture = 36
    float verticalAperture = 24
    float2 clippingRange = (0.1, 1000)
    matrix4d xformOp:transform = {camera}
    uniform token[] xformOpOrder = ["xformOp:transform"]
}}
"""


def sphere_light(name: str, pos, color=(1.0, 0.9, 0.8), intensity=2.0, rng=3.0, exponent=1.0) -> str:
    return textwrap.dedent(
        f"""\
        def SphereLight "{name}"
        {{
            bool treatAsPoint = 1
            float inputs:intensity = {intensity}
            color3f inputs:color = {tuple(color)}
            float passkit:range = {rng}
            float passkit:falloffExponent = {exponent}
            double3 xformOp:translate = {tuple(pos)}
            uniform token[] xformOpOrder = ["xformOp:translate"]
        }}
        """
    )


def y_up_stage(tmp_path: Path, lights: str, specular=(0.0, 0.0, 0.0)) -> Path:
    # camera at (0, 3, 3) looking at the origin (its -Z axis)
    from pxr import Gf

    look = Gf.Matrix4d().SetLookAt(Gf.Vec3d(0, 3, 3), Gf.Vec3d(0, 0, 0), Gf.Vec3d(0, 1, 0)).GetInverse()
    rows = "(" + ", ".join("(" + ", ".join(f"{look[r][c]:.17g}" for c in range(4)) + ")" for r in range(4)) + ")"
    text = PLANE_STAGE.format(
        up="Y", mpu=1, points="[(-3, 0, 3), (3, 0, 3), (3, 0, -3), (-3, 0, -3)]", specular=tuple(specular), lights=lights, camera=rows
    )
    path = tmp_path / "plane.usda"
    path.write_text(text)
    return path


def make_orthographic(stage_path: Path, camera: str = "/Cam", horizontal: float | None = None, vertical: float | None = None) -> None:
    """Turn ``camera`` of the stage file into an orthographic camera (apertures in tenths of a scene unit)."""
    from pxr import Usd, UsdGeom

    stage = Usd.Stage.Open(str(stage_path))
    cam = UsdGeom.Camera(stage.GetPrimAtPath(camera))
    cam.CreateProjectionAttr(UsdGeom.Tokens.orthographic)
    if horizontal is not None:
        cam.CreateHorizontalApertureAttr(horizontal)
    if vertical is not None:
        cam.CreateVerticalApertureAttr(vertical)
    stage.GetRootLayer().Save()


def plane_points(scene, size) -> tuple[np.ndarray, np.ndarray]:
    """World position on the plane y = 0 under each pixel centre (rows top first), and the mask of pixels on the plane."""
    w, h = size
    cam = scene.camera
    inv = np.linalg.inv(cam.projection(w / h) @ cam.view)
    xs = (np.arange(w) + 0.5) / w * 2 - 1
    ys = 1 - (np.arange(h) + 0.5) / h * 2  # image rows top first
    gx, gy = np.meshgrid(xs, ys)
    near = np.stack([gx, gy, -np.ones_like(gx), np.ones_like(gx)], -1) @ inv.T
    far = np.stack([gx, gy, np.ones_like(gx), np.ones_like(gx)], -1) @ inv.T
    near, far = near[..., :3] / near[..., 3:], far[..., :3] / far[..., 3:]
    d = far - near
    t = -near[..., 1] / d[..., 1]
    p = near + t[..., None] * d
    on_plane = (t > 0) & (np.abs(p[..., 0]) < 2.9) & (np.abs(p[..., 2]) < 2.9)
    return p, on_plane


def expected_radiance(session: Session, scene, size, albedo, specular, gloss, lights) -> tuple[np.ndarray, np.ndarray]:
    """Closed-form radiance of the plane y = 0 per pixel centre, and the mask of pixels on the plane."""
    p, on_plane = plane_points(scene, size)
    n = np.broadcast_to([0.0, 1.0, 0.0], p.shape)
    total = np.zeros_like(p)
    for pos, color, rng, exponent in lights:
        total += lighting.shade_point(p, n, scene.camera.eye, albedo, specular, gloss, pos, color, rng, exponent)
    return total, on_plane


def drawn_mask(stage: Path, profile: Path, camera: str, pipeline: str = "forward") -> np.ndarray:
    """(H, W) bool: the pixels where geometry was drawn (depth below the far plane), whatever their colour."""
    session = Session(str(stage), str(profile), pipeline, camera=camera)
    graph = session.compile(["depth"])
    session.prepare(graph)
    try:
        session.draw(graph, session.scene_at(session.default_time()))
        depth = np.asarray(session.read("depth"), np.float64)
    finally:
        session.close()
    depth = depth.reshape(depth.shape[0], depth.shape[1], -1)[..., 0]
    return depth < 1.0
