"""Cascaded shadow maps with blur (``csm``), for the shadow-casting directional light.

Passes, in dependency order (used by ``lpp`` and ``forward``):

``csm.shadowmap``
    casters into one atlas of ``csm.cascades`` tiles of ``csm.size``\\ :sup:`2`
    (side by side), culled per cascade, with constant and slope-scaled bias;
``csm.mask``
    screen-space deferred shadow mask at the internal size: position from
    depth, cascade by view depth, 2x2 PCF compare (hardware or in the shader),
    drawn inside the screen rectangle the scene's meshes can cover (:mod:`passkit_csm.coverage`);
``csm.blur``
    separable, depth-aware Gaussian blur of the mask (``csm.blur``), inside the same rectangle;
``csm.cascades``
    the cascade-index AOV (culled unless ``--aov shadow_cascades``).

Which light: the first DistantLight, in stage traversal order, with UsdLux's
ShadowAPI ``inputs:shadow:enable = true`` (:func:`passkit.shadows.shadow_light`).
Only its direct light is multiplied by the mask; other lights are unshadowed.
Cascade math: :mod:`passkit_csm.cascades`.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from passkit import SCENE_DEPTH, DrawState, FullscreenDraw, Pass, Setting, declare_fullscreen, format_info, hookimpl
from passkit.depth import projection_uniforms
from passkit.resources import Size
from passkit.shadows import ATLAS, LOOKUP, MASK, ShadowLookup, compare_mode, lookup_defines, shadow_light, shadows_enabled, storage

from .cascades import Cascade, aabb_corners, casters_visible, fit_cascades, shared_basis
from .coverage import NOTHING, covered_rect
from .display import atlas_view

SHADERS = Path(__file__).parent / "shaders"
ATLAS_DEPTH, RAW_MASK, BLUR_TMP, CASCADES_AOV = "shadow_atlas_depth", "shadow_mask_raw", "shadow_mask_tmp", "shadow_cascades"
#: frame data: this frame's list of :class:`~passkit_csm.cascades.Cascade` (fitted once, by csm.shadowmap)
CASCADES = "csm.cascades"
#: frame data: the pixel rectangle csm.mask drew (:func:`passkit_csm.coverage.covered_rect`); outside it the mask is NOTHING
COVERED = "csm.covered"
MAX_CASCADES = 4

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


#: the shadow mask where nothing is shadowed (and where no shadow light shines this frame)
LIT = (1.0, 1.0, 1.0, 1.0)


def scene_depth_input(builder) -> tuple[tuple[str, str, str], int]:
    """The pipeline's :data:`~passkit.resources.SCENE_DEPTH` as a full-screen input on ``u_scene_depth``
    (nearest), and SCENE_DEPTH_PACKED: 1 when it is a colour target holding linear view depth in R (a
    packed G-buffer), 0 for a depth texture."""
    return ("u_scene_depth", SCENE_DEPTH, "nearest"), int(not format_info(builder.format_of(SCENE_DEPTH)).depth)


def _padded(values, fill=0.0) -> list:
    return list(values) + [fill] * (MAX_CASCADES - len(values))


def set_cascade_lookup(ctx, prog, cascades: list[Cascade]) -> None:
    """The uniforms every screen-space cascade lookup needs besides the scene depth: projection, splits, count."""
    depth_u, ray_u = projection_uniforms(ctx.camera().projection)
    ctx.uniforms(prog, u_proj_depth=depth_u, u_proj_ray=ray_u, u_splits=_padded([c.far for c in cascades]), u_count=float(len(cascades)))


def frame_cascades(ctx, scene) -> list[Cascade]:
    """The cascades of ``scene``'s shadow light for this frame's camera and settings.

    ``csm.shadowmap`` fits them once a frame and publishes them (frame data ``csm.cascades``);
    the mask and the cascade AOV consume them.
    """
    light = shadow_light(scene)
    view, proj = ctx.camera()
    cam = scene.camera
    far = min(ctx.settings["csm.distance"], cam.far)
    return fit_cascades(
        view, proj, light.direction, cam.near, far, ctx.settings["csm.cascades"], ctx.settings["csm.lambda"],
        ctx.settings["csm.size"], scene.bounds,
    )


class ShadowPass(Pass):
    """What the csm passes share: their shaders, and declaring nothing (so the graph culls them) with
    ``csm.enable`` off. A pass declares in :meth:`declare` and returns its data from it."""

    shader_dir = SHADERS
    settings = SETTINGS

    def setup(self, builder, settings, profile):
        return self.declare(builder, settings, profile) if shadows_enabled(settings) else None

    def declare(self, builder, settings, profile):
        raise NotImplementedError


@dataclass
class ShadowMapData:
    """``csm.shadowmap``'s data: the atlas storage and its caches over the graph's frames."""

    storage: str  # "depth" or "packed" (passkit.shadows.storage)
    casters: tuple = (None, [], None, None)  # (scene, casters, their AABB corners, mergeable) of the last scene
    fit: tuple = (None, [])  # (inputs key, cascades) of the last fit
    lookup: tuple = (None, None, None)  # (cascades, receiver texels, ShadowLookup) of the last frame
    plan: tuple = (None, None, [])  # (casters' scene, cascades, CascadeDraws of each) of the last frame
    seen: tuple = (None, {})  # (cascades, {id(caster): (caster, which cascades see it)}): ShadowMapPass.visibility


@dataclass(frozen=True)
class CascadeDraws:
    """What one cascade draws: its cascade, its view-projection (world -> clip), the static casters it
    sees (merged), whether it sees a moving rigid caster (the moving batch, all of them), and the
    other casters it sees as a scene of their own (``None`` when none), drawn through their variants."""

    cascade: Cascade
    view_proj: np.ndarray
    static: list
    moving: bool
    others: object


class ShadowMapPass(ShadowPass):
    name = "csm.shadowmap"
    description = "Shadow casters into the cascade atlas (culled per cascade, depth bias)."

    def declare(self, builder, settings, profile):
        n, size = settings["csm.cascades"], settings["csm.size"]
        data = ShadowMapData(storage(profile))
        atlas = Size.fixed(size * n, size)
        if data.storage == "depth":
            builder.create(ATLAS, "depth24", atlas, view=atlas_view)
            builder.framebuffer("atlas", depth=ATLAS, clear=True)
        else:
            builder.create(ATLAS, "rgba8", atlas, view=atlas_view)
            builder.create(ATLAS_DEPTH, "depth24", atlas, view=atlas_view)
            builder.framebuffer("atlas", color=[ATLAS], depth=ATLAS_DEPTH, clear=True)
        builder.program("depth", "mesh", "shadow_depth", {"SHADOW_PACKED": int(data.storage == "packed")})
        builder.publish(CASCADES)
        builder.publish(LOOKUP)
        return data

    @staticmethod
    def fitted(ctx, scene, data: ShadowMapData) -> list[Cascade]:
        """:func:`frame_cascades`, refitted only when its inputs change (camera, light, bounds, settings, size)."""
        view, proj = ctx.camera()
        light = shadow_light(scene)
        key = b"".join(np.ascontiguousarray(a, np.float64).tobytes() for a in (view, proj, light.direction, scene.bounds, [scene.camera.near, scene.camera.far]))
        key += repr(tuple(ctx.settings[k] for k in ("csm.distance", "csm.cascades", "csm.lambda", "csm.size"))).encode()
        if data.fit[0] != key:
            data.fit = (key, frame_cascades(ctx, scene))
        return data.fit[1]

    @staticmethod
    def casters(scene, data: ShadowMapData) -> tuple[list, np.ndarray, np.ndarray]:
        """The scene's shadow casters (proxies substituted) and their world AABB corners, once per scene.

        A skinned caster's box is taken from its skinned points at this time code; the
        third list says which casters the merged batch can hold (:func:`mergeable`).
        """
        if data.casters[0] is not scene:
            meshes = [m.shadow_proxy or m for m in scene.meshes if m.casts_shadow]
            boxes = np.array([m.world_bounds for m in meshes]).reshape(-1, 2, 3)
            data.casters = (scene, meshes, aabb_corners(boxes[:, 0], boxes[:, 1]), np.array([mergeable(m) for m in meshes], bool))
        return data.casters[1], data.casters[2], data.casters[3]

    @classmethod
    def plan(cls, scene, cascades: list[Cascade], data: ShadowMapData) -> tuple[list[CascadeDraws], list]:
        """Each cascade's :class:`CascadeDraws` (the cascades that see no caster left out) and the moving
        rigid casters, kept while the scene and the fit are the same ones: a static frame culls once."""
        casters, corners, merge = cls.casters(scene, data)
        moving_mask = merge & np.array([m.animated for m in casters], bool)  # rigid and moving: their own batch, rewritten as they move
        moving = [m for m, keep in zip(casters, moving_mask) if keep]
        if data.plan[0] is not scene or data.plan[1] is not cascades:
            draws, subsets = [], {}  # one scene per distinct list of other casters: the geometry's caches hold across cascades
            visible = cls.visibility(cascades, casters, corners, data)
            for cascade, seen in zip(cascades, visible):
                if not seen.any():
                    continue
                others = seen & ~merge
                if others.any() and others.tobytes() not in subsets:
                    subsets[others.tobytes()] = replace(scene, meshes=[m for m, keep in zip(casters, others) if keep])
                draws.append(CascadeDraws(
                    cascade, cascade.light_proj @ cascade.light_view, [m for m, keep in zip(casters, seen & merge & ~moving_mask) if keep],
                    bool((moving_mask & seen).any()), subsets.get(others.tobytes()),
                ))
            data.plan = (scene, cascades, draws)
        return data.plan[2], moving

    @staticmethod
    def visibility(cascades: list[Cascade], casters: list, corners: np.ndarray, data: ShadowMapData) -> np.ndarray:
        """(cascades, casters) bool: which cascades see each caster (:func:`casters_visible`), tested once per
        caster object and fit. A caster the sync left as it was (the same object: a static mesh) keeps its
        answer while the fit holds; a moved or re-posed one is a new object and is tested again."""
        known = data.seen[1] if data.seen[0] is cascades else {}
        rows = [known.get(id(m)) for m in casters]
        fresh = [i for i, (m, row) in enumerate(zip(casters, rows)) if row is None or row[0] is not m]
        if fresh:
            tested = np.array([casters_visible(c, corners[fresh]) for c in cascades]).reshape(len(cascades), len(fresh))
            for j, i in enumerate(fresh):
                rows[i] = (casters[i], tested[:, j])
        data.seen = (cascades, {id(m): row for m, row in zip(casters, rows)})
        return np.array([row[1] for row in rows], bool).reshape(len(casters), len(cascades)).T

    @staticmethod
    def lookup(ctx, scene, cascades: list[Cascade], data: ShadowMapData) -> ShadowLookup:
        """This frame's :class:`~passkit.shadows.ShadowLookup`, made again only when the fit, the camera's view or the bias change."""
        texels, view = ctx.settings["csm.bias.receiver"], scene.camera.view
        old = data.lookup
        if old[0] is not cascades or old[1] != texels or not np.array_equal(old[2].view, view):
            data.lookup = (cascades, texels, ShadowLookup(
                world_to_atlas=np.array([c.world_to_atlas for c in cascades]), far=np.array([c.far for c in cascades]),
                receiver_bias=np.array([texels * c.texel / c.depth_range for c in cascades]), view=view, atlas_size=ctx.size(ATLAS),
            ))
        return data.lookup[2]

    def execute(self, ctx, data):
        scene = ctx.scene
        ctx.clear("atlas", color=LIT, depth=1.0)
        if shadow_light(scene) is None:
            return
        cascades = self.fitted(ctx, scene, data)
        ctx.publish(CASCADES, cascades)
        ctx.publish(LOOKUP, self.lookup(ctx, scene, cascades, data))
        prog = ctx.program("depth")
        size = ctx.settings["csm.size"]
        draws, moving = self.plan(scene, cascades, data)
        depth_only = DrawState(depth_test="<", polygon_offset=(ctx.settings["csm.bias.slope"], ctx.settings["csm.bias.constant"]))
        ctx.state(depth_only)
        for d in draws:
            ctx.use("atlas", viewport=(d.cascade.index * size, 0, size, size))
            ctx.set_matrix(prog, "u_view_proj", d.view_proj)
            with ctx.count(f"casters_{d.cascade.index}"):
                if d.static or d.moving:  # one draw for every static caster the cascade sees, one for the moving ones
                    ctx.set_matrix(prog, "u_model", np.eye(4))
                    # merged casters are single-sided (mergeable): both faces cast, as in Storm's shadow pass, unless
                    # scene.cull_back_faces (docs/attributes.md "Back faces")
                    ctx.state(depth_only, cull="back" if ctx.geometry.cull_back_faces else None)
                    if d.static:
                        ctx.geometry.merged(d.static).draw(prog)
                    if d.moving:  # all of them, so the batch is the same one each cascade and frame
                        ctx.geometry.merged(moving).draw(prog)
                    ctx.state(depth_only)
                if d.others is not None:  # skinned, instanced, double-sided, cut-out or partly blended casters, through their variants
                    ctx.geometry.draw(prog, d.others, materials=False, view_proj=d.view_proj)
        ctx.use("atlas")  # the whole atlas again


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


@dataclass(frozen=True)
class LookupData:
    """The data of a full-screen pass looking cascades up: its draw, and whether the atlas is compared in hardware."""

    draw: FullscreenDraw
    hardware_compare: bool = False


@dataclass
class MaskData:
    """``csm.mask``'s data: its draw, whether the atlas is compared in hardware, and caches over frames:
    the scene's mesh box corners and the covered rectangle of the last frame."""

    draw: FullscreenDraw
    hardware_compare: bool = False
    boxes: tuple = (None, None)  # (scene, (N, 8, 4) corners of its meshes' world boxes)
    covered: tuple = (None, None, None)  # (the corners it was made from, view-projection bytes and size, rectangle)
    coords: tuple = (None, None, None, None)  # (cascades, view, receiver texels, lookup uniforms)

    def lookup(self, cascades: list[Cascade], view: np.ndarray, texels: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The mask's cascade uniforms, made again only when the fit, the view or the bias change: view space -> the
        light basis (4, 4), and each cascade's scale and offset (MAX_CASCADES, 3; the offset's z less the receiver bias)."""
        old = self.coords
        if old[0] is not cascades or old[2] != texels or not np.array_equal(old[1], view):
            basis, scale, offset = shared_basis(cascades)
            offset[:, 2] -= [texels * c.texel / c.depth_range for c in cascades]  # the receiver bias, in atlas depth units
            pad = np.zeros((MAX_CASCADES - len(cascades), 3))
            self.coords = (cascades, np.array(view), texels, (basis @ np.linalg.inv(view), np.vstack([scale, pad]), np.vstack([offset, pad])))
        return self.coords[3]

    def rect(self, ctx, scene, size: tuple[int, int]) -> tuple[int, int, int, int]:
        """:func:`~passkit_csm.coverage.covered_rect` of the scene's meshes for this frame's camera and the mask's ``size``."""
        if self.boxes[0] is not scene:
            bounds = np.array([m.world_bounds for m in scene.meshes], np.float64).reshape(-1, 2, 3)
            self.boxes = (scene, aabb_corners(bounds[:, 0], bounds[:, 1]))
        view_proj = np.asarray(ctx.camera().view_projection, np.float64)
        key = (view_proj.tobytes(), tuple(size))
        if self.covered[0] is not self.boxes[1] or self.covered[1] != key:
            self.covered = (self.boxes[1], key, covered_rect(self.boxes[1], view_proj, size))
        return self.covered[2]


