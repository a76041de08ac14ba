"""usdrecord's camera light, for stages that author no light (and, on request, for every stage).

OpenUSD's frame recorder (``UsdAppUtilsFrameRecorder::Record``, which ``usdrecord`` and so
the USD Working Group's thumbnails use) adds one light to every stage, lit or not: a
``GlfSimpleLight`` at the camera's position (``w = 1``), white diffuse and specular, the
default attenuation ``(1, 0, 0)`` (no falloff with distance), no shadow. passkit adds the same
light as a point light at the eye, colour :data:`CAMERA_LIGHT`, whose falloff never reaches
a visible surface (range :data:`RANGE_FAR_MULTIPLE` times the camera's far distance, exponent
0: exactly 1 inside the range under the default ``lpp.falloff = linear``).

The rest of usdrecord's lighting state (its scene ambient 0.01, the camera light's ambient
0.01 and the default material's ambient 0.2, specular 0.1 and shininess 32) only reaches
geometry without a material, which Storm shades with its fallback surface: that is
:meth:`passkit.core.scene.material.MaterialReader.fallback` (``docs/attributes.md``).

Setting ``scene.default_light``: ``auto`` (default) adds the camera light only when the
extracted scene, after the stage modifiers, has no light at all; ``on`` adds it to every scene,
as usdrecord does (the conformance harness, ``benchmarks/conformance.py``, renders so);
``off`` renders what the stage has (a stage without lights is black but for emission).
A lit stage keeps its own lighting by default: its author chose it.

A grey fallback surface (Storm's 0.5) facing the camera then reads
``0.5 + 0.1 + 0.004 = 0.604`` linear, 0.80 after the sRGB encode: Storm's value for a bare
``Cube`` (``tests/test_default_light.py``).
"""

from __future__ import annotations

import logging

import numpy as np

from passkit.passes import Setting

from passkit.model import Light, Scene

log = logging.getLogger("passkit")

CAMERA_LIGHT = 1.0  # GlfSimpleLight's default diffuse and specular, white
RANGE_FAR_MULTIPLE = 2.0  # the camera light's range in far distances: past every visible surface
PATH = "/passkit/CameraLight"  # the camera light's name in reports (no prim is authored)

SETTINGS = (
    Setting(
        "scene.default_light",
        "auto",
        "Light a stage as usdrecord does: a white camera light at the eye, no falloff. "
        "auto: only when the scene has no light; on: always, as usdrecord adds it to every stage; off: render what the stage has.",
        choices=("auto", "on", "off"),
    ),
)


def camera_light(scene: Scene) -> Light:
    """usdrecord's camera light for ``scene``'s camera: a point light at the camera's position."""
    camera = scene.camera
    position = np.linalg.inv(camera.view)[:3, 3]
    return Light(
        PATH,
        "point",
        np.full(3, CAMERA_LIGHT, np.float32),
        position=position.astype(np.float32),
        range=float(max(RANGE_FAR_MULTIPLE * camera.far, 1.0)),
        falloff_exponent=0.0,
    )


def apply_default_light(scene: Scene, mode: str) -> bool:
    """Add the camera light to ``scene`` per ``mode``; True when it did (one info line says so)."""
    if mode == "off" or (mode == "auto" and scene.lights):
        return False
    scene.lights.append(camera_light(scene))
    why = "scene.default_light = on" if mode == "on" else "the stage has no light"
    log.info("%s: %s; adding usdrecord's camera light (scene.default_light=off renders it unlit)", scene.source, why)
    return True
