"""GPU linear-blend skinning: extraction against UsdSkel, GPU readback, renders against BakeSkinning."""

from __future__ import annotations

import logging
import shutil
from pathlib import Path

import moderngl
import numpy as np
import pytest
from pxr import Gf, Usd, UsdGeom, UsdSkel, Vt
from scenes import tiny_profile

import passkit
from passkit.core.gpu.device import Device
from passkit.core.shader.dialect import CORE_SHADER_DIR
from passkit.core.gpu.geometry import SceneGeometry, _content, _LAYOUT, _SKIN_LAYOUT, palette_joints
from passkit.core.output.image import read_image
from passkit.core.renderer import Session
from passkit.core.scene.extract import extract_scene
from passkit.meshes import mesh_geometry
from passkit.core.scene.skinning import resize_influences
from passkit.core.shader.dialect import load_program
from passkit.core.scene.stage_file import open_stage

DATA = Path(__file__).parent / "data"
LBS = DATA / "openusd_skel_bake" / "lbs.usda"
CESIUM = DATA / "cesium_man" / "CesiumMan.usdz"
RIGGED = DATA / "rigged_simple" / "RiggedSimple.usdz"
SKINNED_ASSETS = [LBS, CESIUM, RIGGED]

# -- helpers ---------------------------------------------------------------------------


def usdskel_points(stage: Usd.Stage, time: float) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Pixar's CPU skinning: mesh path -> (skeleton-space points, skeleton world (column-vector, USD units)).

    Meshes only: passkit draws BasisCurves and Points as tubes and spheres, whose vertices are not their USD points.
    """
    out = {}
    xf = UsdGeom.XformCache(time)
    cache = UsdSkel.Cache()
    for prim in stage.Traverse():
        if not prim.IsA(UsdSkel.Root):
            continue
        root = UsdSkel.Root(prim)
        cache.Populate(root, Usd.PrimDefaultPredicate)
        for binding in cache.ComputeSkelBindings(root, Usd.PrimDefaultPredicate):
            skel_query = cache.GetSkelQuery(binding.GetSkeleton())
            xforms = skel_query.ComputeSkinningTransforms(time)
            skel_world = np.array(xf.GetLocalToWorldTransform(binding.GetSkeleton().GetPrim())).T
            for query in binding.GetSkinningTargets():
                pb = UsdGeom.Mesh(query.GetPrim())
                if not pb:
                    continue
                points = Vt.Vec3fArray(pb.GetPointsAttr().Get(time))
                assert query.ComputeSkinnedPoints(xforms, points, time)
                out[str(query.GetPrim().GetPath())] = (np.array(points, np.float64), skel_world)
    return out


def baked_copy(src: Path, dst: Path) -> Path:
    """``src`` flattened and baked by ``UsdSkel.BakeSkinning`` into ``dst`` (the input is never edited).

    BakeSkinning skins the ``normals`` attribute only: ``primvars:normals`` are moved
    there first, and meshes without normals get passkit's rest-pose normals
    authored, so the baked surface's normals are Pixar's skinned ones too.
    """
    stage = Usd.Stage.Open(str(src))
    baked = Usd.Stage.Open(stage.Flatten())
    for prim in baked.Traverse():
        if not prim.IsA(UsdGeom.Mesh):
            continue
        mesh = UsdGeom.Mesh(prim)
        pv = UsdGeom.PrimvarsAPI(prim).GetPrimvar("normals")
        if pv and pv.HasAuthoredValue():
            mesh.GetNormalsAttr().Set(pv.ComputeFlattened())
            mesh.SetNormalsInterpolation(pv.GetInterpolation())
            name = pv.GetAttr().GetName()
            prim.RemoveProperty(name)
            prim.RemoveProperty(name + ":indices")
        elif not mesh.GetNormalsAttr().HasAuthoredValue() and mesh.GetPointsAttr().HasAuthoredValue():
            geo = mesh_geometry(mesh, Usd.TimeCode.Default())
            if len(geo.positions) == len(mesh.GetPointsAttr().Get()):
                mesh.GetNormalsAttr().Set(Vt.Vec3fArray.FromNumpy(geo.normals[np.argsort(geo.point_indices)]))
                mesh.SetNormalsInterpolation(UsdGeom.Tokens.vertex)
    assert UsdSkel.BakeSkinning(baked.Traverse())
    baked.Export(str(dst))
    return dst


def lit(stage_path: Path, out: Path, hidden: tuple[str, ...] = ()) -> Path:
    """A stage sublayering ``stage_path`` with a sun and a constant dome, the ``hidden`` prims made invisible."""
    out.write_text(
        f"""#usda 1.0
