"""Default lighting for stages that author no light, as usdview and usdrecord give them.

Setting ``scene.default_light``: ``auto`` (default) adds the default lights only
when the extracted scene, after the stage modifiers, has no light at all; ``on``
adds them to every scene; ``off`` renders what the stage has (a stage without
lights is black).

The default lights (documented in ``docs/attributes.md``):

* a camera headlight: a DistantLight shining along the camera's view direction
  (from the eye into the scene), colour :data:`HEADLIGHT` (white), no shadow;
* a dim ambient: a constant environment of :data:`AMBIENT` (white), shaded as a
  DomeLight's colour is.

The values make a grey Lambertian surface (UsdPreviewSurface's default
diffuse, 0.18) facing the camera read mid-grey after post: radiance
``0.18 * (1.8 + 0.4) = 0.396`` shows as display luminance 0.50 under iphone4s
(Hable tone map, the warming photo filter, gamma 2.0) and 0.54 under desktop
(sRGB), measured with the numpy twin :func:`passkit.core.tonemap.post_display`
and on the GPU (``tests/test_default_light.py`` holds both). A surface without a
material also has UsdPreviewSurface's dielectric specular 0.04, which a flat card
facing the headlight shows whole: 0.54 under iphone4s.
"""

from __future__ import annotations

import logging

import numpy as np

from passkit.passes import Setting

from passkit.model import Light, Scene

log = logging.getLogger("passkit")

HEADLIGHT = 1.8
AMBIENT = 0.4
PATH = "/passkit/DefaultHeadlight"  # the headlight's name in reports (no prim is authored)

SETTINGS = (
    Setting(
        "scene.default_light",
        "auto",
        "Light a stage that authors none, as usdview does: a camera headlight (distant, 1.8) and a dim ambient (0.4). "
        "auto: only when the scene has no light; on: always; off: render what the stage has.",
        choices=("auto", "on", "off"),
    ),
)


def apply_default_light(scene: Scene, mode: str) -> bool:
    """Add the default lights to ``scene`` per ``mode``; True when it did (one info line says so)."""
    if mode == "off" or (mode == "auto" and scene.lights):
        return False
    toward_eye = np.linalg.inv(scene.camera.view)[:3, 2]  # the camera's +Z: from the scene toward the eye
    toward_eye = toward_eye / max(float(np.linalg.norm(toward_eye)), 1e-20)
    scene.lights.append(Light(PATH, "distant", np.full(3, HEADLIGHT, np.float32), direction=toward_eye.astype(np.float32)))
    scene.ambient = (scene.ambient + AMBIENT).astype(np.float32)
    why = "scene.default_light = on" if mode == "on" else "the stage has no light"
    log.info("%s: %s; adding the default camera headlight and ambient (scene.default_light=off renders it unlit)", scene.source, why)
    return True
