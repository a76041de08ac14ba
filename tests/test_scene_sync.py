"""Scene sync: a sequence renders every frame as a fresh render of its time code would, touching only what changed."""

from __future__ import annotations

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, UsdLux, UsdShade

from passkit.resources import BACKBUFFER
from passkit.core.registry import build_registry
from passkit.core.renderer import Session
from passkit.modifiers import StageModifier

pytestmark = pytest.mark.gl

FRAMES = [1, 2, 3, 4, 5, 6]


def _quad(stage, path, y=0.0, size=2.0, offset=(0.0, 0.0)):
    mesh = UsdGeom.Mesh.Define(stage, path)
    x0, z0 = offset
    pts = [(x0 - size, y, z0 + size), (x0 + size, y, z0 + size), (x0 + size, y, z0 - size), (x0 - size, y, z0 - size)]
    mesh.CreatePointsAttr(pts)
    mesh.CreateFaceVertexCountsAttr([4])
    mesh.CreateFaceVertexIndicesAttr([0, 1, 2, 3])
    mesh.CreateSubdivisionSchemeAttr("none")
    return mesh


def animated_stage(folder) -> str:
    """A ground, a moving cube, a waving mesh, a blinking sphere, a growing mesh, an animated material,
    an animated lamp, a sun and a camera: every kind of change the sync handles."""
    path = str(folder / "animated.usda")
    stage = Usd.Stage.CreateNew(path)
    stage.SetStartTimeCode(1)
    stage.SetEndTimeCode(6)
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    UsdGeom.Xform.Define(stage, "/World")
    _quad(stage, "/World/Ground", size=4.0)
    cube = UsdGeom.Cube.Define(stage, "/World/Mover")
    cube.CreateSizeAttr(0.6)
    op = cube.AddTranslateOp()
    op.Set(Gf.Vec3d(-1.5, 0.3, 0.5), 1)
    op.Set(Gf.Vec3d(1.5, 0.3, 0.5), 6)
    wave = _quad(stage, "/World/Wave", y=0.2, size=0.6, offset=(-1.5, -1.5))
    for t, lift in ((1, 0.0), (3, 0.8), (6, 0.1)):
        wave.GetPointsAttr().Set([(-2.1, 0.2, -0.9), (-0.9, 0.2 + lift, -0.9), (-0.9, 0.2, -2.1), (-2.1, 0.2 + lift / 2, -2.1)], t)
    blinker = UsdGeom.Sphere.Define(stage, "/World/Blinker")
    blinker.CreateRadiusAttr(0.4)
    blinker.AddTranslateOp().Set(Gf.Vec3d(1.5, 0.4, -1.5))
    vis = blinker.CreateVisibilityAttr()
    vis.Set(UsdGeom.Tokens.inherited, 1)
    vis.Set(UsdGeom.Tokens.invisible, 3)
    vis.Set(UsdGeom.Tokens.inherited, 5)
    grower = UsdGeom.Mesh.Define(stage, "/World/Grower")
    grower.CreateSubdivisionSchemeAttr("none")
    one = [(0.0, 0.05, 1.0), (0.8, 0.05, 1.0), (0.8, 0.05, 1.8), (0.0, 0.05, 1.8)]
    two = one + [(-1.0, 0.05, 1.0), (-0.2, 0.05, 1.0), (-0.2, 0.05, 1.8), (-1.0, 0.05, 1.8)]
    for t, pts in ((1, one), (4, two)):
        grower.GetPointsAttr().Set(pts, t)
        grower.CreateFaceVertexCountsAttr().Set([4] * (len(pts) // 4), t)
        grower.CreateFaceVertexIndicesAttr().Set(list(range(len(pts)))[::-1], t)
    material = UsdShade.Material.Define(stage, "/Looks/Pulse")
    shader = UsdShade.Shader.Define(stage, "/Looks/Pulse/S")
    shader.CreateIdAttr("UsdPreviewSurface")
    color = shader.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f)
    color.Set(Gf.Vec3f(0.9, 0.2, 0.1), 1)
    color.Set(Gf.Vec3f(0.1, 0.3, 0.9), 6)
    material.CreateSurfaceOutput().ConnectToSource(shader.ConnectableAPI(), "surface")
    UsdShade.MaterialBindingAPI.Apply(grower.GetPrim()).Bind(material)
    lamp = UsdLux.SphereLight.Define(stage, "/World/Lamp")
    lamp.CreateTreatAsPointAttr(True)
    lamp.CreateIntensityAttr(3.0)
    lamp.CreateColorAttr().Set(Gf.Vec3f(1, 1, 1), 1)
    lamp.GetColorAttr().Set(Gf.Vec3f(1, 0.3, 0.2), 6)
    lamp.AddTranslateOp().Set(Gf.Vec3d(0, 1.5, 0))
    sun = UsdLux.DistantLight.Define(stage, "/World/Sun")
    sun.CreateNormalizeAttr(True)  # colour = intensity (no solid-angle factor)
    sun.CreateIntensityAttr(1.0)
    sun.AddRotateXYZOp().Set(Gf.Vec3f(-50, 30, 0))
    cam = UsdGeom.Camera.Define(stage, "/World/Cam")
    cam.CreateFocalLengthAttr(20)
    cam.AddTranslateOp().Set(Gf.Vec3d(0, 4, 5))
    cam.AddRotateXYZOp().Set(Gf.Vec3f(-40, 0, 0))
    stage.GetRootLayer().Save()
    return path


@pytest.fixture
def tiny(tmp_path):
    path = tmp_path / "tiny.toml"
    path.write_text('inherits = "desktop"\n[resolution]\nbackbuffer = [64, 48]\ninternal = [64, 48]\n')
    return str(path)


def _frames(scene: str, profile: str, pipeline: str, frames, registry=None):
    """Each frame's back buffer and the sync's stats, rendered in one session."""
    session = Session(scene, profile, pipeline, registry=registry)
    graph = session.compile()
    session.prepare(graph)
    out = []
    try:
        for t in frames:
            s = session.scene_at(Usd.TimeCode(t))
            session.draw(graph, s)
            out.append((session.read(BACKBUFFER).copy(), session.sync.stats, session._geometry.uploads, sum(session._device.live_objects().values())))
    finally:
        session.close()
    return out


def _fresh(scene: str, profile: str, pipeline: str, t, registry=None) -> np.ndarray:
    return _frames(scene, profile, pipeline, [t], registry)[0][0]


@pytest.mark.parametrize("pipeline", ["forward", "lpp"])
def test_sequence_equals_fresh_renders_and_touches_only_what_changed(tmp_path, tiny, gl, pipeline):
    scene = animated_stage(tmp_path)
    frames = _frames(scene, tiny, pipeline, [*FRAMES, 2])
    for t, (pixels, _, _, _) in zip([*FRAMES, 2], frames):
        assert np.array_equal(pixels, _fresh(scene, tiny, pipeline, t)), f"frame {t} differs from a fresh render"
    assert not np.array_equal(frames[0][0], frames[5][0])  # things did move
    stats = {t: s for t, (_, s, _, _) in zip(FRAMES, frames)}
    uploads = {t: u for t, (_, _, u, _) in zip(FRAMES, frames)}
    assert stats[1].full and not stats[2].full  # extracted once
    assert stats[3].full and stats[5].full  # the blinker disappears, then reappears: the scene changes shape
    for t in (2, 4, 6):
        s = stats[t]
        assert not s.full and s.moved == 1 and s.lights == 1, (t, s)  # the cube; the lamp's colour
        assert s.retessellated == 2 and s.reread == 2, (t, s)  # the wave and the grower (its material too)
    assert uploads[2] == 1 and uploads[6] == 1  # the wave's new points; the grower's held points are kept
    assert uploads[4] == 2  # and the grower's second quad


def test_modifier_edits_show_in_their_frame_and_do_not_leak_backward(tmp_path, tiny, gl):
    """A modifier colours the lamp red at frame 4 only (a time sample per frame): frames before, after and
    a seek back to 2 show the white lamp, exactly as fresh renders do."""
    scene = animated_stage(tmp_path)

    class Flash(StageModifier):
        name = "test.flash"
        description = "lamp red at frame 4"
        reads = ()
        writes = ("lights",)

        def modify(self, stage, time, settings):
            attr = UsdLux.SphereLight(stage.GetPrimAtPath("/World/Lamp")).GetColorAttr()
            attr.Set(Gf.Vec3f(1, 0, 0) if time.GetValue() == 4 else Gf.Vec3f(1, 1, 1), time)

    registry = build_registry()
    registry.modifiers[Flash.name] = Flash()
    order = [1, 2, 3, 4, 5, 2]
    frames = _frames(scene, tiny, "forward", order, registry)
    for t, (pixels, _, _, _) in zip(order, frames):
        assert np.array_equal(pixels, _fresh(scene, tiny, "forward", t, registry)), f"frame {t}"
    def redness(pixels):
        return float((pixels[..., 0] - pixels[..., 1]).mean())

    assert redness(frames[3][0]) > redness(frames[2][0]) + 0.02  # frame 4's lamp is red
    assert np.array_equal(frames[5][0], frames[1][0])  # back at frame 2: as the first time


def test_live_gl_objects_stay_flat(tmp_path, tiny, gl):
    scene = animated_stage(tmp_path)
    frames = _frames(scene, tiny, "lpp", [1 + (i % 6) for i in range(50)])
    assert frames[4][3] == frames[49][3]


def test_prim_deactivated_mid_sequence_and_points_changing_length(tmp_path, tiny, gl):
    """Structural edits in the session layer and arrays that change length are resynced, never stale."""
    scene = animated_stage(tmp_path)

    class Deactivate(StageModifier):
        name = "test.deactivate"
        description = "deactivates the mover from frame 3, reactivates it at 5"
        reads = ()
        writes = ("prims",)

        def modify(self, stage, time, settings):
            stage.GetPrimAtPath("/World/Mover").SetActive(not 3 <= time.GetValue() < 5)

    registry = build_registry()
    registry.modifiers[Deactivate.name] = Deactivate()
    frames = _frames(scene, tiny, "forward", FRAMES, registry)
    for t, (pixels, stats, _, _) in zip(FRAMES, frames):
        assert np.array_equal(pixels, _fresh(scene, tiny, "forward", t, registry)), f"frame {t}"
    assert frames[2][1].full and frames[4][1].full  # the resync: extracted again (triangles reused)
    assert frames[2][1].retessellated == 2  # only the two meshes whose points are animated


def test_skinned_walker_with_foot_ik_equals_fresh_renders(tmp_path, tiny, gl):
    """The palette-only path: a UsdSkel walker re-posed each frame, foot IK editing its animation in the session layer."""
    from matrices import ROOT, small_stage

    scene = str(small_stage(ROOT / "stages" / "footik_demo.usda", tmp_path, (64, 48)))
    order = [1, 2, 3, 9, 2]
    frames = _frames(scene, tiny, "lpp", order)
    for t, (pixels, stats, uploads, _) in zip(order, frames):
        assert np.array_equal(pixels, _fresh(scene, tiny, "lpp", t)), f"frame {t}"
    for _, stats, uploads, _ in frames[1:]:
        assert not stats.full and stats.reposed >= 1 and stats.retessellated == 0 and uploads == 0


def test_animated_point_instancer_and_moving_native_instance(tmp_path, tiny, gl):
    """Instances: an instancer whose positions are animated, and one native instance of two that moves."""
    path = str(tmp_path / "instances.usda")
    stage = Usd.Stage.CreateNew(path)
    stage.SetStartTimeCode(1)
    stage.SetEndTimeCode(4)
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    _quad(stage, "/World/Ground", size=4.0)
    proto = UsdGeom.Cube.Define(stage, "/World/Scatter/Protos/Box")
    proto.CreateSizeAttr(0.4)
    inst = UsdGeom.PointInstancer.Define(stage, "/World/Scatter")
    inst.CreatePrototypesRel().SetTargets([proto.GetPath()])
    inst.CreateProtoIndicesAttr([0, 0, 0])
    for t, dx in ((1, 0.0), (4, 1.0)):
        inst.CreatePositionsAttr().Set([Gf.Vec3f(-2 + dx, 0.2, 1), Gf.Vec3f(0, 0.2 + dx / 2, 1), Gf.Vec3f(2 - dx, 0.2, 1)], t)
    UsdGeom.Sphere.Define(stage, "/Library/Ball").CreateRadiusAttr(0.3)
    for name, x in (("A", -1.0), ("B", 1.0)):
        ref = stage.DefinePrim(f"/World/{name}")
        ref.GetReferences().AddInternalReference("/Library/Ball")
        ref.SetInstanceable(True)
        op = UsdGeom.Xformable(ref).AddTranslateOp()
        op.Set(Gf.Vec3d(x, 0.3, -1), 1)
        if name == "B":
            op.Set(Gf.Vec3d(x, 1.3, -1), 4)
    stage.SetDefaultPrim(stage.GetPrimAtPath("/World"))
    stage.DefinePrim("/Library").SetSpecifier(Sdf.SpecifierClass)
    sun = UsdLux.DistantLight.Define(stage, "/World/Sun")
    sun.CreateNormalizeAttr(True)  # colour = intensity (no solid-angle factor)
    sun.CreateIntensityAttr(1.5)
    sun.AddRotateXYZOp().Set(Gf.Vec3f(-60, 20, 0))
    stage.GetRootLayer().Save()
    order = [1, 2, 3, 4, 2]
    frames = _frames(path, tiny, "forward", order)
    for t, (pixels, _, _, _) in zip(order, frames):
        assert np.array_equal(pixels, _fresh(path, tiny, "forward", t)), f"frame {t}"
    assert not np.array_equal(frames[0][0], frames[3][0])


def test_png_sequence_holds_the_back_buffer_bytes(tmp_path, tiny, gl):
    """The frame loop's files (pixel-buffer read-back as bytes, written on the writer thread) hold exactly
    the 8-bit back buffer of a fresh render of each time code."""
    from passkit.core.output.image import read_image, to_8bit
    from passkit.core.renderer import render

    scene = animated_stage(tmp_path)
    render(scene, str(tmp_path / "f_####.png"), profile=tiny, pipeline="lpp", times=[1, 2, 3])
    for t in (1, 2, 3):
        pixels, _ = read_image(str(tmp_path / f"f_{t:04d}.png"))
        assert pixels.dtype == np.uint8 or pixels.max() <= 1.0
        got = pixels if pixels.dtype == np.uint8 else to_8bit(pixels)
        assert np.array_equal(got[..., :3], to_8bit(_fresh(scene, tiny, "lpp", t)[..., :3])), f"frame {t}"


def test_modifier_moving_a_static_prim_every_frame_is_seen_every_frame(tmp_path, tiny, gl):
    """A modifier that writes a new time sample to the same session-layer attribute each frame (a
    value change on an existing spec, not a new spec) moves an unanimated box in every frame, as
    fresh renders do: the sync must read ``ObjectsChanged``'s changed-info paths, not only resyncs."""
    path = str(tmp_path / "still.usda")
    stage = Usd.Stage.CreateNew(path)
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    _quad(stage, "/World/Ground", size=4.0)
    box = UsdGeom.Cube.Define(stage, "/World/Box")
    box.CreateSizeAttr(0.8)
    box.AddTranslateOp().Set(Gf.Vec3d(-1.5, 0.4, 0.0))
    box.CreateDisplayColorAttr([Gf.Vec3f(0.8, 0.1, 0.1)])
    sun = UsdLux.DistantLight.Define(stage, "/World/Sun")
    sun.CreateNormalizeAttr(True)  # colour = intensity (no solid-angle factor)
    sun.CreateIntensityAttr(0.3)
    sun.AddRotateXYZOp().Set(Gf.Vec3f(-60, 20, 0))
    stage.GetRootLayer().Save()

    class Slide(StageModifier):
        name = "test.slide"
        description = "box slides along x, one time sample per frame"
        writes = ("transforms",)

        def modify(self, stage, time, settings):
            op = UsdGeom.Xformable(stage.GetPrimAtPath("/World/Box")).GetOrderedXformOps()[0]
            op.Set(Gf.Vec3d(-1.5 + 0.5 * time.GetValue(), 0.4, 0.0), time)

    registry = build_registry()
    registry.modifiers[Slide.name] = Slide()
    order = [1, 2, 3, 4, 5]
    frames = _frames(path, tiny, "forward", order, registry)
    for t, (pixels, stats, _, _) in zip(order, frames):
        assert np.array_equal(pixels, _fresh(path, tiny, "forward", t, registry)), f"frame {t}"
        if t > 2:
            assert not stats.full and stats.moved == 1, (t, stats)
    assert [np.array_equal(a[0], b[0]) for a, b in zip(frames, frames[1:])] == [False] * 4  # it moved every frame


def test_modifier_value_edits_at_the_default_time_are_seen(tmp_path, tiny, gl):
    """A modifier that sets a value with no time code (as the SH light modifier authors its environment) edits
    an existing spec: the notice is a changed-info one, and the sync must still read the sun again."""
    scene = animated_stage(tmp_path)

    class Dim(StageModifier):
        name = "test.dim"
        description = "the sun dimmed at frame 2, at the default time"
        reads = ()
        writes = ("lights",)

        def modify(self, stage, time, settings):
            UsdLux.DistantLight(stage.GetPrimAtPath("/World/Sun")).GetIntensityAttr().Set(0.2 if time.GetValue() == 2 else 1.0)

    registry = build_registry()
    registry.modifiers[Dim.name] = Dim()
    order = [1, 2, 3, 4]
    frames = _frames(scene, tiny, "forward", order, registry)
    for t, (pixels, stats, _, _) in zip(order, frames):
        assert np.array_equal(pixels, _fresh(scene, tiny, "forward", t, registry)), f"frame {t}"
    assert frames[1][1].lights == 2 and not frames[1][1].full  # the sun read again (and the animated lamp), not extracted again
    assert frames[1][0].mean() < frames[0][0].mean() - 0.01  # the sun dimmed at frame 2


def test_moved_copies_take_the_uniforms_of_their_new_matrices(tmp_path, tiny, gl):
    """``SceneGeometry.frame`` computes the moved meshes' ``u_model`` / ``u_normal_matrix`` together: the bytes
    ``_copy_uniforms`` gives each matrix alone (mirrored and flattening matrices too); a new version whose world
    matrix holds the same values keeps its copy's uniforms."""
    from dataclasses import replace

    from passkit.core.gpu.geometry import _copy_uniforms, copy_uniforms_of

    worlds = [np.eye(4), np.diag([-1.0, 2.0, 1.0, 1.0]), np.diag([1.0, 0.0, 3.0, 1.0]), np.zeros((4, 4))]
    worlds[0][:3, 3] = (1.0, -2.0, 0.5)
    assert copy_uniforms_of(worlds) == [_copy_uniforms(w) for w in worlds] and copy_uniforms_of(np.zeros((0, 4, 4))) == []
    assert [mirrored for _, mirrored in copy_uniforms_of(worlds)] == [False, True, False, False]
    session = Session(animated_stage(tmp_path), tiny, "forward")
    graph = session.compile()
    session.prepare(graph)
    try:
        geometry = session._geometry
        for t in (1, 2, 3):
            scene = session.scene_at(Usd.TimeCode(t))
            session.draw(graph, scene)
            assert t == 1 or session.sync.stats.moved >= 1  # the mover's copy followed a new matrix
            for gpu in geometry.meshes(scene):
                assert (gpu.transform_uniforms, gpu.mirrored) == _copy_uniforms(gpu.mesh.world), (t, gpu.mesh.path)
        index = next(i for i, m in enumerate(scene.meshes) if m.path == "/World/Mover")
        mover = geometry.meshes(scene)[index]
        kept = mover.copy
        again = replace(scene, meshes=[replace(m, world=m.world.copy()) if i == index else m for i, m in enumerate(scene.meshes)])
        geometry.frame(again)
        assert mover.mesh is again.meshes[index] and mover.copy is kept and geometry.uploads == 0
    finally:
        session.close()
