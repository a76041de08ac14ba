"""HDR post-processing: combined vs separate post passes, and the post share of the frame, in one run.

    python benchmarks/post_comparison.py              # full: 30 frames per variant
    python benchmarks/post_comparison.py --quick      # CI: 2 frames per variant

Writes ``<out>/post_comparison.json`` (every raw ``passkit.core.renderer.bench``
result) and ``<out>/post_comparison.md``. Variants run one after the other in
this process (absolute numbers drift 20-40% between runs on a shared machine;
compare within one run).

Variants, ``lpp`` under ``iphone4s`` (360x300 internal, 480x320 back buffer):

* ``post.combined`` true vs false on ``stages/basic.usda`` and ``stages/lights_30.usda``;
* ``post.grade = backbuffer`` (combined: the four texels under each back-buffer pixel graded) on
  ``basic`` beside the default, ``internal`` (each internal texel graded once, then upsampled);
* bloom blur taps ``nearest`` vs ``bilinear`` (the bilinear-tap trick), and bloom off;
* the ``iphone4`` fallback (rgba8 range-encoded targets), combined.

"post ms" is the sum of the ``post.*`` per-pass medians (finish-and-clock timing);
"post share" is post ms over the sum of every pass's median in the same loop.
"""

from __future__ import annotations

import sys
from pathlib import Path

from passkit.core.bench import bench

sys.path.insert(0, str(Path(__file__).parent))
import report  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
STAGES = ROOT / "stages"


def post_ms(res: dict) -> float:
    return sum(ms for name, ms in res["passes_ms"].items() if name.startswith("post."))


def post_share(res: dict) -> float:
    total = sum(res["passes_ms"].values())
    return post_ms(res) / total if total > 0 else float("nan")


def run(frames: int, warmup: int, log=print) -> dict:
    results: dict = {"frames": frames, "variants": {}}

    def measure(label: str, stage: str, profile: str = "iphone4s", **settings) -> dict:
        res = bench(str(STAGES / stage), profile=profile, pipeline="lpp", frames=frames, warmup=warmup, overrides=settings)
        res["post_ms"] = post_ms(res)
        res["post_share"] = post_share(res)
        results["variants"][label] = res
        log(f"  {label:36} frame {res['frame_ms']:7.2f} ms  post {res['post_ms']:6.2f} ms  share {100 * res['post_share']:5.1f} %")
        return res

    log(f"passkit post comparison: {frames} frames per variant")
    for stage in ("basic.usda", "lights_30.usda"):
        stem = stage.split(".")[0]
        for combined in ("true", "false"):
            measure(f"{stem} combined={combined}", stage, **{"post.combined": combined})
    measure("basic grade=backbuffer", "basic.usda", **{"post.grade": "backbuffer"})
    for filt in ("nearest", "bilinear"):
        measure(f"basic bloom.filter={filt}", "basic.usda", **{"post.bloom.filter": filt})
    measure("basic bloom off", "basic.usda", **{"post.bloom.intensity": "0"})
    measure("basic iphone4 combined=true", "basic.usda", profile="iphone4")
    return results


def markdown(results: dict) -> str:
    v = results["variants"]
    first = next(iter(v.values()))
    out = [
        f"# HDR post-processing: combined vs separate ({results['frames']} frames per variant)",
        "",
        f"Renderer: {first['renderer']}; pipeline `lpp`, profile `iphone4s` unless noted (360x300 internal, 480x320 back buffer).",
        "Per-pass times are medians with finish-and-clock timing; frame ms is the unsynchronised median.",
        "",
        "| variant | frame ms | post ms | post share | post.bloom | post.bloom_add | post.tonemap | post.photofilter | post.present |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for label, r in v.items():
        p = r["passes_ms"]
        cells = " | ".join(f"{p[n]:.2f}" if n in p else "-" for n in ("post.bloom", "post.bloom_add", "post.tonemap", "post.photofilter", "post.present"))
        out.append(f"| {label} | {r['frame_ms']:.2f} | {r['post_ms']:.2f} | {100 * r['post_share']:.1f} % | {cells} |")
    out += ["", "| stage | combined post ms | separate post ms | separate / combined |", "|---|---|---|---|"]
    for stem in ("basic", "lights_30"):
        a, b = v[f"{stem} combined=true"], v[f"{stem} combined=false"]
        out.append(f"| {stem} | {a['post_ms']:.2f} | {b['post_ms']:.2f} | {b['post_ms'] / a['post_ms']:.2f} |")
    return "\n".join(out) + "\n"


def main(argv=None) -> int:
    return report.main("post_comparison", __doc__, run, markdown, argv, frames=30)


if __name__ == "__main__":
    sys.exit(main())