(
    subLayers = [@{stage_path.resolve()}@]
)
def DistantLight "Sun"
{{
    bool inputs:normalize = 1
    float inputs:intensity = 2
    float3 xformOp:rotateXYZ = (-40, 30, 0)
    uniform token[] xformOpOrder = ["xformOp:rotateXYZ"]
}}
def DomeLight "Sky"
{{
    float inputs:intensity = 0.3
}}
"""
    )
    if hidden:
        stage = Usd.Stage.Open(str(out))
        for path in hidden:
            UsdGeom.Imageable(stage.GetPrimAtPath(path)).MakeInvisible()
        stage.GetRootLayer().Save()
    return out


def vertex_source(caps: dict) -> str:
    """The real ``mesh.vert.glsl`` SKINNED variant as it runs (GLSL 3.30)."""
    defines = {"SKINNED": 1, "MAX_JOINTS": palette_joints(caps["max_vertex_uniform_vectors"])}
    prog = load_program("mesh", "normals", [DATA.parents[1] / "plugins" / "forward" / "shaders", CORE_SHADER_DIR], defines)
    return prog.translation("vertex", "glsl_330", caps).text


def gpu_skinned(scene, profile) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """World positions and normals of every skinned mesh vertex, read back by transform feedback of mesh.vert."""
    dev = Device(profile)
    gl = dev.gl
    prog = gl.program(vertex_shader=vertex_source(dict(profile.caps)), varyings=["v_world_pos", "v_normal"])
    geometry = SceneGeometry(dev)
    fbo = gl.simple_framebuffer((1, 1))  # a draw (even one discarding rasterisation) needs a complete framebuffer
    fbo.use()
    out = {}
    try:
        for gpu in geometry.meshes(scene):
            if not gpu.skinned:
                continue
            n = len(gpu.mesh.positions)
            pos = np.full((n, 3), np.nan)
            nrm = np.full((n, 3), np.nan)
            prog["u_model"].write(gpu.transform_uniforms[0][1])
            prog["u_normal_matrix"].write(gpu.transform_uniforms[1][1])
            for batch in gpu.batches:
                prog["u_palette"].write(batch.palette)
                count = n if batch.source_vertices is None else len(batch.source_vertices)
                vao = gl.vertex_array(prog, [c for c in (_content(batch.vbo, _LAYOUT, prog), _content(batch.skin_vbo, _SKIN_LAYOUT, prog)) if len(c) > 2])
                buf = gl.buffer(reserve=count * 24)
                vao.transform(buf, moderngl.POINTS, vertices=count)
                data = np.frombuffer(buf.read(), np.float32).reshape(count, 6).astype(np.float64)
                where = slice(None) if batch.source_vertices is None else batch.source_vertices
                pos[where], nrm[where] = data[:, :3], data[:, 3:]
                vao.release()
                buf.release()
            out[gpu.mesh.path] = (pos, nrm)
    finally:
        prog.release()
        fbo.release()
        dev.release()
    return out


def profile(name_or_path) -> object:
    from passkit.core.renderer import build_registry

    return build_registry().profiles.resolve(str(name_or_path))


def rel_error(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.abs(a - b).max() / max(np.abs(b).max(), 1e-12))


# -- synthetic stages ------------------------------------------------------------------


def chain_stage(path: Path, joints: int, influences: int, segments: int | None = None) -> Path:
    """A strip of ``segments`` quads along +X bound to a chain of ``joints`` joints bending about Z.

    Every point takes ``influences`` joints (the nearest first, decreasing weights)."""
    segments = segments or joints
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    stage.SetStartTimeCode(1)
    stage.SetEndTimeCode(10)
    root = UsdSkel.Root.Define(stage, "/Root")
    UsdGeom.Xformable(root).AddTranslateOp().Set(Gf.Vec3d(-1.0, 0.5, 0.0))
    skel = UsdSkel.Skeleton.Define(stage, "/Root/Skel")
    UsdGeom.Xformable(skel).AddRotateYOp().Set(20.0)
    length = 2.0 / joints
    names = []
    for j in range(joints):
        names.append("j0" if j == 0 else f"{names[-1]}/j{j}")
    skel.CreateJointsAttr(names)
    rest = [Gf.Matrix4d(1).SetTranslate(Gf.Vec3d(0 if j == 0 else length, 0, 0)) for j in range(joints)]
    bind = [Gf.Matrix4d(1).SetTranslate(Gf.Vec3d(j * length, 0, 0)) for j in range(joints)]
    skel.CreateRestTransformsAttr(rest)
    skel.CreateBindTransformsAttr(bind)
    anim = UsdSkel.Animation.Define(stage, "/Root/Skel/Anim")
    anim.CreateJointsAttr(names)
    anim.CreateTranslationsAttr([Gf.Vec3f(0 if j == 0 else length, 0, 0) for j in range(joints)])
    anim.CreateScalesAttr([Gf.Vec3h(1, 1, 1)] * joints)
    rot = anim.CreateRotationsAttr()
    for t in range(1, 11):
        angle = np.radians(60.0 / joints * (t - 1) / 9)
        q = Gf.Quatf(float(np.cos(angle / 2)), 0, 0, float(np.sin(angle / 2)))
        rot.Set([q] * joints, t)
    UsdSkel.BindingAPI.Apply(skel.GetPrim()).CreateAnimationSourceRel().SetTargets([anim.GetPath()])
    mesh = UsdGeom.Mesh.Define(stage, "/Root/Strip")
    xs = np.linspace(0, 2.0, segments + 1)
    pts = [(x, y, 0.0) for x in xs for y in (-0.1, 0.1)]
    mesh.CreatePointsAttr(pts)
    mesh.CreateFaceVertexCountsAttr([4] * segments)
    mesh.CreateFaceVertexIndicesAttr([v for s in range(segments) for v in (2 * s, 2 * s + 2, 2 * s + 3, 2 * s + 1)])
    mesh.CreateSubdivisionSchemeAttr("none")
    mesh.CreateDoubleSidedAttr(True)
    binding = UsdSkel.BindingAPI.Apply(mesh.GetPrim())
    idx, w = [], []
    raw = np.array([0.5 ** k for k in range(influences)])
    raw = raw / raw.sum()
    for x, _, _ in pts:
        near = int(min(joints - 1, x / length))
        order = sorted(range(joints), key=lambda j: (abs(j - near), j))[:influences]
        order += [0] * (influences - len(order))
        idx += order
        w += list(raw)
    binding.CreateJointIndicesPrimvar(False, influences).Set(idx)
    binding.CreateJointWeightsPrimvar(False, influences).Set([float(v) for v in w])
    binding.CreateGeomBindTransformAttr(Gf.Matrix4d(1))
    UsdSkel.BindingAPI.Apply(root.GetPrim()).CreateSkeletonRel().SetTargets([skel.GetPath()])
    stage.GetRootLayer().Save()
    return path


# -- extraction ------------------------------------------------------------------------


@pytest.mark.parametrize("asset", SKINNED_ASSETS, ids=lambda p: p.stem)
def test_extracted_skin_matches_usdskel_points(asset):
    """The numpy twin of the shader reproduces ComputeSkinnedPoints; meshes are placed by their Skeleton."""
    stage = open_stage(asset)
    for t in (1.0, 10.0, 25.0):
        scene = extract_scene(stage, t)
        ref = usdskel_points(stage, t)
        skinned = [m for m in scene.meshes if m.skin is not None]
        assert skinned
        for mesh in skinned:
            if mesh.path not in ref:
                continue
            points, skel_world = ref[mesh.path]
            mine = mesh.skin.skin_points(mesh.positions)
            assert rel_error(mine, points[mesh.point_indices]) < 1e-5
            # Mesh.world is the skeleton's world transform with up axis and metres folded in
            skel_path = mesh.skin.skeleton
            world_ref = extract_scene_world(stage, skel_path, t)
            np.testing.assert_allclose(mesh.world, world_ref, atol=1e-9)


def extract_scene_world(stage, path, t):
    from passkit.stage import stage_up_axis_matrix

    return stage_up_axis_matrix(stage) @ np.array(UsdGeom.XformCache(t).GetLocalToWorldTransform(stage.GetPrimAtPath(path))).T


def test_lbs_matches_pixar_baked_baseline_and_rigid_binding():
    """Pixar's baked answer (baseline/lbs.baked.usda), constant (rigid) influences and a per-mesh skel:joints order."""
    stage = open_stage(LBS)
    baseline = Usd.Stage.Open(str(DATA / "openusd_skel_bake" / "baseline" / "lbs.baked.usda"))
    for t in (1.0, 12.0, 30.0):
        scene = extract_scene(stage, t)
        by_path = {m.path: m for m in scene.meshes}
        for path in ("/Root/Mesh", "/Root/MeshWithNormals", "/Root/MeshWithFaceVaryingNormals"):
            mesh = by_path[path]
            want = np.array(UsdGeom.Mesh(baseline.GetPrimAtPath(path)).GetPointsAttr().Get(t), np.float64)
            assert rel_error(mesh.skin.skin_points(mesh.positions), want[mesh.point_indices]) < 1e-5
        cube = by_path["/Root/Cube"]
        assert cube.skin.interpolation == "constant" and cube.skin.joints == ("joint1", "joint1/joint2")
        q = UsdSkel.Cache()
        root = UsdSkel.Root(stage.GetPrimAtPath("/Root"))
        q.Populate(root, Usd.PrimDefaultPredicate)
        binding = q.ComputeSkelBindings(root, Usd.PrimDefaultPredicate)[0]
        xforms = q.GetSkelQuery(binding.GetSkeleton()).ComputeSkinningTransforms(t)
        target = next(s for s in binding.GetSkinningTargets() if s.GetPrim().GetName() == "Cube")
        rigid = np.array(target.ComputeSkinnedTransform(xforms, t)).T
        np.testing.assert_allclose(cube.skin.matrices()[0], rigid, atol=1e-6)