class MaskPass(ShadowPass):
    name = "csm.mask"
    description = "Deferred shadow mask: position from depth, cascade select, 2x2 PCF compare."

    def declare(self, builder, settings, profile):
        hardware = compare_mode(settings, profile) == "hardware"
        depth, packed_scene = scene_depth_input(builder)
        builder.consume(CASCADES)
        out = RAW_MASK if settings["csm.blur"] else MASK
        defines = {"MAX_CASCADES": MAX_CASCADES, "SCENE_DEPTH_PACKED": packed_scene, **lookup_defines(settings, profile, self.name)}
        draw = declare_fullscreen(
            builder, "shadow_mask", out, inputs=[depth, ("u_atlas", ATLAS, "compare" if hardware else "nearest")],
            create={"format": "rgba8", "size": Size.internal(), "view": "mask"}, defines=defines, framebuffer="mask", program="mask", clear=NOTHING,
        )
        builder.publish(COVERED)
        return MaskData(draw, hardware)

    def execute(self, ctx, data):
        scene = ctx.scene
        cascades = ctx.consume(CASCADES)
        if cascades is None:  # no shadow light this frame: the mask stays lit
            ctx.clear(data.draw.framebuffer, color=LIT)
            return
        rect = data.rect(ctx, scene, ctx.size(RAW_MASK if ctx.settings["csm.blur"] else MASK))
        ctx.publish(COVERED, rect)
        prog = data.draw.begin(ctx)  # cleared to NOTHING: what the shader writes where no mesh can be
        set_cascade_lookup(ctx, prog, cascades)
        view_to_light, scale, offset = data.lookup(cascades, scene.camera.view, ctx.settings["csm.bias.receiver"])
        ctx.set_matrix(prog, "u_view_to_light", view_to_light)
        ctx.uniforms(prog, u_cascade_scale=scale, u_cascade_offset=offset, u_atlas_size=ctx.size(ATLAS), u_depth_scale=scene.camera.far)
        ctx.draw_fullscreen(prog, rect)


