"""Cascaded shadow maps with blur (``csm``), for the shadow-casting directional light.

Passes, in dependency order (used by ``lpp`` and ``forward``):

``csm.shadowmap``
    casters into one atlas of ``csm.cascades`` tiles of ``csm.size``\\ :sup:`2`
    (side by side), culled per cascade, with constant and slope-scaled bias;
``csm.mask``
    screen-space deferred shadow mask at the internal size: position from
    depth, cascade by view depth, 2x2 PCF compare (hardware or in the shader);
``csm.blur``
    separable, depth-aware Gaussian blur of the mask (``csm.blur``);
``csm.cascades``
    the cascade-index AOV (culled unless ``--aov shadow_cascades``).

Which light: the first DistantLight, in stage traversal order, with UsdLux's
ShadowAPI ``inputs:shadow:enable = true`` (:func:`passkit.shadows.shadow_light`).
Only its direct light is multiplied by the mask; other lights are unshadowed.
Cascade math: :mod:`passkit_csm.cascades`.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from passkit import SCENE_DEPTH, DrawState, Pass, Setting, format_info, hookimpl
from passkit.depth import projection_uniforms
from passkit.model import gl_matrix
from passkit.resources import Size
from passkit.shadows import ATLAS, LOOKUP, MASK, ShadowLookup, compare_mode, lookup_defines, shadow_light, shadows_enabled, storage

from .cascades import Cascade, aabb_corners, casters_visible, fit_cascades
from .display import atlas_view

SHADERS = Path(__file__).parent / "shaders"
ATLAS_DEPTH, RAW_MASK, BLUR_TMP, CASCADES_AOV = "shadow_atlas_depth", "shadow_mask_raw", "shadow_mask_tmp", "shadow_cascades"
#: frame data: this frame's list of :class:`~passkit_csm.cascades.Cascade` (fitted once, by csm.shadowmap)
CASCADES = "csm.cascades"
MAX_CASCADES = 4
IDENTITY = gl_matrix(np.eye(4))

SETTINGS = (
    Setting("csm.enable", True, "Shadows from the shadow-casting DistantLight.", kind=bool),
    Setting("csm.cascades", 4, "Cascade count, 1 (the basic shadow map of 'Light Pre Pass Renderer on iPhone') to 4.", kind=int, minimum=1, maximum=MAX_CASCADES),
    Setting("csm.size", 256, "Side of each cascade's shadow map, texels.", kind=int, minimum=16, maximum=4096),
    Setting("csm.lambda", 0.75, "Practical split scheme: 1 = logarithmic, 0 = uniform.", kind=float, minimum=0.0, maximum=1.0),
    Setting("csm.distance", 40.0, "Shadow distance, metres of view depth (clamped to the camera's far plane).", kind=float, minimum=0.01),
    Setting("csm.bias.constant", 2.0, "Constant depth bias, in units of the smallest depth step (glPolygonOffset units).", kind=float),
    Setting("csm.bias.slope", 2.5, "Slope-scaled depth bias (glPolygonOffset factor).", kind=float),
    Setting("csm.bias.receiver", 1.0, "Receiver depth bias, in texels of each cascade (covers the error of the position rebuilt from scene depth).", kind=float, minimum=0.0),
    Setting("csm.compare", "auto", "hardware (depth-compare sampler, GL_LINEAR = 2x2 PCF), shader (same filter in the shader), auto (hardware with shadow_samplers).", choices=("auto", "hardware", "shader")),
    Setting("csm.blur", True, "Blur the shadow mask (separable, depth-aware).", kind=bool),
    Setting("csm.blur.radius", 2, "Blur taps each side of the centre (sigma = radius / 2).", kind=int, minimum=1, maximum=8),
    Setting("csm.blur.depth_tolerance", 0.05, "Blur taps whose view depth differs by more than this fraction are ignored.", kind=float, minimum=0.0),
)


def read_scene_depth(builder) -> tuple[str, int]:
    """Read the pipeline's :data:`~passkit.resources.SCENE_DEPTH`: (its resource, SCENE_DEPTH_PACKED), 1 when it
    is a colour target holding linear view depth in R (a packed G-buffer), 0 for a depth texture."""
    resource = builder.read(SCENE_DEPTH)
    return resource, int(not format_info(builder.format_of(SCENE_DEPTH)).depth)


def _padded(values, fill=0.0) -> list:
    return list(values) + [fill] * (MAX_CASCADES - len(values))


def bind_cascade_lookup(ctx, prog, depth_res: str, cascades: list[Cascade]) -> None:
    """What every screen-space cascade lookup needs: scene depth, projection, splits, count."""
    w, h = ctx.profile.backbuffer
    _, proj = ctx.view_projection(w / h)
    depth_u, ray_u = projection_uniforms(proj)
    ctx.set(prog, "u_proj_depth", depth_u)
    ctx.set(prog, "u_proj_ray", ray_u)
    ctx.set(prog, "u_splits", _padded([c.far for c in cascades]))
    ctx.set(prog, "u_count", float(len(cascades)))
    ctx.bind(prog, "u_scene_depth", depth_res, 0, filter="nearest")


def frame_cascades(ctx, scene) -> list[Cascade]:
    """The cascades of ``scene``'s shadow light for this frame's camera and settings.

    ``csm.shadowmap`` fits them once a frame and publishes them (frame data ``csm.cascades``);
    the mask and the cascade AOV consume them.
    """
    light = shadow_light(scene)
    w, h = ctx.profile.backbuffer
    view, proj = ctx.view_projection(w / h)
    cam = scene.camera
    far = min(ctx.settings["csm.distance"], cam.far)
    return fit_cascades(
        view, proj, light.direction, cam.near, far, ctx.settings["csm.cascades"], ctx.settings["csm.lambda"],
        ctx.settings["csm.size"], scene.bounds,
    )


class ShadowMapPass(Pass):
    name = "csm.shadowmap"
    description = "Shadow casters into the cascade atlas (culled per cascade, depth bias)."
    shader_dir = SHADERS
    settings = SETTINGS

    def setup(self, builder, settings, profile):
        if not shadows_enabled(settings):
            return
        n, size = settings["csm.cascades"], settings["csm.size"]
        self.storage = storage(profile)
        atlas = Size.fixed(size * n, size)
        if self.storage == "depth":
            builder.create(ATLAS, "depth24", atlas, view=atlas_view)
            builder.framebuffer("atlas", depth=ATLAS, clear=True)
        else:
            builder.create(ATLAS, "rgba8", atlas, view=atlas_view)
            builder.create(ATLAS_DEPTH, "depth24", atlas, view=atlas_view)
            builder.framebuffer("atlas", color=[ATLAS], depth=ATLAS_DEPTH, clear=True)
        builder.program("depth", "mesh", "shadow_depth", {"SHADOW_PACKED": int(self.storage == "packed")})
        builder.publish(CASCADES)
        builder.publish(LOOKUP)
        self._casters: tuple = (None, [], None, None)
        self._fit: tuple = (None, [])

    def fitted(self, ctx, scene) -> list[Cascade]:
        """:func:`frame_cascades`, refitted only when its inputs change (camera, light, bounds, settings, size)."""
        w, h = ctx.profile.backbuffer
        view, proj = ctx.view_projection(w / h)
        light = shadow_light(scene)
        key = b"".join(np.ascontiguousarray(a, np.float64).tobytes() for a in (view, proj, light.direction, scene.bounds, [scene.camera.near, scene.camera.far]))
        key += repr(tuple(ctx.settings[k] for k in ("csm.distance", "csm.cascades", "csm.lambda", "csm.size"))).encode()
        if self._fit[0] != key:
            self._fit = (key, frame_cascades(ctx, scene))
        return self._fit[1]

    def casters(self, scene) -> tuple[list, np.ndarray, np.ndarray]:
        """The scene's shadow casters (proxies substituted) and their world AABB corners, once per scene.

        A skinned caster's box is taken from its skinned points at this time code; the
        third list says which casters the merged batch can hold (:func:`mergeable`).
        """
        if self._casters[0] is not scene:
            meshes = [m.shadow_proxy or m for m in scene.meshes if m.casts_shadow]
            boxes = np.array([m.world_bounds for m in meshes]).reshape(-1, 2, 3)
            self._casters = (scene, meshes, aabb_corners(boxes[:, 0], boxes[:, 1]), np.array([mergeable(m) for m in meshes], bool))
        return self._casters[1], self._casters[2], self._casters[3]

    def execute(self, ctx, scene):
        fbo = ctx.framebuffer("atlas")
        fbo.use()
        fbo.clear(1.0, 1.0, 1.0, 1.0, depth=1.0)
        if shadow_light(scene) is None:
            return
        cascades = self.fitted(ctx, scene)
        ctx.publish(CASCADES, cascades)
        texels = ctx.settings["csm.bias.receiver"]
        ctx.publish(LOOKUP, ShadowLookup(
            world_to_atlas=np.array([c.world_to_atlas for c in cascades]), far=np.array([c.far for c in cascades]),
            receiver_bias=np.array([texels * c.texel / c.depth_range for c in cascades]), view=scene.camera.view, atlas_size=ctx.size(ATLAS),
        ))
        prog = ctx.program("depth")
        size = ctx.settings["csm.size"]
        casters, corners, merge = self.casters(scene)
        moving = merge & np.array([m.animated for m in casters], bool)  # rigid and moving: their own batch, rewritten as they move
        depth_only = DrawState(depth_test="<", polygon_offset=(ctx.settings["csm.bias.slope"], ctx.settings["csm.bias.constant"]))
        ctx.state(depth_only)
        for cascade in cascades:
            seen = casters_visible(cascade, corners)
            if not seen.any():
                continue
            fbo.viewport = (cascade.index * size, 0, size, size)
            prog["u_view_proj"].write(gl_matrix(cascade.light_proj @ cascade.light_view))
            static = [m for m, keep in zip(casters, seen & merge & ~moving) if keep]
            others = [m for m, keep in zip(casters, seen & ~merge) if keep]
            with ctx.count(f"casters_{cascade.index}"):
                if static or (moving & seen).any():  # one draw for every static caster the cascade sees, one for the moving ones
                    prog["u_model"].write(IDENTITY)
                    # merged casters are single-sided (mergeable): both faces cast, as in Storm's shadow pass, unless
                    # scene.cull_back_faces (docs/attributes.md "Back faces")
                    ctx.state(depth_only, cull="back" if ctx.geometry.cull_back_faces else None)
                    if static:
                        ctx.geometry.merged(static).draw(prog)
                    if (moving & seen).any():  # all of them, so the batch is the same one each cascade and frame
                        ctx.geometry.merged([m for m, keep in zip(casters, moving) if keep]).draw(prog)
                    ctx.state(depth_only)
                if others:  # skinned, instanced, double-sided, cut-out or partly blended casters, through their variants
                    ctx.geometry.draw(prog, replace(scene, meshes=others), materials=False, view_proj=cascade.light_proj @ cascade.light_view)
        fbo.viewport = (0, 0, size * ctx.settings["csm.cascades"], size)


def mergeable(mesh) -> bool:
    """Casters a merged world-space batch can hold: unskinned, single copy, single-sided, every part opaque.

    Static ones share the cascade's batch of what it sees; animated rigid ones (moved by their
    xform or a modifier) share one batch of their own, whose positions are rewritten as they
    move. The others are drawn through ``SceneGeometry.draw``: skinned and instanced meshes
    by their variants, cut-outs with their masks; its opaque pass leaves blended
    parts out, so blended surfaces cast no shadow.
    """
    return (
        mesh.skin is None
        and mesh.instances is None
        and not mesh.double_sided
        and not any(p.material.masked or p.material.blended for p in mesh.parts)
    )


class MaskPass(Pass):
    name = "csm.mask"
    description = "Deferred shadow mask: position from depth, cascade select, 2x2 PCF compare."
    shader_dir = SHADERS
    settings = SETTINGS

    def setup(self, builder, settings, profile):
        if not shadows_enabled(settings):
            return
        self.compare = compare_mode(settings, profile)
        depth_res, packed_scene = read_scene_depth(builder)
        builder.read(ATLAS, compare=self.compare == "hardware")
        builder.consume(CASCADES)
        out = RAW_MASK if settings["csm.blur"] else MASK
        builder.create(out, "rgba8", Size.internal(), view="mask")
        builder.framebuffer("mask", color=[out], clear=True)
        self.depth_res = depth_res
        defines = {"MAX_CASCADES": MAX_CASCADES, "SCENE_DEPTH_PACKED": packed_scene, **lookup_defines(settings, profile, self.name)}
        builder.program("mask", "fullscreen", "shadow_mask", defines)

    def execute(self, ctx, scene):
        fbo = ctx.framebuffer("mask")
        fbo.use()
        fbo.clear(1.0, 1.0, 1.0, 1.0)
        cascades = ctx.consume(CASCADES)
        if cascades is None:  # no shadow light this frame: the mask stays lit
            return
        prog = ctx.program("mask")
        bind_cascade_lookup(ctx, prog, self.depth_res, cascades)
        inv_view = np.linalg.inv(scene.camera.view)
        mats = _padded([c.world_to_atlas @ inv_view for c in cascades], np.eye(4))
        prog["u_view_to_atlas"].write(b"".join(gl_matrix(m) for m in mats))
        texels = ctx.settings["csm.bias.receiver"]
        ctx.set(prog, "u_receiver_bias", _padded([texels * c.texel / c.depth_range for c in cascades]))
        ctx.set(prog, "u_atlas_size", ctx.size(ATLAS))
        ctx.set(prog, "u_depth_scale", scene.camera.far)
        if self.compare == "hardware":
            ctx.bind_compare(prog, "u_atlas", ATLAS, 1)
        else:
            ctx.bind(prog, "u_atlas", ATLAS, 1, filter="nearest")
        ctx.geometry.fullscreen(prog)


class BlurPass(Pass):
    name = "csm.blur"
    description = "Separable depth-aware Gaussian blur of the shadow mask."
    shader_dir = SHADERS
    settings = SETTINGS

    def setup(self, builder, settings, profile):
        if not (shadows_enabled(settings) and settings["csm.blur"]):
            return
        builder.read(RAW_MASK)
        builder.create(BLUR_TMP, "rgba8", Size.internal(), view="mask")
        builder.create(MASK, "rgba8", Size.internal(), view="mask")
        builder.framebuffer("h", color=[BLUR_TMP], overwrite=True, samples_after=True)  # the vertical pass samples it
        builder.framebuffer("v", color=[MASK], overwrite=True)
        builder.program("blur", "fullscreen", "shadow_blur", {"BLUR_RADIUS": settings["csm.blur.radius"]})

    def execute(self, ctx, scene):
        prog = ctx.program("blur")
        ctx.set(prog, "u_depth_tolerance", ctx.settings["csm.blur.depth_tolerance"])
        mw, mh = ctx.size(MASK)
        for fb, source, step in (("h", RAW_MASK, (1.0 / mw, 0.0)), ("v", BLUR_TMP, (0.0, 1.0 / mh))):
            ctx.framebuffer(fb).use()
            ctx.bind(prog, "u_mask", source, 1, filter="nearest")
            ctx.set(prog, "u_step", step)
            ctx.geometry.fullscreen(prog)


class CascadesAOV(Pass):
    name = "csm.cascades"
    description = "Cascade-index visualisation AOV (culled unless requested)."
    shader_dir = SHADERS

    def setup(self, builder, settings, profile):
        if not shadows_enabled(settings):
            return
        depth_res, packed_scene = read_scene_depth(builder)
        self.depth_res = depth_res
        builder.consume(CASCADES)
        builder.create(CASCADES_AOV, "rgba8", Size.internal(), view="color")
        builder.framebuffer("aov", color=[CASCADES_AOV], clear=True)
        builder.program("debug", "fullscreen", "cascade_debug", {"SCENE_DEPTH_PACKED": packed_scene})

    def execute(self, ctx, scene):
        fbo = ctx.framebuffer("aov")
        fbo.use()
        fbo.clear(0.0, 0.0, 0.0, 1.0)
        cascades = ctx.consume(CASCADES)
        if cascades is None:
            return
        prog = ctx.program("debug")
        bind_cascade_lookup(ctx, prog, self.depth_res, cascades)
        ctx.geometry.fullscreen(prog)


PASSKIT_API = "1.1"  # the passkit plugin API this plugin is written for (docs/plugins.md)


@hookimpl
def passkit_passes():
    return [ShadowMapPass, MaskPass, BlurPass, CascadesAOV]