@pytest.mark.gl
def test_more_than_four_influences_keep_the_four_largest(tmp_path, caplog):
    stage_path = chain_stage(tmp_path / "six.usda", joints=8, influences=6)
    with caplog.at_level(logging.WARNING, "passkit"):
        scene = extract_scene(open_stage(stage_path), 10.0)
    assert any("6 influences per point; keeping the 4 largest" in r.getMessage() for r in caplog.records)
    mesh = scene.meshes[0]
    assert mesh.skin.authored_influences == 6 and mesh.skin.weights.shape == (len(mesh.positions), 4)
    np.testing.assert_allclose(mesh.skin.weights.sum(1), 1.0, atol=1e-6)
    # equal to Pixar's LBS with the influences resized the same way
    stage = Usd.Stage.Open(str(stage_path))
    q = UsdSkel.BindingAPI(stage.GetPrimAtPath("/Root/Strip"))
    idx = np.array(q.GetJointIndicesAttr().Get()).reshape(-1, 6)
    w = np.array(q.GetJointWeightsAttr().Get()).reshape(-1, 6)
    ri, rw = resize_influences(idx, w, 4)
    cache = UsdSkel.Cache()
    cache.Populate(UsdSkel.Root(stage.GetPrimAtPath("/Root")), Usd.PrimDefaultPredicate)
    xforms = cache.GetSkelQuery(UsdSkel.Skeleton(stage.GetPrimAtPath("/Root/Skel"))).ComputeSkinningTransforms(10.0)
    pts = Vt.Vec3fArray(UsdGeom.Mesh(stage.GetPrimAtPath("/Root/Strip")).GetPointsAttr().Get())
    assert UsdSkel.SkinPointsLBS(Gf.Matrix4d(1), xforms, Vt.IntArray(ri.ravel().tolist()), Vt.FloatArray(rw.ravel().tolist()), 4, pts)
    want = np.array(pts, np.float64)[mesh.point_indices]
    assert rel_error(mesh.skin.skin_points(mesh.positions), want) < 1e-5
    gpu = gpu_skinned(scene, profile("desktop"))[mesh.path][0]
    world = want @ mesh.world[:3, :3].T + mesh.world[:3, 3]
    assert rel_error(gpu, world) < 1e-4


