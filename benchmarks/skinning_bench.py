"""GPU skinning's cost per pass: a skinned stage against the same stage baked by UsdSkel.BakeSkinning.

    python benchmarks/skinning_bench.py              # full: 50 frames per variant
    python benchmarks/skinning_bench.py --quick      # CI: 2 frames per variant

Writes ``<out>/skinning_bench.json`` (every raw ``passkit.core.renderer.bench``
result) and ``<out>/skinning_bench.md`` (per-pass ms, skinned vs baked, and the
difference). The stage is ``tests/data/cesium_man/CesiumMan.usdz`` (19 joints,
3,273 points, 4 influences) with a sun and a dome, at time code 20; the baked
copy is the same stage flattened and baked (points per time sample), drawn
through the unskinned vertex path. Variants run one after the other in this
process: on a shared machine absolute numbers drift by 20-40% between runs, so
read the differences. ``--copies N`` tiles N characters (default 9) so the
vertex work is visible above the per-pass fixed costs.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

from pxr import Usd, UsdSkel

from passkit.core.bench import bench

sys.path.insert(0, str(Path(__file__).parent))
from report import write_results  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
ASSET = ROOT / "tests" / "data" / "cesium_man" / "CesiumMan.usdz"
TIME = 20.0
CASES = (("lpp", "iphone4s"), ("forward", "iphone4s"), ("lpp", "desktop"))


def _bake(src: Path, dst: Path) -> Path:
    stage = Usd.Stage.Open(str(src))
    baked = Usd.Stage.Open(stage.Flatten())
    if not UsdSkel.BakeSkinning(baked.Traverse()):
        raise SystemExit(f"{src}: UsdSkel.BakeSkinning failed")
    baked.Export(str(dst))
    return dst


def _wrapper(asset: Path, out: Path, copies: int, tcps: float) -> Path:
    side = max(1, round(copies ** 0.5))
    refs = "".join(
        f'def Xform "C{i}" (\n    references = @{asset.resolve()}@\n)\n{{\n    double3 xformOp:translate = ({(i % side) * 0.8:.2f}, 0, {-(i // side) * 0.8:.2f})\n'
        '    uniform token[] xformOpOrder = ["xformOp:translate"]\n}\n'
        for i in range(copies)
    )
    out.write_text(
        f"""#usda 1.0
(
    startTimeCode = {TIME}
    endTimeCode = {TIME}
    timeCodesPerSecond = {tcps}
    upAxis = "Y"
)
{refs}def DistantLight "Sun"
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
    return out


def run(frames: int, warmup: int, copies: int, work: Path, log=print) -> dict:
    tcps = Usd.Stage.Open(str(ASSET)).GetTimeCodesPerSecond()
    baked = _bake(ASSET, work / "baked.usda")
    stages = {"skinned": _wrapper(ASSET, work / "skinned_scene.usda", copies, tcps), "baked": _wrapper(baked, work / "baked_scene.usda", copies, tcps)}
    results: dict = {"frames": frames, "asset": str(ASSET.relative_to(ROOT)), "time": TIME, "copies": copies, "cases": []}
    log(f"passkit skinning bench: {frames} frames per variant, {copies} x CesiumMan at t = {TIME:g}")
    for pipeline, profile in CASES:
        case = {"pipeline": pipeline, "profile": profile}
        for kind, stage in stages.items():
            res = bench(str(stage), profile=profile, pipeline=pipeline, frames=frames, warmup=warmup)
            case[kind] = res
            log(f"  {pipeline:8} {profile:9} {kind:8} frame {res['frame_ms']:7.2f} ms  " + "  ".join(f"{k} {v:.2f}" for k, v in res["passes_ms"].items()))
        results["cases"].append(case)
    return results


def markdown(results: dict) -> str:
    out = [
        f"# GPU skinning cost per pass ({results['copies']} x CesiumMan, t = {results['time']:g}, {results['frames']} frames)",
        "",
        "| pipeline | profile | pass | skinned ms | baked ms | skinning ms |",
        "|---|---|---|---|---|---|",
    ]
    for case in results["cases"]:
        s, b = case["skinned"]["passes_ms"], case["baked"]["passes_ms"]
        for name in s:
            out.append(f"| {case['pipeline']} | {case['profile']} | {name} | {s[name]:.2f} | {b.get(name, float('nan')):.2f} | {s[name] - b.get(name, float('nan')):+.2f} |")
        out.append(
            f"| {case['pipeline']} | {case['profile']} | frame | {case['skinned']['frame_ms']:.2f} | {case['baked']['frame_ms']:.2f} | "
            f"{case['skinned']['frame_ms'] - case['baked']['frame_ms']:+.2f} |"
        )
    return "\n".join(out) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=50)
    ap.add_argument("--copies", type=int, default=9)
    ap.add_argument("--quick", action="store_true", help="2 frames per variant (CI)")
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results")
    args = ap.parse_args(argv)
    frames, warmup = (2, 1) if args.quick else (args.frames, 5)
    args.out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        results = run(frames, warmup, args.copies, Path(tmp))
    write_results(args.out, "skinning_bench", results, markdown)
    return 0


if __name__ == "__main__":
    sys.exit(main())