class BlurPass(ShadowPass):
    name = "csm.blur"
    description = "Separable depth-aware Gaussian blur of the shadow mask."

    def declare(self, builder, settings, profile):
        if not settings["csm.blur"]:
            return None
        builder.read(RAW_MASK)
        builder.create(BLUR_TMP, "rgba8", Size.internal(), view="mask")
        builder.create(MASK, "rgba8", Size.internal(), view="mask")
        # both cleared to NOTHING and drawn inside the mask's covered rectangle: outside it every tap reads
        # NOTHING (depth 0), and the blur of NOTHING over NOTHING is NOTHING
        builder.framebuffer("h", color=[BLUR_TMP], clear=True, samples_after=True)  # the vertical pass samples it
        builder.framebuffer("v", color=[MASK], clear=True)
        builder.consume(COVERED)
        builder.program("blur", "fullscreen", "shadow_blur", {"BLUR_RADIUS": settings["csm.blur.radius"]})
        return None

    def execute(self, ctx, data):
        prog = ctx.program("blur")
        ctx.set(prog, "u_depth_tolerance", ctx.settings["csm.blur.depth_tolerance"])
        rect = ctx.consume(COVERED)  # None (no shadow light): the whole mask
        mw, mh = ctx.size(MASK)
        for fb, source, step in (("h", RAW_MASK, (1.0 / mw, 0.0)), ("v", BLUR_TMP, (0.0, 1.0 / mh))):
            ctx.clear(fb, color=NOTHING)
            ctx.bind(prog, "u_mask", source, 1, filter="nearest")
            ctx.set(prog, "u_step", step)
            ctx.draw_fullscreen(prog, rect)


class CascadesAOV(ShadowPass):
    name = "csm.cascades"
    description = "Cascade-index visualisation AOV (culled unless requested)."
    settings = ()

    def declare(self, builder, settings, profile):
        depth, packed_scene = scene_depth_input(builder)
        builder.consume(CASCADES)
        return LookupData(declare_fullscreen(
            builder, "cascade_debug", CASCADES_AOV, inputs=[depth], create={"format": "rgba8", "size": Size.internal(), "view": "color"},
            defines={"SCENE_DEPTH_PACKED": packed_scene}, framebuffer="aov", program="debug", clear=(0.0, 0.0, 0.0, 1.0),
        ))

    def execute(self, ctx, data):
        cascades = ctx.consume(CASCADES)
        if cascades is None:
            data.draw.target(ctx)
            return
        prog = data.draw.begin(ctx)
        set_cascade_lookup(ctx, prog, cascades)
        ctx.draw_fullscreen(prog)


PASSKIT_API = "1.2"  # the passkit plugin API this plugin is written for (docs/plugins.md)


@hookimpl
def passkit_passes():
    return [ShadowMapPass, MaskPass, BlurPass, CascadesAOV]
