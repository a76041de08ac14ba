"""A large stage of many meshes: 2 million triangles in 1,008 distinct meshes, a third of them outside the view.

    python benchmarks/many_mesh_bench.py            # full: 10 frames per variant, desktop
    python benchmarks/many_mesh_bench.py --quick    # CI: 2 frames, 72 meshes

The stage (written to a temporary folder as ``.usdc``, never committed) is a grid of
rocks: UV spheres of 1,984 triangles (32 segments, 31 interior rings), each with its own
random displacement, size and turn, so no two meshes share vertex data and nothing is
instanced; 1,008 of them (2,000,000 triangles with the two-triangle ground). Two thirds
stand in a 28 x 24 grid in front of the camera, wholly in view; the other third, a
28 x 12 grid, stands behind it. One shadowing sun shines toward the camera, so the
rocks behind it cast their shadows away from what it sees (the shadow map's per-cascade
caster culling drops them too). Under ``desktop`` (1280x720, lpp, four 1024\\ :sup:`2`
cascades), ``passkit.core.bench.bench`` times the frame with ``scene.frustum_culling``
on, off and on with ``scene.cull_back_faces`` (the rocks are closed and single-sided),
interleaved (A B C C B A) in one process, and the script records the meshes the frustum
test keeps, the visible triangles and the cost per visible triangle (frame ms / visible
triangles). Compare within one run.
"""

from __future__ import annotations

import statistics
import sys
import tempfile
from pathlib import Path

import numpy as np
from pxr import Gf, Usd, UsdGeom, UsdLux, Vt

sys.path.insert(0, str(Path(__file__).resolve().parent))
from report import main  # noqa: E402

from passkit.core.bench import bench  # noqa: E402

SEGMENTS, RINGS = 32, 31  # interior rings: 2 * 32 * 30 quad triangles + 2 * 32 at the poles = 1,984
FRONT, BEHIND = (28, 24), (28, 12)  # rocks in front of the camera (in view) and behind it
SPACING = 1.6  # metres between rock centres
#: label -> settings; the rocks are single-sided closed meshes, so culling their back faces removes no visible pixel
VARIANTS = {
    "culling on": {"scene.frustum_culling": True},
    "culling off": {"scene.frustum_culling": False},
    "culling on, back faces culled": {"scene.frustum_culling": True, "scene.cull_back_faces": True},
}


