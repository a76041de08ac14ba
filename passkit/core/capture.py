"""One frame into numpy arrays, no file written: what tests and tools hold against expectations.

:func:`capture` renders a stage like ``passkit render`` does and returns a
:class:`Capture`: the display-encoded back buffer, the linear scene radiance
where the profile keeps it, the AOVs asked for, and, when the profile cannot
run the pipeline, the refused capability instead of an exception: under a
device profile, a refusal is a result.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np
from pxr import Usd

from passkit.core.gpu.frame import FrameReport
from passkit.resources import BACKBUFFER
from passkit.hdr import SCENE, has_linear_hdr, scene_format
from passkit.core.registry import Registry
from passkit.core.config.profile import Profile
from passkit.errors import CapabilityError


@dataclass
class Capture:
    """A rendered frame as arrays (top row first), or the refusal that stopped it.

    ``image``: (H, W, 3) float32 display-encoded back buffer in [0, 1] (what a
    PNG of the frame holds before 8-bit rounding), None when refused.
    ``radiance``: (h, w, 3) float32 linear scene radiance at the scene
    target's (internal) size, before exposure and tone mapping; None when the
    profile has no linear HDR target (rgba8 range encoding), the pipeline no
    ``scene_hdr``, or when refused.
    ``aovs``: raw values of the graph resources asked for, by name.
    ``refused``: the capability the profile lacks (``message`` the whole
    line), else None. ``sizes``: the back buffer each profile of the
    ``inherits`` chain would render this stage at (reference lookup).
    """

    profile: Profile
    pipeline: str
    size: tuple[int, int]
    sizes: dict[str, tuple[int, int]]
    image: np.ndarray | None = None
    radiance: np.ndarray | None = None
    aovs: dict[str, np.ndarray] = field(default_factory=dict)
    refused: str | None = None
    message: str = ""
    report: FrameReport | None = None


def capture(
    scene: str,
    *,
    profile: str | Profile | None = None,
    pipeline: str | None = None,
    settings: dict[str, Any] | None = None,
    frame: float | None = None,
    aovs: Sequence[str] = (),
    camera: str | None = None,
    registry: Registry | None = None,
) -> Capture:
    """Render ``scene`` at time code ``frame`` (None: the stage's startTimeCode, 0 when none, as usdrecord) into a :class:`Capture`.

    Bad input raises :class:`~passkit.errors.PasskitError` as everywhere; only
    a :class:`~passkit.errors.CapabilityError` becomes ``refused``.
    """
    from passkit.core.renderer import Session

    session = Session(str(scene), profile, pipeline, camera, dict(settings or {}), registry)
    res = session.info.resolution
    sizes = {p.name: tuple(res) if res else p.backbuffer for p in session.profile.lineage()}
    out = Capture(session.profile, session.pipeline.name, session.profile.backbuffer, sizes)
    try:
        graph = session.compile(list(aovs))
        linear = has_linear_hdr(session.profile) and SCENE in graph.resources
        if linear and SCENE not in aovs:  # keep the radiance readable (never aliased away) after the frame
            graph = session.compile([*aovs, SCENE])
        session.prepare(graph)
        when = Usd.TimeCode(frame) if frame is not None else session.default_time()
        out.report = session.draw(graph, session.scene_at(when))
        out.image = np.asarray(session.read(BACKBUFFER)[..., :3], np.float32)
        if linear:
            out.radiance = np.asarray(session.read(SCENE)[..., :3] / scene_format(session.profile)[1], np.float32)
        out.aovs = {name: session.read(name) for name in aovs}
    except CapabilityError as err:
        out.refused, out.message = err.capability or "unknown", str(err)
    finally:
        session.close()
    return out