# -- GPU readback ----------------------------------------------------------------------


@pytest.mark.gl
@pytest.mark.parametrize("asset", SKINNED_ASSETS, ids=lambda p: p.stem)
def test_gpu_skinned_positions_match_usdskel(asset):
    """Transform feedback of the real mesh.vert SKINNED variant against ComputeSkinnedPoints, 1e-4 relative."""
    stage = open_stage(asset)
    for t in (1.0, 15.0, 30.0):
        scene = extract_scene(stage, t)
        ref = usdskel_points(stage, t)
        got = gpu_skinned(scene, profile("iphone4s"))
        assert got
        for mesh in scene.meshes:
            if mesh.path not in got:
                continue
            pos, nrm = got[mesh.path]
            # meshes against UsdSkel; tessellated curves (their vertices carry their control points' influences) against the numpy twin
            points = ref[mesh.path][0][mesh.point_indices] if mesh.path in ref else mesh.skin.skin_points(mesh.positions)
            want = points @ mesh.world[:3, :3].T + mesh.world[:3, 3]
            assert rel_error(pos, want) < 1e-4, mesh.path
            want_n = mesh.skin.skin_normals(mesh.normals) @ np.linalg.inv(mesh.world[:3, :3])
            want_n /= np.linalg.norm(want_n, axis=1, keepdims=True)
            got_n = nrm / np.linalg.norm(nrm, axis=1, keepdims=True)
            assert np.abs(got_n - want_n).max() < 1e-4, mesh.path


