"""The shadow contract shared by the shadow plugin and the pipelines that consume its results.

* The shadow-casting light is the *first* DistantLight, in stage traversal
  order, whose UsdLux ShadowAPI has ``inputs:shadow:enable = true``
  (``Light.casts_shadow``); the stage decides, not the code.
* The mask is the resource ``shadow_mask`` (rgba8 at the internal size,
  R = lit fraction, 1 = lit), produced when ``csm.enable`` is on and a plugin
  declares that setting (``passkit_csm``). A consumer reads it at the pixel
  and multiplies only the shadow light's direct contribution by it.
* Surfaces the mask does not describe (blended ones, in front of the opaque
  depth the mask was made from) look the light up in the atlas itself: the
  resource ``shadow_atlas`` (:func:`storage`: a depth texture, or depth packed
  in RGBA8 without depth textures; sampled per :func:`compare_mode`) and the
  frame data :data:`LOOKUP`, a :class:`ShadowLookup` the shadow-map pass
  publishes each frame it draws the atlas, with the shared GLSL
  ``shadow_lookup.glsl`` (``SHADOW_WORLD_LOOKUP``: ``shadow_at(world)``).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from passkit.model import Light, Scene
from passkit.errors import CapabilityError

__all__ = [
    "ATLAS", "LOOKUP", "MASK", "ShadowLookup", "compare_mode", "lookup_defines", "shadow_light", "shadows_enabled",
    "storage"
]

MASK = "shadow_mask"
ATLAS = "shadow_atlas"
#: frame data: this frame's :class:`ShadowLookup` (absent when no light casts a shadow)
LOOKUP = "shadow.lookup"


def shadow_light(scene: Scene) -> Light | None:
    return next((light for light in scene.lights if light.kind == "distant" and light.casts_shadow), None)


def shadows_enabled(settings: Mapping[str, Any]) -> bool:
    """True when a shadow plugin is installed (it declares ``csm.enable``) and the setting is on."""
    return bool(settings.get("csm.enable", False))


def storage(profile) -> str:
    """How the atlas holds depth: ``depth`` (a depth texture) with ``depth_texture``, else ``packed`` (RGBA8)."""
    return "depth" if profile.caps["depth_texture"] else "packed"


def compare_mode(settings, profile, pass_name: str = "csm.mask") -> str:
    """``hardware`` (a depth-compare sampler) or ``shader`` (four compares in the shader), per ``csm.compare``."""
    mode = settings["csm.compare"]
    if mode == "auto":
        mode = "hardware" if profile.caps["shadow_samplers"] and storage(profile) == "depth" else "shader"
    if mode == "hardware" and storage(profile) == "packed":
        raise CapabilityError.refuse(
            profile=profile.name, pass_name=pass_name, resource=ATLAS, capability="depth_texture",
            detail="hardware shadow compare needs a depth-texture atlas",
        )
    return mode


def lookup_defines(settings, profile, pass_name: str) -> dict[str, int]:
    """The defines of ``shadow_lookup.glsl`` for this profile and settings."""
    return {"COMPARE_HARDWARE": int(compare_mode(settings, profile, pass_name) == "hardware"), "SHADOW_PACKED": int(storage(profile) == "packed")}


@dataclass(frozen=True)
class ShadowLookup:
    """One frame's cascades as a consumer needs them to look the shadow light up from world space.

    ``world_to_atlas[i]`` maps world points to (u, v, depth) in the atlas for
    cascade ``i``, whose tile spans u in ``[i / count, (i + 1) / count]``;
    ``far[i]`` is where the cascade ends (metres of view depth) and
    ``receiver_bias[i]`` the bias in atlas depth units; ``view`` the camera's
    world -> view matrix the splits were made for.
    """

    world_to_atlas: np.ndarray  # (C, 4, 4)
    far: np.ndarray  # (C,)
    receiver_bias: np.ndarray  # (C,)
    view: np.ndarray  # (4, 4)
    atlas_size: tuple[int, int]

    @property
    def count(self) -> int:
        return len(self.far)

    def object_uniforms(self, lo: np.ndarray, hi: np.ndarray) -> dict[str, np.ndarray]:
        """``u_shadow_world_to_atlas`` and ``u_shadow_tile`` for an object with world box (lo, hi).

        The object takes the first cascade reaching past the farthest view depth of
        its box (so its whole depth range is in one tile); beyond the last cascade
        the tile's w is 0 (lit), as the mask leaves what lies beyond the shadow distance.
        """
        corners = np.array([[x, y, z, 1.0] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
        depth = float(np.max(-(corners @ self.view[2])))
        index = next((i for i, f in enumerate(self.far) if depth <= f), None)
        if index is None:
            return {"u_shadow_world_to_atlas": np.eye(4, dtype=np.float32), "u_shadow_tile": np.zeros(4, np.float32)}
        n = self.count
        tile = np.array([index / n, (index + 1) / n, self.receiver_bias[index], 1.0], np.float32)
        return {"u_shadow_world_to_atlas": np.asarray(self.world_to_atlas[index], np.float32), "u_shadow_tile": tile}
