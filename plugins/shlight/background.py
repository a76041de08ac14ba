"""The ``shlight.dome`` pass: a DomeLight's lat-long map drawn behind the geometry (Storm's ``domeLightCameraVisibility``).

Where the scene depth says nothing was drawn, the pass writes the map's radiance into the
scene target (``SCENE``, linear HDR, before the post passes), looked up along the pixel's
view ray turned into the dome's frame (``passkit.dome``: Storm's convention, numpy twins
:func:`background_uv`). The first visible DomeLight with a readable ``inputs:texture:file``
is drawn, its texels as stored: Storm's sky dome draws the map without the light's colour,
intensity or exposure. The setting ``shlight.dome.visible`` (default on) turns it off (the pass
then declares nothing and the graph drops it, with its load and store of the scene target); the
pipelines list the pass after their opaque shading and before ``forward.transparent``, so
blended surfaces land over the sky.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from passkit import SCENE, SCENE_DEPTH, Pass, Setting, format_info
from passkit.depth import projection_uniforms
from passkit.dome import latlong_uv, view_directions
from passkit.model import Texture
from passkit.textures import read_image

#: the map is drawn at most this many texels wide per pixel of the scene target's larger side (it is box-filtered
#: down to that once): 360 degrees of map across 4 x the target covers a 90-degree view at one texel a pixel
TEXELS_PER_PIXEL = 4


def dome_light(scene):
    """The scene's first DomeLight with a texture, or ``None``."""
    return next((light for light in scene.lights if light.kind == "dome" and getattr(light, "texture", None)), None)


def view_to_dome(view: np.ndarray, frame: np.ndarray) -> np.ndarray:
    """3x3 from view space to the dome's lat-long frame: ``frame^T`` (world -> dome) after the view's inverse rotation."""
    rotation = np.asarray(view, np.float64)[:3, :3]
    return np.asarray(frame, np.float64).T @ rotation.T


def background_uv(ndc, view: np.ndarray, proj: np.ndarray, frame: np.ndarray) -> np.ndarray:
    """numpy twin of the pass's lookup: lat-long (u, v from the top row) at ``ndc`` ``(..., 2)``."""
    d = view_directions(ndc, proj) @ view_to_dome(view, frame).T
    return latlong_uv(d)


def _downsampled(pixels: np.ndarray, width: int) -> np.ndarray:
    """Halve (2 x 2 box) until the map is at most ``width`` texels wide."""
    p = pixels
    while p.shape[1] > width and p.shape[0] >= 2 and p.shape[1] >= 2:
        h, w = (p.shape[0] // 2) * 2, (p.shape[1] // 2) * 2
        p = p[:h, :w].reshape(h // 2, 2, w // 2, 2, -1).mean(axis=(1, 3))
    return np.ascontiguousarray(p[..., :3] if p.shape[2] >= 3 else np.repeat(p[..., :1], 3, axis=2), np.float32)


@dataclass(frozen=True)
class DomeData:
    """``shlight.dome``'s data: the scene depth it reads, the largest map the profile holds (texels), and the
    maps decoded for the graph's frames (by path, modification time and width)."""

    depth: str
    max_size: int
    maps: dict[tuple, Texture | None] = field(default_factory=dict)


class DomeBackground(Pass):
    name = "shlight.dome"
    description = "The DomeLight's lat-long map behind the geometry, in the HDR scene target (Storm's domeLightCameraVisibility)."
    settings = (
        Setting("shlight.dome.visible", True, "Draw the DomeLight's texture behind the geometry where nothing is drawn (Storm's domeLightCameraVisibility; usdrecord --enableDomeLightVisibility).", kind=bool),
    )
    shader_dir = Path(__file__).parent / "shaders"

    def setup(self, builder, settings, profile):
        if not settings["shlight.dome.visible"]:
            return None  # declares nothing: the graph drops the pass, and its load and store of the scene target
        depth = builder.read(SCENE_DEPTH)
        packed = int(not format_info(builder.format_of(SCENE_DEPTH)).depth)
        builder.write(SCENE)
        builder.framebuffer("scene", color=[SCENE])
        builder.program("dome", "fullscreen", "dome_background", {"SCENE_DEPTH_PACKED": packed})
        return DomeData(depth=depth, max_size=int(profile.caps["max_texture_size"]))

    @staticmethod
    def _map(maps: dict, light, width: int) -> Texture | None:
        path = light.texture
        stamp = os.path.getmtime(path) if os.path.isfile(path) else 0.0
        key = (path, stamp, width)
        if key not in maps:
            image = read_image(path, "auto", path, why="; the dome is not drawn")
            maps[key] = None if image is None else Texture(path=path, pixels=_downsampled(image.pixels, width))
        return maps[key]

    def execute(self, ctx, data):
        light = dome_light(ctx.scene)
        if light is None:
            return
        w, h = ctx.size(SCENE)
        tex = self._map(data.maps, light, min(data.max_size, TEXELS_PER_PIXEL * max(w, h)))
        if tex is None:
            return
        view, proj = ctx.camera()  # the aspect every pass draws with
        prog = ctx.program("dome")
        depth_u, ray_u = projection_uniforms(proj)
        ctx.uniforms(
            prog, u_proj_depth=depth_u, u_proj_ray=ray_u, u_view_to_dome=tuple(view_to_dome(view, light.frame).T.astype(np.float32).ravel()),
            u_output_scale=ctx.encoding(SCENE).scale,
        )
        ctx.bind(prog, "u_scene_depth", data.depth, 0, filter="nearest")
        ctx.bind_texture(prog, "u_dome", tex, 1, wrap=("repeat", "clamp"))  # no mipmaps: the u seam would pick the coarsest level
        ctx.use("scene")
        ctx.draw_fullscreen(prog)
