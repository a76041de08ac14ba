"""Shadow casters per cascade: a caster is drawn into a cascade only where it can shadow the slice.

``casters_visible`` tests each caster's light-space rectangle against the slice's outline
(the convex hull of its corners in light x, y, grown by a few texels), not the whole square
around the slice's bounding sphere. Hand cases for the hull and the test; on the test scene the
culled casters change no pixel of the shadow mask, while fewer caster triangles are drawn.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

import passkit_csm
from passkit_csm.cascades import Cascade, casters_visible, convex_hull_2d

ROOT = Path(__file__).resolve().parents[1]


def test_convex_hull_drops_inner_and_collinear_points():
    pts = np.array([[0, 0], [2, 0], [1, 0], [2, 2], [0, 2], [1, 1], [0.5, 1.5]], float)
    hull = convex_hull_2d(pts)
    assert sorted(map(tuple, hull)) == [(0, 0), (0, 2), (2, 0), (2, 2)]
    area = 0.5 * np.sum(hull[:, 0] * np.roll(hull[:, 1], -1) - np.roll(hull[:, 0], -1) * hull[:, 1])
    assert area == pytest.approx(4.0)  # positive: counter-clockwise


def box_corners(lo, hi) -> np.ndarray:
    """(1, 8, 4) corners of the box [lo, hi] in light clip x, y (z 0): the identity light matrices below."""
    xs, ys = [lo[0], hi[0]], [lo[1], hi[1]]
    return np.array([[[x, y, z, 1.0] for x in xs for y in ys for z in (0.0, 0.1)]])


def cascade(hull, margin=0.05) -> Cascade:
    eye = np.eye(4)
    return Cascade(0, 0.1, 5.0, 1.0, 0.01, 10.0, eye, eye, eye, None if hull is None else np.asarray(hull, float), margin)


def test_casters_outside_the_outline_are_skipped():
    tri = convex_hull_2d(np.array([[-0.8, -0.8], [0.8, -0.8], [-0.8, 0.8]]))  # the lower-left half of the square
    boxes = {
        "inside": ((-0.5, -0.5), (-0.3, -0.3)),
        "across an edge": ((-0.1, -0.1), (0.3, 0.3)),
        "past the hypotenuse, in the square": ((0.5, 0.5), (0.7, 0.7)),
        "within the margin": ((0.03, 0.03), (0.1, 0.1)),
        "outside the square": ((1.2, -0.5), (1.4, -0.3)),
    }
    want = {"inside": True, "across an edge": True, "past the hypotenuse, in the square": False, "within the margin": True, "outside the square": False}
    for name, (lo, hi) in boxes.items():
        assert casters_visible(cascade(tri), box_corners(lo, hi))[0] == want[name], name
    # without an outline the cascade's whole square counts, as before
    assert casters_visible(cascade(None), box_corners((0.5, 0.5), (0.7, 0.7)))[0]


def render_mask(monkeypatch, outline: bool) -> tuple[np.ndarray, dict]:
    from passkit.core.renderer import Session

    if not outline:
        fit = passkit_csm.fit_cascades
        monkeypatch.setattr(passkit_csm, "fit_cascades", lambda *a, **k: [dataclasses.replace(c, hull=None) for c in fit(*a, **k)])
    session = Session(str(ROOT / "stages" / "iphone_demo.usda"), "iphone4s", "lpp", None, {})
    try:
        graph = session.compile(["shadow_mask"])
        session.prepare(graph)
        report = session.draw(graph, session.scene_at(session.default_time()), count=True)
        return np.array(session.read("shadow_mask")), report.counters["csm.shadowmap"]
    finally:
        session.close()
        monkeypatch.undo()


@pytest.mark.gl
def test_culled_casters_change_no_pixel_of_the_mask(monkeypatch):
    culled, culled_counts = render_mask(monkeypatch, outline=True)
    square, square_counts = render_mask(monkeypatch, outline=False)
    assert np.array_equal(culled, square)
    assert (culled[..., 0] < 0.5).mean() > 0.05  # there are shadows to lose
    assert sum(culled_counts.values()) < 0.8 * sum(square_counts.values())  # measured 0.64 on this stage
    assert all(culled_counts[k] <= square_counts[k] for k in square_counts)


def test_visibility_is_kept_per_caster_object_and_fit():
    """A caster object seen before keeps its answer while the fit holds; a new object (a moved caster) is tested."""
    from passkit_csm import ShadowMapData, ShadowMapPass

    tri = convex_hull_2d(np.array([[-0.8, -0.8], [0.8, -0.8], [-0.8, 0.8]]))
    cascades = [cascade(tri), cascade(None)]
    a, b, moved_b = object(), object(), object()
    inside, outside = box_corners((-0.5, -0.5), (-0.3, -0.3)), box_corners((0.5, 0.5), (0.7, 0.7))
    data = ShadowMapData("depth")
    first = ShadowMapPass.visibility(cascades, [a, b], np.concatenate([inside, outside]), data)
    assert first.tolist() == [[True, False], [True, True]]
    # b moves into the outline as a new object; a's stale corners are not looked at again (they are kept per object)
    second = ShadowMapPass.visibility(cascades, [a, moved_b], np.concatenate([outside, inside]), data)
    assert second.tolist() == [[True, True], [True, True]]
    # a new fit tests every caster again
    third = ShadowMapPass.visibility([cascade(tri), cascade(None)], [a, moved_b], np.concatenate([outside, inside]), data)
    assert third.tolist() == [[False, True], [True, True]]
