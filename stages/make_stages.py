"""Generate the sample stages in this folder: ``python stages/make_stages.py``.

Every stage here is written by this script with the USD API, so it can be
regenerated and reviewed as text; nothing in ``stages/`` is a binary blob.

``lights_<N>.usda`` (N = 3, 30, 100, 300)
    A ground with 25 boxes and N SphereLights (``treatAsPoint``): the light-scaling benchmark.

``basic.usda``
    A ground plane, three boxes and a sphere with UsdPreviewSurface
    materials (one metallic-workflow, one specular-workflow), a DistantLight
    and four SphereLights with ``passkit:range``, a camera, and a
    UsdRender.Settings prim declaring profile ``iphone4s`` at 480x320.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from pxr import Gf, Sdf, Usd, UsdGeom, UsdLux, UsdPhysics, UsdRender, UsdShade

from passkit.schema import apply_api  # passkit's API schemas (docs/attributes.md 1.2); importing passkit registers them

HERE = Path(__file__).parent


def new_stage(path: Path, frames: tuple[int, int] | None = None) -> Usd.Stage:
    """A new Y-up, metre stage with default prim ``/World``; ``frames`` authors a time range at 24 fps."""
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    if frames:
        stage.SetStartTimeCode(frames[0])
        stage.SetEndTimeCode(frames[1])
        stage.SetTimeCodesPerSecond(24)
        stage.SetFramesPerSecond(24)
    stage.SetDefaultPrim(UsdGeom.Xform.Define(stage, "/World").GetPrim())
    return stage


def material(stage: Usd.Stage, path: str, diffuse, roughness: float, *, specular=None, metallic: float = 0.0) -> UsdShade.Material:
    mat = UsdShade.Material.Define(stage, path)
    shader = UsdShade.Shader.Define(stage, f"{path}/Surface")
    shader.CreateIdAttr("UsdPreviewSurface")
    shader.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).Set(Gf.Vec3f(*diffuse))
    shader.CreateInput("roughness", Sdf.ValueTypeNames.Float).Set(roughness)
    if specular is not None:
        shader.CreateInput("useSpecularWorkflow", Sdf.ValueTypeNames.Int).Set(1)
        shader.CreateInput("specularColor", Sdf.ValueTypeNames.Color3f).Set(Gf.Vec3f(*specular))
    else:
        shader.CreateInput("metallic", Sdf.ValueTypeNames.Float).Set(metallic)
    mat.CreateSurfaceOutput().ConnectToSource(shader.ConnectableAPI(), "surface")
    return mat


def box(stage: Usd.Stage, path: str, center, size, material) -> UsdGeom.Mesh:
    """An axis-aligned box as a polygon mesh with uniform (per-face) normals."""
    hx, hy, hz = (s / 2 for s in size)
    corners = [(-hx, -hy, -hz), (hx, -hy, -hz), (hx, hy, -hz), (-hx, hy, -hz), (-hx, -hy, hz), (hx, -hy, hz), (hx, hy, hz), (-hx, hy, hz)]
    faces = [(4, 5, 6, 7), (1, 0, 3, 2), (5, 1, 2, 6), (0, 4, 7, 3), (7, 6, 2, 3), (0, 1, 5, 4)]
    normals = [(0, 0, 1), (0, 0, -1), (1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0)]
    mesh = UsdGeom.Mesh.Define(stage, path)
    mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    mesh.CreatePointsAttr([Gf.Vec3f(*c) for c in corners])
    mesh.CreateFaceVertexCountsAttr([4] * 6)
    mesh.CreateFaceVertexIndicesAttr([i for f in faces for i in f])
    mesh.CreateNormalsAttr([Gf.Vec3f(*n) for n in normals])
    mesh.SetNormalsInterpolation(UsdGeom.Tokens.uniform)
    mesh.AddTranslateOp().Set(Gf.Vec3d(*center))
    UsdShade.MaterialBindingAPI.Apply(mesh.GetPrim()).Bind(material)
    return mesh


def plane(stage: Usd.Stage, path: str, half: float, material) -> UsdGeom.Mesh:
    mesh = UsdGeom.Mesh.Define(stage, path)
    mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    mesh.CreatePointsAttr([Gf.Vec3f(-half, 0, half), Gf.Vec3f(half, 0, half), Gf.Vec3f(half, 0, -half), Gf.Vec3f(-half, 0, -half)])
    mesh.CreateFaceVertexCountsAttr([4])
    mesh.CreateFaceVertexIndicesAttr([0, 1, 2, 3])
    mesh.CreateNormalsAttr([Gf.Vec3f(0, 1, 0)] * 4)
    mesh.SetNormalsInterpolation(UsdGeom.Tokens.vertex)
    UsdShade.MaterialBindingAPI.Apply(mesh.GetPrim()).Bind(material)
    return mesh


def physics_scene(stage: Usd.Stage) -> None:
    """A ``PhysicsScene`` with UsdPhysics' default gravity: 9.81 m/s^2 down the stage's up axis."""
    UsdPhysics.Scene.Define(stage, "/Physics/Scene")


def physics_material(stage: Usd.Stage, path: str, friction: float, restitution: float) -> UsdShade.Material:
    """A material with ``PhysicsMaterialAPI`` (static = dynamic friction), to bind with the ``physics`` purpose."""
    mat = UsdShade.Material.Define(stage, path)
    api = UsdPhysics.MaterialAPI.Apply(mat.GetPrim())
    api.CreateStaticFrictionAttr(friction)
    api.CreateDynamicFrictionAttr(friction)
    api.CreateRestitutionAttr(restitution)
    return mat


def collider(prim: Usd.Prim, material: UsdShade.Material, approximation: str | None = None) -> None:
    """``CollisionAPI`` (with ``MeshCollisionAPI`` for a mesh) and a ``physics`` material binding."""
    UsdPhysics.CollisionAPI.Apply(prim)
    if approximation is not None:
        UsdPhysics.MeshCollisionAPI.Apply(prim).CreateApproximationAttr(approximation)
    UsdShade.MaterialBindingAPI.Apply(prim).Bind(material, UsdShade.Tokens.weakerThanDescendants, "physics")


def rigid_body(prim: Usd.Prim, material: UsdShade.Material, density: float, velocity=None, approximation: str | None = "boundingCube", asleep: bool = False) -> None:
    """A dynamic rigid body of ``density`` kg/m^3 that is its own collider; ``velocity`` in m/s at the start;
    ``asleep``: at rest until something hits it (``physics:startsAsleep``)."""
    body = UsdPhysics.RigidBodyAPI.Apply(prim)
    if velocity is not None:
        body.CreateVelocityAttr(Gf.Vec3f(*velocity))
    if asleep:
        body.CreateStartsAsleepAttr(True)
    UsdPhysics.MassAPI.Apply(prim).CreateDensityAttr(density)
    collider(prim, material, approximation)


def point_light(stage: Usd.Stage, path: str) -> UsdLux.SphereLight:
    """A SphereLight with ``treatAsPoint``: passkit's classic point light, colour ``color * intensity``
    (without it a SphereLight's colour is scaled by its projected area, ``docs/attributes.md`` 2.5)."""
    light = UsdLux.SphereLight.Define(stage, path)
    light.CreateTreatAsPointAttr(True)
    return light


def sun(stage: Usd.Stage, rotation) -> UsdLux.DistantLight:
    """``/World/Lights/Sun``: a warm, shadow-casting DistantLight of intensity 0.9 turned by ``rotation`` (XYZ degrees)."""
    light = UsdLux.DistantLight.Define(stage, "/World/Lights/Sun")
    light.CreateNormalizeAttr(True)  # the colour is the intensity, with no solid-angle factor (docs/attributes.md 2.5)
    UsdLux.ShadowAPI.Apply(light.GetPrim()).CreateShadowEnableAttr(True)
    light.CreateIntensityAttr(0.9)
    light.CreateColorAttr(Gf.Vec3f(1.0, 0.95, 0.85))
    light.AddRotateXYZOp().Set(Gf.Vec3f(*rotation))
    return light


def sky(stage: Usd.Stage, intensity: float) -> UsdLux.DomeLight:
    """``/World/Lights/Sky``: a dim, pale blue DomeLight."""
    dome = UsdLux.DomeLight.Define(stage, "/World/Lights/Sky")
    dome.CreateIntensityAttr(intensity)
    dome.CreateColorAttr(Gf.Vec3f(0.6, 0.7, 1.0))
    return dome


#: The post look of "Light Pre Pass Renderer on iPhone", authored by every sample stage (passkit's
#: post chain is neutral unless a stage or profile asks for a look: docs/post.md).
LOOK = (
    ("passkit:surface:model", Sdf.ValueTypeNames.String, "blinn-phong"),  # the paper's Lambert + Blinn-Phong (surface.model)
    ("passkit:post:tonemap:curve", Sdf.ValueTypeNames.Token, "filmic"),
    ("passkit:post:bloom:intensity", Sdf.ValueTypeNames.Float, 0.3),
    ("passkit:post:photofilter:density", Sdf.ValueTypeNames.Float, 0.25),
)


def render_settings(stage: Usd.Stage, camera: str, profile: str, resolution=(480, 320)) -> None:
    """``/Render/Settings``: camera, resolution, profile and the post :data:`LOOK`."""
    settings = UsdRender.Settings.Define(stage, "/Render/Settings")
    settings.CreateResolutionAttr(Gf.Vec2i(*resolution))
    settings.CreateCameraRel().SetTargets([camera])
    apply_api(settings.GetPrim(), "PasskitRenderSettingsAPI", {"passkit:profile": profile})
    for name, type_name, value in LOOK:
        settings.GetPrim().CreateAttribute(name, type_name).Set(value)
    stage.SetMetadata("renderSettingsPrimPath", "/Render/Settings")


def camera(stage: Usd.Stage, path: str, eye, target) -> None:
    cam = UsdGeom.Camera.Define(stage, path)
    cam.CreateFocalLengthAttr(28.0)
    cam.CreateHorizontalApertureAttr(36.0)
    cam.CreateVerticalApertureAttr(24.0)
    cam.CreateClippingRangeAttr(Gf.Vec2f(0.1, 100.0))
    look = Gf.Matrix4d().SetLookAt(Gf.Vec3d(*eye), Gf.Vec3d(*target), Gf.Vec3d(0, 1, 0)).GetInverse()
    cam.AddTransformOp().Set(look)


def make_basic(path: Path) -> None:
    stage = new_stage(path)
    ground = material(stage, "/World/Looks/Ground", (0.55, 0.55, 0.5), 0.8)
    red = material(stage, "/World/Looks/Red", (0.7, 0.12, 0.1), 0.35)
    glossy = material(stage, "/World/Looks/Glossy", (0.1, 0.25, 0.6), 0.2, specular=(0.5, 0.5, 0.5))
    gold = material(stage, "/World/Looks/Gold", (1.0, 0.78, 0.34), 0.45, metallic=0.5)
    plane(stage, "/World/Ground", 6.0, ground)
    box(stage, "/World/BoxA", (-1.5, 0.5, 0.0), (1, 1, 1), red)
    box(stage, "/World/BoxB", (1.4, 0.75, -0.8), (1.0, 1.5, 1.0), glossy)
    box(stage, "/World/BoxC", (0.2, 0.3, 1.3), (0.6, 0.6, 0.6), gold)
    sun = UsdLux.DistantLight.Define(stage, "/World/Lights/Sun")
    sun.CreateNormalizeAttr(True)  # the colour is the intensity, with no solid-angle factor (docs/attributes.md 2.5)
    UsdLux.ShadowAPI.Apply(sun.GetPrim()).CreateShadowEnableAttr(True)
    sun.CreateIntensityAttr(0.8)
    sun.CreateColorAttr(Gf.Vec3f(1.0, 0.95, 0.85))
    sun.AddRotateXYZOp().Set(Gf.Vec3f(-50, 100, 0))  # from +x: the boxes' shadows fall to the left, in view
    colors = [(1.0, 0.4, 0.2), (0.2, 0.6, 1.0), (0.3, 1.0, 0.4), (1.0, 0.9, 0.5)]
    for i, color in enumerate(colors):
        angle = i * math.pi / 2 + math.pi / 4
        light = point_light(stage, f"/World/Lights/Point{i}")
        light.CreateColorAttr(Gf.Vec3f(*color))
        light.CreateIntensityAttr(1.5)
        light.CreateRadiusAttr(0.05)
        apply_api(light.GetPrim(), "PasskitLightAPI", {"passkit:range": 3.5})
        light.AddTranslateOp().Set(Gf.Vec3d(2.2 * math.cos(angle), 0.8, 2.2 * math.sin(angle)))
    dome = UsdLux.DomeLight.Define(stage, "/World/Lights/Sky")
    dome.CreateIntensityAttr(0.15)
    dome.CreateColorAttr(Gf.Vec3f(0.6, 0.7, 1.0))
    camera(stage, "/World/Camera", (4.5, 3.5, 5.5), (0, 0.4, 0))
    render_settings(stage, "/World/Camera", "iphone4s")
    stage.GetRootLayer().Save()


def make_lights(path: Path, count: int, seed: int = 7) -> None:
    """A 16 x 16 m ground with a 5 x 5 grid of boxes and ``count`` coloured SphereLights.

    Lights are scattered with a fixed seed over the ground at 0.3-1.5 m, with
    ``passkit:range`` 2.5 m, plus one DistantLight; the camera sees the whole
    ground. The light-scaling benchmark renders 3, 30, 100 and 300 of them.
    """
    import random

    rnd = random.Random(seed)
    stage = new_stage(path)
    ground = material(stage, "/World/Looks/Ground", (0.5, 0.5, 0.48), 0.7)
    boxes = [material(stage, f"/World/Looks/Box{i}", c, 0.4, specular=(0.4, 0.4, 0.4)) for i, c in enumerate([(0.7, 0.2, 0.1), (0.15, 0.3, 0.7), (0.6, 0.6, 0.2)])]
    plane(stage, "/World/Ground", 8.0, ground)
    for i in range(5):
        for j in range(5):
            h = 0.4 + 0.3 * ((i * 5 + j) % 4)
            box(stage, f"/World/Box_{i}_{j}", (-6 + 3 * i, h / 2, -6 + 3 * j), (0.8, h, 0.8), boxes[(i + j) % 3])
    sun = UsdLux.DistantLight.Define(stage, "/World/Lights/Sun")
    sun.CreateNormalizeAttr(True)  # the colour is the intensity, with no solid-angle factor (docs/attributes.md 2.5)
    UsdLux.ShadowAPI.Apply(sun.GetPrim()).CreateShadowEnableAttr(True)
    sun.CreateIntensityAttr(0.3)
    sun.AddRotateXYZOp().Set(Gf.Vec3f(-60, 100, 0))
    for k in range(count):
        light = point_light(stage, f"/World/Lights/Point{k:03d}")
        hue = rnd.random()
        light.CreateColorAttr(Gf.Vec3f(*_hue(hue)))
        light.CreateIntensityAttr(1.2)
        apply_api(light.GetPrim(), "PasskitLightAPI", {"passkit:range": 2.5})
        light.AddTranslateOp().Set(Gf.Vec3d(rnd.uniform(-7.5, 7.5), rnd.uniform(0.3, 1.5), rnd.uniform(-7.5, 7.5)))
    camera(stage, "/World/Camera", (0.0, 11.0, 12.0), (0, 0, -0.5))
    render_settings(stage, "/World/Camera", "iphone4s")
    stage.GetRootLayer().Save()


def _hue(h: float) -> tuple[float, float, float]:
    """A saturated colour of hue ``h`` in [0, 1)."""
    import colorsys

    return colorsys.hsv_to_rgb(h, 0.7, 1.0)


def make_footik_demo(path: Path) -> None:
    """``footik_demo.usda``: a humanoid (``stages/humanoid.py``) walking 48 frames over gentle hills.

    A 16 x 16-cell heightfield (512 triangles, ``passkit:terrain = true``), the
    walker's SkelRoot opted into foot IK (``passkit:footik:*``), a side camera,
    a shadow-casting DistantLight, two SphereLights with ``passkit:range``, a
    dim DomeLight, time codes 1-48 at 24 fps, RenderSettings ``iphone4s`` 480x320.
    """
    import sys

    sys.path.insert(0, str(HERE))
    from humanoid import make_heightfield, make_humanoid

    stage = new_stage(path, frames=(1, 48))
    ground = material(stage, "/World/Looks/Ground", (0.42, 0.5, 0.32), 0.85)
    make_heightfield(stage, "/World/Terrain", size=8.0, cells=16, material=ground)
    make_humanoid(stage, "/World/Walker", translate=(0.0, 0.0, -1.1), color=(0.75, 0.42, 0.28), start=1, end=48, period=32)
    sun(stage, (-55, 40, 0))
    for i, (color, pos) in enumerate([((1.0, 0.55, 0.3), (1.2, 1.2, 0.6)), ((0.3, 0.6, 1.0), (-1.3, 1.0, -1.0))]):
        light = point_light(stage, f"/World/Lights/Point{i}")
        light.CreateColorAttr(Gf.Vec3f(*color))
        light.CreateIntensityAttr(1.2)
        light.CreateRadiusAttr(0.05)
        apply_api(light.GetPrim(), "PasskitLightAPI", {"passkit:range": 3.0})
        light.AddTranslateOp().Set(Gf.Vec3d(*pos))
    sky(stage, 0.2)
    camera(stage, "/World/Camera", (3.4, 1.3, 0.2), (0.0, 0.55, -0.1))
    render_settings(stage, "/World/Camera", "iphone4s")
    stage.GetRootLayer().Save()


def make_iphone_demo(path: Path) -> None:
    """``iphone_demo.usda``: the test scene of "Light Pre Pass Renderer on iPhone".

    * a 140 x 140-cell heightfield (39,200 triangles, ``passkit:terrain = true``) in
      7 x 7 tiles, so the tiles outside the view are culled; it casts no shadow: its
      gentle hills cannot shadow themselves at this sun angle, and rendering 39,200
      triangles into 4 cascades costs more than the rest of the shadow work on a CPU
      rasteriser;
    * two walking humanoids (``stages/humanoid.py``), opted into foot IK;
    * 12 stone pillars of 24-sided cylinders with a 6-sided shadow proxy each
      (``passkit:shadowProxy``), and 16 crates;
    * rigid-body physics (UsdPhysics, simulated by the ``physics`` modifier): the
      crates are rigid bodies of wood (500 kg/m^3) among the pillars (static convex
      hulls), with a four-crate tower, a six-crate pyramid, and a crate thrown at
      the pyramid that knocks it over in the first second. The crates at rest start
      asleep (``physics:startsAsleep``: what hits them wakes them), and the terrain's
      collider is a 48 x 48-cell proxy of the same hills (``purpose = guide``, not
      drawn; 4,608 triangles, at most 4 mm from the drawn surface), as a game level
      would author them: a box resting on a triangle mesh costs Bullet about ten times
      what it costs on a box, per overlapped triangle;
    * 3 DistantLights (the sun casts the 4-cascade shadow), 30 SphereLights with
      ``passkit:range``, a dim DomeLight;
    * a camera, RenderSettings ``iphone4s`` 480x320, time codes 1-48 at 24 fps.

    The triangle count is printed by ``passkit bench stages/iphone_demo.usda``.
    """
    import random
    import sys

    sys.path.insert(0, str(HERE))
    from humanoid import gentle_hills, make_heightfield, make_humanoid

    rnd = random.Random(11)
    stage = new_stage(path, frames=(1, 48))
    ground = material(stage, "/World/Looks/Ground", (0.36, 0.42, 0.28), 0.85)
    stone = material(stage, "/World/Looks/Stone", (0.55, 0.52, 0.48), 0.5, specular=(0.25, 0.25, 0.25))
    wood = material(stage, "/World/Looks/Wood", (0.55, 0.36, 0.2), 0.65)
    hills = lambda x, z: 2.5 * gentle_hills(0.35 * x, 0.35 * z)  # noqa: E731
    tiles, tile_size = 7, 24.0 / 7
    for ti in range(tiles):
        for tj in range(tiles):
            centre = (-12.0 + (ti + 0.5) * tile_size, -12.0 + (tj + 0.5) * tile_size)
            tile = make_heightfield(stage, f"/World/Terrain/Tile_{ti}_{tj}", size=tile_size, cells=20, height=hills, material=ground, center=centre)
            apply_api(tile.GetPrim(), "PasskitShadowCasterAPI", {"passkit:castsShadow": False})
    for i in range(12):
        angle = 2 * math.pi * i / 12
        x, z = 6.5 * math.cos(angle), 6.5 * math.sin(angle) - 1.0
        y = float(hills(np.array(x), np.array(z)))
        pillar = cylinder(stage, f"/World/Pillars/Pillar{i}", (x, y, z), 0.35, 2.6, 24, stone)
        proxy = cylinder(stage, f"/World/Pillars/Pillar{i}Proxy", (x, y, z), 0.35, 2.6, 6, stone)
        UsdGeom.Imageable(proxy.GetPrim()).CreatePurposeAttr(UsdGeom.Tokens.proxy)
        apply_api(pillar.GetPrim(), "PasskitShadowCasterAPI", {"passkit:shadowProxy": [proxy.GetPath()]})
    for i in range(16):
        x, z = rnd.uniform(-9, 9), rnd.uniform(-9, 6)
        if abs(x) < 2.0 and -4.0 < z < 3.0:
            x += 4.0
        s = rnd.uniform(0.4, 0.8)
        box(stage, f"/World/Crates/Crate{i}", (x, float(hills(np.array(x), np.array(z))) + s / 2, z), (s, s, s), wood)
    physics_scene(stage)
    timber = physics_material(stage, "/World/Looks/Physics/Wood", 0.6, 0.1)
    soil = physics_material(stage, "/World/Looks/Physics/Soil", 0.8, 0.0)
    proxy = make_heightfield(stage, "/World/TerrainCollider", size=24.0, cells=48, height=hills, terrain=False).GetPrim()  # foot IK stands on the drawn tiles
    UsdGeom.Imageable(proxy).CreatePurposeAttr(UsdGeom.Tokens.guide)
    collider(proxy, soil, "none")
    for i in range(12):
        collider(stage.GetPrimAtPath(f"/World/Pillars/Pillar{i}"), soil, "convexHull")
    crates = [*stage.GetPrimAtPath("/World/Crates").GetChildren()]
    s = 0.5
    x, z = 2.5, -5.0
    y = float(hills(np.array(x), np.array(z)))
    for level in range(4):  # a tower: stands
        crates.append(box(stage, f"/World/Crates/Tower{level}", (x, y + s * (level + 0.5) + 0.002 * level, z), (s, s, s), wood).GetPrim())
    x, z = -3.0, -5.0
    y = float(hills(np.array(x), np.array(z)))
    for level, count in enumerate((3, 2, 1)):  # a pyramid: knocked over by the thrown crate
        for k in range(count):
            cx = x + (k - (count - 1) / 2) * (s + 0.02)
            crates.append(box(stage, f"/World/Crates/Pyramid{level}_{k}", (cx, y + s * (level + 0.5) + 0.002 * level, z), (s, s, s), wood).GetPrim())
    thrown = box(stage, "/World/Crates/Thrown", (x - 3.5, y + 1.2, z), (s, s, s), wood).GetPrim()
    for prim in crates:
        rigid_body(prim, timber, 500.0, asleep=True)
    rigid_body(thrown, timber, 500.0, velocity=(8.0, 1.5, 0.0))
    make_humanoid(stage, "/World/WalkerA", translate=(-0.8, 0.0, -3.0), color=(0.75, 0.42, 0.28), start=1, end=48, period=32)
    make_humanoid(stage, "/World/WalkerB", translate=(1.0, 0.0, -2.2), yaw=-20.0, color=(0.3, 0.45, 0.75), start=1, end=48, period=28, phase=0.4)
    for i, (rot, color, intensity, shadow) in enumerate([((-50, 120, 0), (1.0, 0.93, 0.8), 0.9, True), ((-25, -60, 0), (0.5, 0.6, 1.0), 0.25, False), ((-70, 200, 0), (1.0, 0.7, 0.5), 0.2, False)]):
        light = UsdLux.DistantLight.Define(stage, f"/World/Lights/Sun{i}")
        light.CreateNormalizeAttr(True)  # the colour is the intensity, with no solid-angle factor (docs/attributes.md 2.5)
        if shadow:
            UsdLux.ShadowAPI.Apply(light.GetPrim()).CreateShadowEnableAttr(True)
        light.CreateIntensityAttr(intensity)
        light.CreateColorAttr(Gf.Vec3f(*color))
        light.AddRotateXYZOp().Set(Gf.Vec3f(*rot))
    for k in range(30):
        light = point_light(stage, f"/World/Lights/Point{k:02d}")
        light.CreateColorAttr(Gf.Vec3f(*_hue(rnd.random())))
        light.CreateIntensityAttr(1.0)
        light.CreateRadiusAttr(0.05)
        apply_api(light.GetPrim(), "PasskitLightAPI", {"passkit:range": 2.5})
        x, z = rnd.uniform(-9, 9), rnd.uniform(-9, 5)
        light.AddTranslateOp().Set(Gf.Vec3d(x, float(hills(np.array(x), np.array(z))) + rnd.uniform(0.4, 1.5), z))
    dome = UsdLux.DomeLight.Define(stage, "/World/Lights/Sky")
    dome.CreateIntensityAttr(0.15)
    dome.CreateColorAttr(Gf.Vec3f(0.6, 0.7, 1.0))
    camera(stage, "/World/Camera", (0.5, 3.2, 6.5), (0.0, 0.6, -2.5))
    render_settings(stage, "/World/Camera", "iphone4s")
    stage.GetRootLayer().Save()


def cylinder(stage: Usd.Stage, path: str, base, radius: float, height: float, sides: int, mat) -> UsdGeom.Mesh:
    """A capped ``sides``-gon prism standing on ``base``, with per-face (uniform) normals for the sides."""
    ring = [(radius * math.cos(2 * math.pi * i / sides), radius * math.sin(2 * math.pi * i / sides)) for i in range(sides)]
    points = [Gf.Vec3f(x, 0.0, z) for x, z in ring] + [Gf.Vec3f(x, height, z) for x, z in ring]
    counts, indices = [], []
    for i in range(sides):
        j = (i + 1) % sides
        counts.append(4)
        indices += [i, i + sides, j + sides, j]
    counts += [sides, sides]
    # the ring runs clockwise seen from above (x = cos, z = sin): the bottom cap in ring order faces down,
    # the top cap in reverse order faces up (outward, as the sides do)
    indices += list(range(sides)) + [sides + i for i in range(sides - 1, -1, -1)]
    mesh = UsdGeom.Mesh.Define(stage, path)
    mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    mesh.CreatePointsAttr(points)
    mesh.CreateFaceVertexCountsAttr(counts)
    mesh.CreateFaceVertexIndicesAttr(indices)
    mesh.AddTranslateOp().Set(Gf.Vec3d(*base))
    UsdShade.MaterialBindingAPI.Apply(mesh.GetPrim()).Bind(mat)
    return mesh


LIGHT_COUNTS = (3, 30, 100, 300)


def make_sh_demo(path: Path) -> None:
    """``sh_demo.usda``: the SH dominant-light demo (plugin ``shlight``, docs/sh.md).

    A glossy sphere, a box and a ground under a DomeLight with the Stinson Beach lat-long
    map (the 256x128 copy in ``tests/data/openusd_hdr_dome``); no other lights. The shlight
    modifier extracts the dominant light for specular and uses the SH for the ambient;
    ``passkit:shlight:turntable = 15`` turns the model 15 degrees per frame over 1..24
    (``passkit render stages/sh_demo.usda --frames 1:24 -o sh_####.png``).
    """
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    stage.SetStartTimeCode(1)
    stage.SetEndTimeCode(24)
    world = UsdGeom.Xform.Define(stage, "/World")
    stage.SetDefaultPrim(world.GetPrim())
    UsdGeom.Xform.Define(stage, "/World/Model")
    glossy = material(stage, "/World/Looks/Glossy", (0.55, 0.2, 0.12), 0.25, specular=(0.6, 0.6, 0.6))
    matte = material(stage, "/World/Looks/Matte", (0.2, 0.45, 0.7), 0.5, specular=(0.3, 0.3, 0.3))
    ground = material(stage, "/World/Looks/Ground", (0.5, 0.5, 0.48), 0.8)
    sphere = UsdGeom.Sphere.Define(stage, "/World/Model/Ball")
    sphere.CreateRadiusAttr(0.6)
    sphere.AddTranslateOp().Set(Gf.Vec3d(-0.4, 0.6, 0.0))
    UsdShade.MaterialBindingAPI.Apply(sphere.GetPrim()).Bind(glossy)
    box(stage, "/World/Model/Box", (0.8, 0.4, -0.3), (0.8, 0.8, 0.8), matte)
    plane(stage, "/World/Ground", 3.0, ground)
    dome = UsdLux.DomeLight.Define(stage, "/World/Lights/Sky")
    dome.CreateTextureFileAttr(Sdf.AssetPath("../tests/data/openusd_hdr_dome/StinsonBeach.hdr"))
    dome.CreateTextureFormatAttr(UsdLux.Tokens.latlong)
    dome.CreateIntensityAttr(1.0)
    camera(stage, "/World/Camera", (2.6, 2.0, 3.6), (0.1, 0.5, 0))
    render_settings(stage, "/World/Camera", "iphone4s")
    settings = stage.GetPrimAtPath("/Render/Settings")
    settings.CreateAttribute("passkit:shlight:turntable", Sdf.ValueTypeNames.Float).Set(15.0)
    # the look of "Extracting dominant light from Spherical Harmonics": the model on black, its sky only lighting it
    settings.CreateAttribute("passkit:shlight:dome:visible", Sdf.ValueTypeNames.Bool).Set(False)
    stage.GetRootLayer().Save()


def make_physics_demo(path: Path) -> None:
    """``physics_demo.usda``: a leaning tower of eight crates collapsing, and a ball rolling into a wall (plugin ``physics``).

    A ground plane (a static triangle-mesh collider), a tower of eight 0.4 m crates each set
    6 cm further out than the one below (its centre of mass past the base: it topples at
    once), a wall of nine crates, and a 0.3 m ball (rubber, restitution 0.6) rolling at
    4 m/s into the wall; time codes 1-72 at 24 fps, a shadow-casting sun, RenderSettings
    ``iphone4s`` 480x320 (``passkit render stages/physics_demo.usda --frames 1:72 -o demo_####.png``).
    """
    stage = new_stage(path, frames=(1, 72))
    ground = material(stage, "/World/Looks/Ground", (0.45, 0.47, 0.42), 0.85)
    wood = material(stage, "/World/Looks/Wood", (0.6, 0.4, 0.22), 0.6)
    red = material(stage, "/World/Looks/Red", (0.75, 0.12, 0.1), 0.3, specular=(0.4, 0.4, 0.4))
    plane(stage, "/World/Ground", 8.0, ground)
    physics_scene(stage)
    soil = physics_material(stage, "/World/Looks/Physics/Ground", 0.8, 0.5)
    timber = physics_material(stage, "/World/Looks/Physics/Wood", 0.6, 0.1)
    rubber = physics_material(stage, "/World/Looks/Physics/Rubber", 0.9, 0.6)
    collider(stage.GetPrimAtPath("/World/Ground"), soil, "none")
    s = 0.4
    for level in range(8):
        crate = box(stage, f"/World/Tower/Crate{level}", (-1.2 + 0.06 * level, s * (level + 0.5) + 0.001 * level, -0.6), (s, s, s), wood)
        rigid_body(crate.GetPrim(), timber, 500.0)
    for row in range(3):
        for k in range(3):
            crate = box(stage, f"/World/Wall/Crate{row}_{k}", (1.2 + (k - 1) * (s + 0.01), s * (row + 0.5) + 0.001 * row, -0.2), (s, s, s), wood)
            rigid_body(crate.GetPrim(), timber, 500.0)
    ball = UsdGeom.Sphere.Define(stage, "/World/Ball")
    ball.CreateRadiusAttr(0.3)
    ball.AddTranslateOp().Set(Gf.Vec3d(1.2, 0.3, 3.0))
    UsdShade.MaterialBindingAPI.Apply(ball.GetPrim()).Bind(red)
    rigid_body(ball.GetPrim(), rubber, 800.0, velocity=(0.0, 0.0, -4.0), approximation=None)
    sun(stage, (-50, 35, 0))
    sky(stage, 0.25)
    camera(stage, "/World/Camera", (0.6, 2.6, 6.4), (0.0, 0.9, -0.4))
    render_settings(stage, "/World/Camera", "iphone4s")
    stage.GetRootLayer().Save()


#: stages renamed, kept under their old name for one release: old file -> the stage it names
RENAMED = {"seed_scene.usda": "iphone_demo.usda"}
#: the first words of a renamed stage's layer documentation (tests/scenes.py leaves such layers out)
ALIAS_NOTE = "Deprecated name of"


def make_alias(path: Path, target: str) -> None:
    """``path``: a root layer that sublayers ``target`` and copies its stage metadata (which a sublayer does not
    carry: up axis, units, time range, default prim, render settings path), so the old path renders the same."""
    source = Sdf.Layer.FindOrOpen(str(path.parent / target))
    layer = Sdf.Layer.CreateNew(str(path))
    for key in ("defaultPrim", "startTimeCode", "endTimeCode", "framesPerSecond", "timeCodesPerSecond",
                "metersPerUnit", "upAxis", "renderSettingsPrimPath"):
        if source.pseudoRoot.HasInfo(key):
            layer.pseudoRoot.SetInfo(key, source.pseudoRoot.GetInfo(key))
    layer.documentation = f"{ALIAS_NOTE} {target}, kept for one release; render {target}."
    layer.subLayerPaths.append(target)
    layer.Save()


def main() -> None:
    make_basic(HERE / "basic.usda")
    make_iphone_demo(HERE / "iphone_demo.usda")
    for n in LIGHT_COUNTS:
        make_lights(HERE / f"lights_{n}.usda", n)
    make_footik_demo(HERE / "footik_demo.usda")
    make_sh_demo(HERE / "sh_demo.usda")
    make_physics_demo(HERE / "physics_demo.usda")
    for old, new in RENAMED.items():
        make_alias(HERE / old, new)


if __name__ == "__main__":
    main()