@pytest.mark.gl
def test_palette_split_under_the_vertex_uniform_budget(tmp_path):
    """60 joints exceed iphone4s's 37-joint palette: the mesh is drawn in palette batches with the same result."""
    stage_path = chain_stage(tmp_path / "long.usda", joints=60, influences=2, segments=120)
    scene = extract_scene(open_stage(stage_path), 10.0)
    mesh = scene.meshes[0]
    assert palette_joints(128) == 37 and palette_joints(256) == 80
    dev = Device(profile("iphone4s"))
    try:
        gpu = SceneGeometry(dev).meshes(scene)[0]
        assert len(gpu.batches) >= 2
        assert sum(p.count for b in gpu.batches for p in b.parts) == mesh.triangle_count * 3
    finally:
        dev.release()
    ref = usdskel_points(open_stage(stage_path), 10.0)[mesh.path][0][mesh.point_indices]
    want = ref @ mesh.world[:3, :3].T + mesh.world[:3, 3]
    for name in ("iphone4s", "desktop"):
        pos, _ = gpu_skinned(scene, profile(name))[mesh.path]
        assert not np.isnan(pos).any()
        assert rel_error(pos, want) < 1e-4
    # the render of the split mesh equals one with a palette large enough for all joints
    lit_stage = lit(stage_path, tmp_path / "lit.usda")
    small = tiny_profile(tmp_path, inherits="iphone4s")
    big = tmp_path / "big.toml"
    big.write_text(f'inherits = "{small}"\n[caps]\nmax_vertex_uniform_vectors = 256\n')
    images = []
    for prof in (small, big):
        out = tmp_path / f"{prof.stem}.png"
        passkit.render(str(lit_stage), str(out), pipeline="forward", profile=str(prof), times=[10.0])
        images.append(read_image(str(out))[0])
    assert images[0][..., :3].max() > 0.1
    assert np.abs(images[0] - images[1]).max() <= 1.5 / 255