def rock(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Points and triangle indices of a displaced UV sphere of radius about 0.6 (poles on +-Y)."""
    theta = np.linspace(0, np.pi, RINGS + 2)[1:-1]
    phi = np.linspace(0, 2 * np.pi, SEGMENTS, endpoint=False)
    t, p = np.meshgrid(theta, phi, indexing="ij")
    ring = np.stack([np.sin(t) * np.cos(p), np.cos(t), -np.sin(t) * np.sin(p)], axis=-1).reshape(-1, 3)
    points = np.concatenate([[[0, 1, 0]], ring, [[0, -1, 0]]])
    points *= (0.6 * (1.0 + 0.15 * rng.standard_normal(len(points))))[:, None]
    at = lambda i, j: 1 + i * SEGMENTS + j % SEGMENTS  # noqa: E731
    bottom = len(points) - 1
    tris = []
    for j in range(SEGMENTS):
        tris.append((0, at(0, j), at(0, j + 1)))
        tris.append((bottom, at(RINGS - 1, j + 1), at(RINGS - 1, j)))
    for i in range(RINGS - 1):
        for j in range(SEGMENTS):
            tris.append((at(i, j), at(i + 1, j), at(i + 1, j + 1)))
            tris.append((at(i, j), at(i + 1, j + 1), at(i, j + 1)))
    return points.astype(np.float32), np.array(tris, np.int32)


def write_stage(path: Path, front=FRONT, behind=BEHIND) -> dict:
    """Write the stage; returns its counts."""
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    rng = np.random.default_rng(0)
    half = front[0] * SPACING / 2
    ground = UsdGeom.Mesh.Define(stage, "/Ground")
    r = half + 4
    ground.CreatePointsAttr([(-r, 0, 8 - 2 * r), (r, 0, 8 - 2 * r), (r, 0, 8), (-r, 0, 8)])
    ground.CreateFaceVertexCountsAttr([4])
    ground.CreateFaceVertexIndicesAttr([0, 3, 2, 1])
    ground.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    triangles, meshes = 2, 0
    # in front: z from 0 down to -(rows - 1) * SPACING; behind: beyond the camera at z = +12
    for label, (cols, rows), z0, sign in (("Front", front, 0.0, -1.0), ("Behind", behind, 16.0, 1.0)):
        for i in range(rows):
            for j in range(cols):
                points, tris = rock(rng)
                mesh = UsdGeom.Mesh.Define(stage, f"/{label}/R{i}_{j}")
                mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(points))
                mesh.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.full(len(tris), 3, np.int32)))
                mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(tris.reshape(-1)))
                mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
                x = (j - (cols - 1) / 2) * SPACING
                mesh.AddTranslateOp().Set(Gf.Vec3d(x, 0.5, z0 + sign * i * SPACING))
                mesh.AddRotateYOp().Set(float(rng.uniform(0, 360)))
                triangles += len(tris)
                meshes += 1
    sun = UsdLux.DistantLight.Define(stage, "/Sun")
    sun.CreateNormalizeAttr(True)  # colour = intensity (no solid-angle factor)
    sun.CreateIntensityAttr(1.5)
    sun.AddRotateXYZOp().Set(Gf.Vec3f(-50, 20, 0))  # from behind the camera, over the rocks behind it
    UsdLux.ShadowAPI.Apply(sun.GetPrim()).CreateShadowEnableAttr(True)
    cam = UsdGeom.Camera.Define(stage, "/Cam")
    cam.CreateFocalLengthAttr(16)
    cam.CreateHorizontalApertureAttr(36)
    cam.CreateVerticalApertureAttr(20.25)
    cam.CreateClippingRangeAttr(Gf.Vec2f(0.5, 200))
    depth = (front[1] - 1) * SPACING
    cam.AddTranslateOp().Set(Gf.Vec3d(0, 0.45 * half + 6, 10))
    cam.AddRotateXYZOp().Set(Gf.Vec3f(-32, 0, 0))
    stage.GetRootLayer().Save()
    return {"meshes": meshes, "triangles": triangles, "depth_m": depth}


def visible_counts(stage: Path, profile: str) -> tuple[int, int]:
    """(meshes the frustum test keeps, their triangles), with passkit's own extraction and test."""
    from passkit.core.renderer import Session
    from passkit.core.scene.culling import box_corners, outside_frustum

    session = Session(str(stage), profile, None, "/Cam")
    scene = session.scene_at(session.default_time())
    w, h = session.profile.backbuffer
    view_proj = scene.camera.projection(w / h) @ scene.camera.view
    boxes = np.array([m.world_bounds for m in scene.meshes]).reshape(-1, 2, 3)
    keep = ~outside_frustum(box_corners(boxes), view_proj)
    tris = [sum(len(p.indices) for p in m.parts) for m in scene.meshes]
    return int(keep.sum()), int(sum(t for t, k in zip(tris, keep) if k))


def run(frames: int, warmup: int) -> dict:
    quick = frames <= 2
    front, behind = ((8, 6), (8, 3)) if quick else (FRONT, BEHIND)
    profile = "desktop"
    out: dict = {"profile": profile, "variants": {}}
    with tempfile.TemporaryDirectory() as tmp:
        stage = Path(tmp) / "many_meshes.usdc"
        out.update(write_stage(stage, front, behind))
        out["visible_meshes"], out["visible_triangles"] = visible_counts(stage, profile)
        out["outside_meshes"] = out["meshes"] + 1 - out["visible_meshes"]  # + the ground
        rounds: dict[str, list[dict]] = {label: [] for label in VARIANTS}
        order = list(VARIANTS) + list(VARIANTS)[::-1]  # A B C C B A: drift falls on every variant alike
        for label in order:
            rounds[label].append(bench(str(stage), profile=profile, camera="/Cam", frames=frames, warmup=warmup, overrides=VARIANTS[label]))
    for label, results in rounds.items():
        frame_ms = statistics.median(r["frame_ms"] for r in results)
        names = results[0]["passes_ms"]
        out["variants"][label] = {
            "frame_ms": frame_ms,
            "frames_ms": [r["frame_ms"] for r in results],
            "cpu_ms": statistics.median(r["cpu_ms"] for r in results),
            "python_ms": statistics.median(r["python_ms"] for r in results),
            "passes_ms": {n: statistics.median(r["passes_ms"][n] for r in results) for n in names},
            "counters": results[0]["counters"],
            "us_per_visible_triangle": frame_ms * 1e3 / out["visible_triangles"],
        }
    base = out["variants"]["culling on"]["frame_ms"]
    for row in out["variants"].values():
        row["ratio_to_culling_on"] = row["frame_ms"] / base
    return out


def markdown(res: dict) -> str:
    lines = [
        f"# Many meshes: {res['triangles']:,} triangles in {res['meshes']:,} meshes under {res['profile']}",
        "",
        f"{res['visible_meshes']:,} meshes in view ({res['visible_triangles']:,} triangles), {res['outside_meshes']:,} outside it.",
        "",
        "| variant | frame ms | x culling on | us per visible triangle | CPU ms | Python ms |",
        "|---|---|---|---|---|---|",
    ]
    for label, row in res["variants"].items():
        lines.append(f"| {label} | {row['frame_ms']:.1f} | {row['ratio_to_culling_on']:.2f} | {row['us_per_visible_triangle']:.3f} | {row['cpu_ms']:.1f} | {row['python_ms']:.1f} |")
    lines += ["", "| pass | " + " | ".join(f"{label} ms" for label in res["variants"]) + " |", "|---|" + "---|" * len(res["variants"])]
    names = list(next(iter(res["variants"].values()))["passes_ms"])
    for name in names:
        lines.append(f"| {name} | " + " | ".join(f"{row['passes_ms'][name]:.1f}" for row in res["variants"].values()) + " |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    sys.exit(main("many_mesh_bench", __doc__, run, markdown, frames=10))
