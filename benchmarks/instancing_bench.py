"""What instancing costs: 10,000 instances of a 200-triangle prototype through a PointInstancer.

    python benchmarks/instancing_bench.py            # full: 20 frames per profile, 10,000 instances
    python benchmarks/instancing_bench.py --quick    # CI: 2 frames, 500 instances

Writes ``<out>/instancing_bench.json`` and ``<out>/instancing_bench.md``. The stage (written to a
temporary folder) is a 100 x 100 grid of a 200-triangle UV sphere (10 segments, 10 rings between the poles)
on a PointInstancer, each instance turned and scaled, lit by one shadowing sun and seen by
the default framing camera. Under ``desktop`` (``instancing``: one instanced draw per pass
and part), under ``desktop`` with ``instancing = false`` (the per-draw path, same GPU) and
under ``iphone4s`` (no instancing: one draw per visible copy, frustum-culled per copy),
``passkit.core.renderer.bench`` gives the median frame ms, per-pass ms and CPU ms of one
prepared frame, and the script divides by the instance count. Compare within a run.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np
from pxr import Gf, Usd, UsdGeom, UsdLux

sys.path.insert(0, str(Path(__file__).resolve().parent))
from report import main  # noqa: E402

from passkit.core.bench import bench  # noqa: E402

SEGMENTS, RINGS = 10, 12  # 10 interior rings: 2 * 10 * 9 quad triangles + 2 * 10 at the poles = 200


def uv_sphere() -> tuple[np.ndarray, list[int], list[int]]:
    """Points, face counts and indices of a 200-triangle UV sphere of radius 1 (poles on +-Y)."""
    theta = np.linspace(0, np.pi, RINGS)[1:-1]
    phi = np.linspace(0, 2 * np.pi, SEGMENTS, endpoint=False)
    t, p = np.meshgrid(theta, phi, indexing="ij")
    ring = np.stack([np.sin(t) * np.cos(p), np.cos(t), -np.sin(t) * np.sin(p)], axis=-1).reshape(-1, 3)
    points = np.concatenate([[[0, 1, 0]], ring, [[0, -1, 0]]])
    bottom, counts, indices = len(points) - 1, [], []
    at = lambda i, j: 1 + i * SEGMENTS + j % SEGMENTS  # noqa: E731
    for j in range(SEGMENTS):
        counts.append(3)
        indices += [0, at(0, j), at(0, j + 1)]
    for i in range(RINGS - 3):
        for j in range(SEGMENTS):
            counts.append(4)
            indices += [at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1)]
    for j in range(SEGMENTS):
        counts.append(3)
        indices += [bottom, at(RINGS - 3, j + 1), at(RINGS - 3, j)]
    return points, counts, indices


def write_stage(path: Path, instances: int) -> None:
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    side = int(np.ceil(np.sqrt(instances)))
    ground = UsdGeom.Mesh.Define(stage, "/Ground")
    r = side * 0.6
    ground.CreatePointsAttr([(-r, 0, -r), (r, 0, -r), (r, 0, r), (-r, 0, r)])
    ground.CreateFaceVertexCountsAttr([4])
    ground.CreateFaceVertexIndicesAttr([0, 3, 2, 1])
    ground.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    pi = UsdGeom.PointInstancer.Define(stage, "/Rocks")
    proto = UsdGeom.Mesh.Define(stage, "/Rocks/Protos/Rock")
    points, counts, indices = uv_sphere()
    proto.CreatePointsAttr([Gf.Vec3f(*p) for p in points])
    proto.CreateFaceVertexCountsAttr(counts)
    proto.CreateFaceVertexIndicesAttr(indices)
    proto.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    pi.CreatePrototypesRel().SetTargets([proto.GetPath()])
    rng = np.random.default_rng(0)
    grid = np.stack(np.meshgrid(np.arange(side), np.arange(side)), -1).reshape(-1, 2)[:instances]
    xz = (grid - side / 2 + 0.5) * 1.2
    pi.CreateProtoIndicesAttr([0] * instances)
    pi.CreatePositionsAttr([Gf.Vec3f(float(x), 0.3, float(z)) for x, z in xz])
    quats = rng.normal(size=(instances, 4))
    quats /= np.linalg.norm(quats, axis=1, keepdims=True)
    pi.CreateOrientationsAttr([Gf.Quath(*map(float, q)) for q in quats])
    pi.CreateScalesAttr([Gf.Vec3f(*map(float, s)) for s in rng.uniform(0.25, 0.45, (instances, 3))])
    sun = UsdLux.DistantLight.Define(stage, "/Sun")
    sun.CreateNormalizeAttr(True)  # colour = intensity (no solid-angle factor)
    sun.CreateIntensityAttr(1.5)
    sun.AddRotateXYZOp().Set(Gf.Vec3f(-50, 30, 0))
    UsdLux.ShadowAPI.Apply(sun.GetPrim()).CreateShadowEnableAttr(True)
    stage.GetRootLayer().Save()


def run(frames: int, warmup: int) -> dict:
    instances = 500 if frames <= 2 else 10_000
    out: dict = {"instances": instances, "prototype_triangles": 200, "profiles": {}}
    with tempfile.TemporaryDirectory() as tmp:
        stage = Path(tmp) / "instances.usda"
        write_stage(stage, instances)
        no_instancing = Path(tmp) / "desktop_no_instancing.toml"
        no_instancing.write_text('inherits = "desktop"\nname = "desktop_no_instancing"\n[caps]\ninstancing = false\n')
        for label, profile in (("desktop", "desktop"), ("desktop, instancing off", str(no_instancing)), ("iphone4s", "iphone4s")):
            res = bench(str(stage), profile=profile, frames=frames, warmup=warmup)
            out["profiles"][label] = {
                "frame_ms": res["frame_ms"],
                "ms_per_instance": res["frame_ms"] / instances,
                "cpu_ms": res["cpu_ms"],
                "python_ms": res["python_ms"],
                "triangles": res["triangles"],
                "passes_ms": res["passes_ms"],
            }
    base = out["profiles"]["desktop"]["frame_ms"]
    for row in out["profiles"].values():
        row["ratio_to_desktop_instanced"] = row["frame_ms"] / base
    return out


def markdown(res: dict) -> str:
    lines = [
        f"# Instancing: {res['instances']} instances of a {res['prototype_triangles']}-triangle prototype",
        "",
        "| profile | frame ms | us per instance | CPU ms | Python ms | x desktop instanced |",
        "|---|---|---|---|---|---|",
    ]
    for label, row in res["profiles"].items():
        lines.append(f"| {label} | {row['frame_ms']:.1f} | {row['ms_per_instance'] * 1e3:.2f} | {row['cpu_ms']:.1f} | {row['python_ms']:.1f} | {row['ratio_to_desktop_instanced']:.2f} |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    sys.exit(main("instancing_bench", __doc__, run, markdown, frames=20))
