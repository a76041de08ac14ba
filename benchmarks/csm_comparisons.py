"""The shadow comparisons of "Light Pre Pass Renderer on iPhone", measured in one run.

    python benchmarks/csm_comparisons.py            # full: 50 frames per variant
    python benchmarks/csm_comparisons.py --quick    # CI: 2 frames per variant

Shadow cost = ``csm.shadowmap`` + ``csm.mask`` + ``csm.blur`` per-pass ms (finish
timing), and its share of the frame, for: 4 cascades with and without blur,
the basic shadow map (1 cascade) with and without blur, hardware vs shader
compare, and shadows off. Scene: ``stages/iphone_demo.usda`` when it exists,
else ``stages/lights_30.usda``; profile ``iphone4s`` (4 x 256^2 cascades).
Writes ``<out>/csm_comparisons.{json,md}``.
"""

from __future__ import annotations

import sys
from pathlib import Path

from passkit.core.bench import bench

sys.path.insert(0, str(Path(__file__).parent))
import report  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SHADOW_PASSES = ("csm.shadowmap", "csm.mask", "csm.blur")

VARIANTS = {
    "4 cascades, blur": {},
    "4 cascades, no blur": {"csm.blur": "false"},
    "basic, blur": {"csm.cascades": "1"},
    "basic, no blur": {"csm.cascades": "1", "csm.blur": "false"},
    "4 cascades, hardware compare": {"csm.compare": "hardware", "csm.blur": "false"},
    "4 cascades, shader compare": {"csm.compare": "shader", "csm.blur": "false"},
    "shadows off": {"csm.enable": "false"},
}


def scene_path() -> Path:
    seed = ROOT / "stages" / "iphone_demo.usda"
    return seed if seed.exists() else ROOT / "stages" / "lights_30.usda"


def shadow_ms(res: dict) -> float:
    return sum(res["passes_ms"].get(p, 0.0) for p in SHADOW_PASSES)


def run(frames: int, warmup: int, profile: str = "iphone4s", log=print) -> dict:
    scene = scene_path()
    out = {"frames": frames, "profile": profile, "scene": scene.name, "variants": {}}
    log(f"passkit shadow comparisons: {scene.name}, {frames} frames per variant, profile {profile}")
    for label, settings in VARIANTS.items():
        res = bench(str(scene), profile=profile, pipeline="lpp", frames=frames, warmup=warmup, overrides=settings)
        res["shadow_ms"] = shadow_ms(res)
        out["variants"][label] = res
        log(f"  {label:30} shadow {res['shadow_ms']:6.2f} ms  frame {res['frame_ms']:7.2f} ms")
    return out


def markdown(results: dict) -> str:
    v = results["variants"]
    base = v["4 cascades, blur"]
    lines = [
        f"# Shadow comparisons ({results['scene']}, {results['frames']} frames per variant, profile {results['profile']})",
        "",
        f"Renderer: {base['renderer']}. Shadow ms = csm.shadowmap + csm.mask + csm.blur (finish timing, medians); "
        "share = shadow ms / sum of all passes' ms.",
        "",
        "| variant | shadow map ms | mask ms | blur ms | shadow ms | share of frame | frame ms | shadow ms vs 4 cascades + blur |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for label, r in v.items():
        total = sum(r["passes_ms"].values())
        p = r["passes_ms"]
        lines.append(
            f"| {label} | {p.get('csm.shadowmap', 0):.2f} | {p.get('csm.mask', 0):.2f} | {p.get('csm.blur', 0):.2f} | "
            f"{r['shadow_ms']:.2f} | {r['shadow_ms'] / total:.0%} | {r['frame_ms']:.2f} | {r['shadow_ms'] / base['shadow_ms']:.2f} |"
        )
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    return report.main("csm_comparisons", __doc__, run, markdown, argv, frames=50)


if __name__ == "__main__":
    sys.exit(main())
