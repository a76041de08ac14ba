"""``lpp.stencil``: ``auto`` (the default) draws point lights as ``silhouette`` on a CPU rasteriser and
as ``simple`` on a GPU, and every mode lights the same pixels alike.

What differs between the modes is which pixels the lighting shader runs on, which the light
pass's sample counter shows. The volume modes (``simple``, ``full``, ``off``) give bit-identical
light buffers; ``silhouette`` draws a different primitive, whose varyings (the light's position
and colour, equal at every vertex) llvmpipe interpolates perspective-correctly through other
vertex w, so a texel may differ by one half-float step.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from passkit.core.gpu.device import gl_context, is_software_renderer
from passkit.core.renderer import Session

ROOT = Path(__file__).resolve().parents[1]
HALF_STEP = 2.0**-10  # one half-float step, relative


def shaded(stage: str, mode: str) -> tuple[int, np.ndarray]:
    session = Session(str(ROOT / "stages" / stage), "iphone4s", "lpp", None, {"lpp.stencil": mode})
    try:
        graph = session.compile(["light_buffer"])
        session.prepare(graph)
        report = session.draw(graph, session.scene_at(session.default_time()), count=True)
        return report.counters["lpp.lights"]["shaded_pixels"], np.array(session.read("light_buffer"))
    finally:
        session.close()


@pytest.mark.gl
def test_auto_is_silhouette_on_a_cpu_rasteriser_and_simple_on_a_gpu():
    counts = {mode: shaded("lights_30.usda", mode) for mode in ("auto", "simple", "off", "silhouette")}
    assert counts["silhouette"][0] > counts["simple"][0] > 0  # the modes differ here, so the check below decides
    expected = "silhouette" if is_software_renderer(gl_context()) else "simple"
    assert counts["auto"][0] == counts[expected][0]
    assert np.array_equal(counts["auto"][1], counts[expected][1])
    assert np.array_equal(counts["off"][1], counts["simple"][1])


@pytest.mark.gl
@pytest.mark.parametrize("stage", ["lights_30.usda", "iphone_demo.usda"])
def test_silhouette_lights_the_pixels_the_volumes_light(stage):
    count, silhouette = shaded(stage, "silhouette")
    volumes = shaded(stage, "off")[1]
    lit = volumes[..., :3].max(-1) > 0
    assert lit.mean() > 0.3 and count > 0
    # the same pixels lit (none lost at the polygon's edges, none gained), each within a half-float step
    assert np.array_equal(silhouette[..., :3].max(-1) > 0, lit)
    rel = np.abs(silhouette - volumes) / np.maximum(np.abs(volumes), 1e-3)
    assert rel.max() <= HALF_STEP * 1.01, rel.max()
    assert (rel > 0).mean() < 0.01
