"""What the polygon triangulation costs: iphone_demo extraction before and after, and earcut per concave face.

    python benchmarks/triangulate_bench.py              # full: 40 rounds
    python benchmarks/triangulate_bench.py --quick      # CI: 2 rounds

Writes ``<out>/triangulate_bench.json`` and ``<out>/triangulate_bench.md``.

* **Extraction**: ``extract_scene`` of ``stages/iphone_demo.usda`` (41,852 triangles, all
  faces convex) with ``passkit.triangulate`` and with the rule it replaced (the
  fan from every face's first corner, no checks), alternating in one process; medians
  of the thread's CPU time (``time.thread_time``: what other processes on a shared
  machine disturb least) and of wall time, and their ratios. Both must give the same triangles, and the script checks they do.
* **Per face**: ``triangulate`` of 2,000 faces of one shape: convex hexagons (fan path),
  L-shaped hexagons and 24-corner combs (both concave, earcut); per-face CPU
  microseconds and the earcut faces' cost above the fan's.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

import passkit.meshes as mesh_module
from passkit.core.scene.extract import extract_scene
from passkit.triangulate import triangulate
from passkit.core.scene.stage_file import open_stage

sys.path.insert(0, str(Path(__file__).parent))
from report import write_results  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SEED = ROOT / "stages" / "iphone_demo.usda"
FACES = 2000


def fan_only(points, counts, indices, *, left_handed=False, holes=None, where="", warn=None):
    """The previous rule, kept here as the baseline: fan every face with >= 3 corners from its first corner."""
    keep = counts >= 3
    if holes is not None and len(holes):
        h = np.asarray(holes, np.int64)
        keep[h[(h >= 0) & (h < len(counts))]] = False
    starts = np.cumsum(counts) - counts
    ntri = np.where(keep, counts - 2, 0)
    tri_face = np.repeat(np.arange(len(counts)), ntri)
    first = np.cumsum(ntri) - ntri
    k = np.arange(len(tri_face)) - np.repeat(first, ntri) + 1
    s = starts[tri_face]
    tris = np.stack([s, s + k, s + k + 1], axis=1)
    return (tris[:, [0, 2, 1]] if left_handed else tris), tri_face


def extraction(rounds: int) -> dict:
    stage = open_stage(SEED)
    wall: dict[str, list[float]] = {"before": [], "after": []}
    cpu: dict[str, list[float]] = {"before": [], "after": []}
    scenes = {}
    try:
        for _ in range(rounds + 1):  # the first round warms caches and is not counted
            for name, fn in (("before", fan_only), ("after", triangulate)):
                mesh_module.triangulate = fn
                t0, c0 = time.perf_counter(), time.thread_time()
                scenes[name] = extract_scene(stage)
                cpu[name].append((time.thread_time() - c0) * 1e3)
                wall[name].append((time.perf_counter() - t0) * 1e3)
    finally:
        mesh_module.triangulate = triangulate
    for a, b in zip(scenes["before"].meshes, scenes["after"].meshes, strict=True):
        for pa, pb in zip(a.parts, b.parts, strict=True):
            if not np.array_equal(pa.indices, pb.indices):
                raise SystemExit(f"{a.path}: the triangulation changed a convex mesh")
    out = {"triangles": scenes["after"].triangle_count}
    for label, samples in (("wall", wall), ("cpu", cpu)):
        before, after = (statistics.median(samples[k][1:]) for k in ("before", "after"))
        out[label] = {"before_ms": before, "after_ms": after, "ratio": after / before}
    return out


def shape_mesh(outline: np.ndarray, faces: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``faces`` copies of a 2D outline side by side on z = 0."""
    n = len(outline)
    offsets = np.arange(faces)[:, None] * np.array([np.ptp(outline[:, 0]) * 1.5, 0.0])
    xy = (outline[None] + offsets[:, None]).reshape(-1, 2)
    return np.c_[xy, np.zeros(len(xy))], np.full(faces, n), np.arange(faces * n)


def outlines() -> dict[str, np.ndarray]:
    t = np.linspace(0, 2 * np.pi, 7)[:-1]
    comb = [(0.0, 0.0), (2.3, 0.0)]
    for i in range(5, -1, -1):  # 6 teeth: 24 corners
        comb += [(0.4 * i + 0.3, 2.0), (0.4 * i, 2.0)] + ([(0.4 * i, 0.3), (0.4 * i - 0.1, 0.3)] if i else [])
    return {
        "convex hexagon": np.c_[np.cos(t), np.sin(t)],
        "L hexagon": np.array([(2, 0), (2, 1), (1, 1), (1, 2), (0, 2), (0, 0)], np.float64),
        "24-corner comb": np.array(comb),
    }


def per_face(rounds: int) -> dict:
    out = {}
    for name, outline in outlines().items():
        points, counts, indices = shape_mesh(outline, FACES)
        triangulate(points, counts, indices)
        samples = []
        for _ in range(max(rounds // 4, 1)):
            t0 = time.thread_time()
            triangulate(points, counts, indices)
            samples.append(time.thread_time() - t0)
        out[name] = {"corners": len(outline), "us_per_face": statistics.median(samples) / FACES * 1e6}
    fan = out["convex hexagon"]["us_per_face"]
    for name in ("L hexagon", "24-corner comb"):
        out[name]["earcut_us_per_face"] = out[name]["us_per_face"] - fan
    return out


def markdown(results: dict) -> str:
    e = results["extraction"]
    out = [
        f"# Polygon triangulation cost ({results['rounds']} rounds)",
        "",
        f"iphone_demo extraction ({e['triangles']:,} triangles), medians:",
        "",
        "| clock | before (fan only) ms | after ms | after / before |",
        "|---|---|---|---|",
        *(f"| {k} | {e[k]['before_ms']:.2f} | {e[k]['after_ms']:.2f} | {e[k]['ratio']:.3f} |" for k in ("cpu", "wall")),
        "",
        f"| {FACES:,} faces of | corners | CPU us per face | earcut us per face (above the fan) |",
        "|---|---|---|---|",
    ]
    for name, r in results["per_face"].items():
        extra = f"{r['earcut_us_per_face']:.2f}" if "earcut_us_per_face" in r else "- (fan)"
        out.append(f"| {name} | {r['corners']} | {r['us_per_face']:.2f} | {extra} |")
    return "\n".join(out) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=40)
    ap.add_argument("--quick", action="store_true", help="2 rounds (CI)")
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results")
    args = ap.parse_args(argv)
    rounds = 2 if args.quick else args.rounds
    results = {"rounds": rounds, "extraction": extraction(rounds), "per_face": per_face(rounds)}
    write_results(args.out, "triangulate_bench", results, markdown)
    return 0


if __name__ == "__main__":
    sys.exit(main())