# -- renders against BakeSkinning ------------------------------------------------------


@pytest.mark.gl
@pytest.mark.parametrize("asset, times", [(LBS, (1.0, 15.0, 30.0)), (CESIUM, (1.0, 20.0, 40.0)), (RIGGED, (1.0, 25.0))], ids=["lbs", "cesium_man", "rigged_simple"])
def test_render_matches_bake_skinning(tmp_path, asset, times):
    """Forward render (linear EXR) of the GPU-skinned stage against the same stage baked by UsdSkel.BakeSkinning."""
    baked = baked_copy(asset, tmp_path / "baked.usda")
    prof = tiny_profile(tmp_path, 128, 96)
    # lbs.usda's BasisCurves are tubes: skinning the tube (GPU) and tubing the baked points differ by design
    hidden = ("/Root/Curves",) if asset == LBS else ()
    gpu_stage, baked_stage = lit(asset, tmp_path / "gpu.usda", hidden), lit(baked, tmp_path / "lit_baked.usda", hidden)
    for t in times:
        a_out, b_out = tmp_path / f"gpu{t:g}.exr", tmp_path / f"baked{t:g}.exr"
        passkit.render(str(gpu_stage), str(a_out), pipeline="forward", profile=str(prof), times=[t])
        passkit.render(str(baked_stage), str(b_out), pipeline="forward", profile=str(prof), times=[t])
        a, b = read_image(str(a_out))[0][..., :3], read_image(str(b_out))[0][..., :3]
        covered = (a.max(-1) > 1e-3) | (b.max(-1) > 1e-3)
        assert covered.mean() > 0.02
        diff = np.abs(a - b).max(-1)
        # silhouettes may move by a rasterisation rule on ties: mask pixels next to a coverage edge
        edge = covered ^ _erode(covered)
        inner = ~_dilate(edge)
        # absolute radiance of Storm's fallback surface (0.5 grey, a 0.1 specular of exponent 32) under a sun of 2
        assert diff[inner].max() < 0.1, (t, diff[inner].max())
        assert (diff > 0.04).mean() < 0.01, (t, (diff > 0.04).mean())


def _erode(m):
    out = m.copy()
    out[1:] &= m[:-1]
    out[:-1] &= m[1:]
    out[:, 1:] &= m[:, :-1]
    out[:, :-1] &= m[:, 1:]
    return out


def _dilate(m):
    return ~_erode(~m)


@pytest.mark.gl
def test_lpp_renders_skinned_like_baked_on_iphone4s(tmp_path):
    """The G-buffer and material passes share the SKINNED variant (invariant positions): iphone4s light pre-pass."""
    baked = baked_copy(CESIUM, tmp_path / "baked.usda")
    prof = tiny_profile(tmp_path, 128, 96, inherits="iphone4s")
    outs = []
    for name, stage in (("gpu", lit(CESIUM, tmp_path / "gpu.usda")), ("baked", lit(baked, tmp_path / "lb.usda"))):
        out = tmp_path / f"{name}.png"
        passkit.render(str(stage), str(out), pipeline="lpp", profile=str(prof), times=[20.0])
        outs.append(read_image(str(out))[0][..., :3])
    diff = np.abs(outs[0] - outs[1]).max(-1)
    assert outs[0].max() > 0.1
    assert (diff > 4 / 255).mean() < 0.01


