"""``lpp.stencil = auto`` (the default) culls point lights as ``off`` on a CPU rasteriser and as ``simple`` on a GPU.

Both light the same pixels alike; what differs is which pixels the lighting shader runs
on, which the light pass's sample counter shows.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from passkit.core.gpu.device import gl_context, is_software_renderer
from passkit.core.renderer import Session

ROOT = Path(__file__).resolve().parents[1]


def shaded(mode: str) -> tuple[int, np.ndarray]:
    session = Session(str(ROOT / "stages" / "lights_30.usda"), "iphone4s", "lpp", None, {"lpp.stencil": mode})
    try:
        graph = session.compile(["light_buffer"])
        session.prepare(graph)
        report = session.draw(graph, session.scene_at(session.default_time()), count=True)
        return report.counters["lpp.lights"]["shaded_pixels"], np.array(session.read("light_buffer"))
    finally:
        session.close()


@pytest.mark.gl
def test_auto_is_off_on_a_cpu_rasteriser_and_simple_on_a_gpu():
    counts = {mode: shaded(mode) for mode in ("auto", "simple", "off")}
    assert counts["off"][0] > counts["simple"][0] > 0  # the two modes differ here, so the check below decides
    expected = "off" if is_software_renderer(gl_context()) else "simple"
    assert counts["auto"][0] == counts[expected][0]
    assert np.array_equal(counts["auto"][1], counts["simple"][1]) and np.array_equal(counts["off"][1], counts["simple"][1])
