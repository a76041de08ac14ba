"""The comparisons of "Light Pre Pass Renderer on iPhone", measured in one run, as ratios.

    python benchmarks/lpp_comparisons.py              # full: 50 frames per variant
    python benchmarks/lpp_comparisons.py --quick      # CI: 2 frames per variant

Writes ``<out>/lpp_comparisons.json`` (every raw ``passkit.core.renderer.bench``
result) and ``<out>/lpp_comparisons.md`` (the tables). Variants run one after
the other in this process: on a shared machine absolute numbers drift by
20-40% between runs, so read the ratios.

Comparisons (``stages/lights_30.usda`` under ``iphone4s`` unless noted):

* G-buffer layout ``depth`` vs ``packed``;
* 8- vs 16-bit normals in the ``depth`` layout;
* stencil ``off`` / ``full`` / ``simple`` / ``silhouette``;
* falloff linear vs inverse-quadratic: ms and pixels shaded per point light;
* light scaling: ``stages/lights_{3,30,100,300}.usda``, ``lpp`` vs ``forward``.
"""

from __future__ import annotations

import sys
from pathlib import Path

from passkit.core.bench import bench

sys.path.insert(0, str(Path(__file__).parent))
import report  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
STAGES = ROOT / "stages"
SCENE = STAGES / "lights_30.usda"
LIGHT_COUNTS = (3, 30, 100, 300)


def run(frames: int, warmup: int, profile: str = "iphone4s", counts=LIGHT_COUNTS, log=print) -> dict:
    results: dict = {"frames": frames, "profile": profile, "variants": {}, "scaling": []}

    def measure(label: str, scene: Path, pipeline: str = "lpp", **settings) -> dict:
        res = bench(str(scene), profile=profile, pipeline=pipeline, frames=frames, warmup=warmup, overrides=settings)
        results["variants"][label] = res
        log(f"  {label:34} frame {res['frame_ms']:7.2f} ms  lights {res['passes_ms'].get('lpp.lights', float('nan')):7.2f} ms")
        return res

    log(f"passkit lpp comparisons: {frames} frames per variant, profile {profile}")
    for layout in ("depth", "packed"):
        measure(f"layout={layout}", SCENE, **{"lpp.gbuffer.layout": layout})
    for bits in (8, 16):
        measure(f"precision={bits}", SCENE, **{"lpp.gbuffer.layout": "depth", "lpp.gbuffer.precision": str(bits)})
    for mode in ("off", "full", "simple", "silhouette"):
        measure(f"stencil={mode}", SCENE, **{"lpp.stencil": mode})
    for falloff in ("linear", "inverse-quadratic"):
        measure(f"falloff={falloff}", SCENE, **{"lpp.falloff": falloff})
    for n in counts:
        row = {"lights": n}
        for pipeline in ("lpp", "forward"):
            res = measure(f"lights={n} {pipeline}", STAGES / f"lights_{n}.usda", pipeline)
            row[pipeline] = res["frame_ms"]
            row[f"{pipeline}_python_ms"] = res["python_ms"]
        row["ratio"] = row["lpp"] / row["forward"]
        results["scaling"].append(row)
    return results


def _ms(v: dict, name: str) -> float:
    return v["passes_ms"].get(name, float("nan"))


def markdown(results: dict) -> str:
    v = results["variants"]
    point_lights = v["stencil=simple"]["lights"] - 1  # lights_30: 30 point lights + 1 distant
    out = [
        f"# Light pre-pass comparisons ({results['frames']} frames per variant, profile {results['profile']})",
        "",
        f"Renderer: {v['layout=depth']['renderer']}; scene `lights_30.usda` ({v['layout=depth']['triangles']} triangles) unless noted.",
        "Times are medians; per-pass times use finish-and-clock timing. Ratios are against the first row of each table.",
        "",
        "| variant | frame ms | lpp.gbuffer ms | lpp.lights ms | lpp.material ms | frame ratio |",
        "|---|---|---|---|---|---|",
    ]
    groups = [("layout=depth", "layout=packed"), ("precision=8", "precision=16"), ("stencil=simple", "stencil=full", "stencil=off", "stencil=silhouette")]
    for group in groups:
        base = v[group[0]]["frame_ms"]
        for label in group:
            r = v[label]
            out.append(
                f"| {label} | {r['frame_ms']:.2f} | {_ms(r, 'lpp.gbuffer'):.2f} | {_ms(r, 'lpp.lights'):.2f} | "
                f"{_ms(r, 'lpp.material'):.2f} | {r['frame_ms'] / base:.2f} |"
            )
    out += ["", "| falloff | lpp.lights ms | pixels shaded per point light | lights ms ratio | pixels ratio |", "|---|---|---|---|---|"]
    lin = v["falloff=linear"]
    lin_px = lin["counters"].get("lpp.lights", {}).get("shaded_pixels", 0) / max(point_lights, 1)
    for label in ("falloff=linear", "falloff=inverse-quadratic"):
        r = v[label]
        px = r["counters"].get("lpp.lights", {}).get("shaded_pixels", 0) / max(point_lights, 1)
        out.append(f"| {label.split('=')[1]} | {_ms(r, 'lpp.lights'):.2f} | {px:.0f} | {_ms(r, 'lpp.lights') / _ms(lin, 'lpp.lights'):.2f} | {px / max(lin_px, 1):.2f} |")
    out += ["", "| point lights | lpp frame ms | forward frame ms | lpp / forward | lpp Python ms | forward Python ms |", "|---|---|---|---|---|---|"]
    for row in results["scaling"]:
        out.append(
            f"| {row['lights']} | {row['lpp']:.2f} | {row['forward']:.2f} | {row['ratio']:.2f} | "
            f"{row['lpp_python_ms']:.2f} | {row['forward_python_ms']:.2f} |"
        )
    return "\n".join(out) + "\n"


def main(argv=None) -> int:
    return report.main("lpp_comparisons", __doc__, run, markdown, argv, frames=50)


if __name__ == "__main__":
    sys.exit(main())