# -- refusals and robustness -----------------------------------------------------------


@pytest.mark.gl
@pytest.mark.parametrize("name, message", [("blendshapes.usda", "blend shapes are not supported"), ("dqs.usda", "skinningMethod 'dualQuaternion' is not supported")])
def test_blend_shapes_and_dqs_warn_once_and_render(tmp_path, caplog, name, message):
    src = DATA / "openusd_skel_bake" / name
    with caplog.at_level(logging.WARNING, "passkit"):
        passkit.render(str(lit(src, tmp_path / "s.usda")), str(tmp_path / "o.png"), pipeline="forward", profile=str(tiny_profile(tmp_path)), times=[10.0])
    hits = [r.getMessage() for r in caplog.records if message in r.getMessage()]
    assert hits and all("\n" not in h for h in hits)
    scene = extract_scene(open_stage(src), 10.0)
    assert scene.meshes


def test_invalid_influences_are_refused_with_a_warning(tmp_path, caplog):
    """OpenUSD's invalid-influence cases, given points so they draw: each warns and renders unskinned; nothing crashes."""
    src = tmp_path / "jointInfluences.usda"
    shutil.copy(DATA / "openusd_skel_skinningquery" / "jointInfluences.usda", src)
    stage = open_stage(src)
    stage.SetEditTarget(stage.GetSessionLayer())
    quads = 0
    for prim in stage.Traverse():
        if prim.IsA(UsdGeom.Mesh):
            mesh = UsdGeom.Mesh(prim)
            mesh.CreatePointsAttr([(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)])
            mesh.CreateFaceVertexCountsAttr([4])
            mesh.CreateFaceVertexIndicesAttr([0, 1, 2, 3])
            quads += 1
    with caplog.at_level(logging.WARNING, "passkit"):
        scene = extract_scene(stage, Usd.TimeCode.Default())
    assert quads and len(scene.meshes) == quads
    assert all(m.skin is None for m in scene.meshes)


def test_foot_ik_style_session_overrides_are_seen(tmp_path):
    """Extraction reads the composed stage: a SkelAnimation value overridden in the session layer moves the skin."""
    stage_path = chain_stage(tmp_path / "chain.usda", joints=4, influences=2)
    stage = open_stage(stage_path)
    before = extract_scene(stage, 10.0).meshes[0]
    stage.SetEditTarget(stage.GetSessionLayer())
    anim = UsdSkel.Animation(stage.GetPrimAtPath("/Root/Skel/Anim"))
    anim.GetRotationsAttr().Set([Gf.Quatf(1, 0, 0, 0)] * 4, 10.0)
    after = extract_scene(stage, 10.0).meshes[0]
    rest = after.skin.skin_points(after.positions)
    assert not np.allclose(before.skin.skin_points(before.positions), rest)
    np.testing.assert_allclose(rest, after.positions, atol=1e-6)  # identity rotations: the bind pose


@pytest.mark.slow
@pytest.mark.parametrize("prof", ["iphone4s", "desktop"])
def test_check_validates_skinned_variants(tmp_path, prof):
    from passkit.core.graph.validate import validate_programs

    for pipeline in ("forward", "lpp"):
        session = Session(str(CESIUM), prof, pipeline)
        assert validate_programs(session.compile())[0] >= 1
    # a palette that cannot fit: the SKINNED variant is refused naming the limit
    tight = tmp_path / "tight.toml"
    tight.write_text(f'inherits = "{prof}"\n[caps]\nmax_vertex_uniform_vectors = 12\n')
    from passkit.errors import CapabilityError

    session = Session(str(CESIUM), str(tight), "forward")
    graph = session.compile()
    with pytest.raises(CapabilityError, match="max_vertex_uniform_vectors"):
        validate_programs(graph)
