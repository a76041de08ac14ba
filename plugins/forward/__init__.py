"""The forward reference pipeline (``forward``): every light per pixel, in one shading pass.

It is the correctness reference of every deferred pipeline and the
benchmark baseline: the same BRDF (:mod:`passkit.lighting`), light
convention and falloff as the light pre-pass, the ``lpp.falloff`` setting
included (:mod:`passkit.falloff`: linear or inverse-quadratic). Lights go to the shader in
uniform arrays of ``MAX_LIGHTS`` (two vec4 each), sized from the profile's
``max_fragment_uniform_vectors``; more lights than fit are drawn in further
batches added with blending (the multi-pass forward of ES 2.0 devices).
A frame with a shaped light (an area light's lobe, a ShapingAPI cone or focus:
:attr:`passkit.model.Light.shaped`) uses the ``SHAPED`` variant
instead: four vec4 per light, so fewer lights per batch; other frames keep the
two-vec4 program and its batch size.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from passkit import Pass, Pipeline, hookimpl
from passkit.resources import Size
from passkit.hdr import SCENE, scene_encoding, scene_format
from passkit.resources import SCENE_DEPTH
from passkit.lighting import encode_entry, light_entries, shape_entry
from passkit.sh import scene_sh_uniform
from passkit.shadows import ATLAS, LOOKUP, compare_mode, lookup_defines, shadow_light, shadows_enabled
from passkit.shadows import MASK as SHADOW_MASK
from passkit.falloff import LINEAR, PointFalloff
from passkit.falloff import SETTINGS as FALLOFF_SETTINGS
from passkit import surface_model
from passkit.surface_model import SETTINGS as SURFACE_SETTINGS

SHADERS = Path(__file__).parent / "shaders"
#: fragment uniform vectors the forward shader uses besides the light arrays (5 material constants, u_flip_back,
#: 2 material-variant parameters, u_eye, u_base, u_output_scale, u_light_count, u_sh[7] of sh.glsl, u_inv_size)
RESERVED_FRAGMENT_VECTORS = 20
#: the transparent variant's extra: the atlas lookup (u_shadow_world_to_atlas 4, u_shadow_tile, u_atlas_size)
#: instead of the mask's u_inv_size
TRANSPARENT_EXTRA_VECTORS = 5
MAX_LIGHTS_CAP = 32
#: point lights a blended surface is lit by besides every distant light: the nearest to its box
TRANSPARENT_POINT_LIGHTS = 8
#: vec4 per light: classic (position/direction + range, colour + exponent) and shaped (+ frame quaternion, shape)
VECTORS_PER_LIGHT, VECTORS_PER_SHAPED_LIGHT = 2, 4


def lights_per_batch(max_fragment_uniform_vectors: int, vectors_per_light: int = VECTORS_PER_LIGHT, reserved: int = RESERVED_FRAGMENT_VECTORS) -> int:
    """Lights one draw can take: ``vectors_per_light`` vec4 each, after the ``reserved`` material and camera uniforms."""
    return max(1, min(MAX_LIGHTS_CAP, (max_fragment_uniform_vectors - reserved) // vectors_per_light))


def write_light_batch(ctx, prog, arrays, start: int, size: int) -> int:
    """Write lights ``start .. start + size`` of ``arrays`` into the program's light arrays; returns the count."""
    count = len(arrays[0][start : start + size])
    for name, table in zip(("u_light_a", "u_light_b", "u_light_c", "u_light_d"), arrays):
        batch = np.zeros((size, 4), np.float32)
        batch[:count] = table[start : start + size]
        ctx.set(prog, name, batch)
    return count


def light_arrays(lights, shadowed=None, shaped: bool = False, falloff: PointFalloff = LINEAR) -> tuple[np.ndarray, ...]:
    """(a, b) uniform arrays, one row per entry (:func:`passkit.lighting.light_entries`):
    a = position + falloff radius (``falloff.radius``: the range, or the inverse-quadratic
    cut-off), or direction+0 (direction+-1 for the shadow-casting light ``shadowed``),
    b = colour + falloff exponent (or k), the UsdLux diffuse/specular multipliers carried as signs
    (:func:`passkit.lighting.encode_entry`). ``shaped``: also (c, d), the light's world
    frame as a quaternion and its shape row (:func:`passkit.lighting.shape_entry`;
    distant and unshaped lights get the identity and a shape that changes nothing)."""
    rows = []
    for light in lights:
        pos = light.direction if light.kind == "distant" else light.position
        rng = (-1.0 if light is shadowed else 0.0) if light.kind == "distant" else falloff.radius(light)
        extra = shape_entry(light) if shaped else ()
        for color, lights_diffuse, lights_specular in light_entries(light.color, light.diffuse, light.specular):
            rgb, e = encode_entry(color, falloff.parameter(light), lights_diffuse, lights_specular)
            rows.append([*pos, rng, *rgb, e, *extra])
    width = 4 * (VECTORS_PER_SHAPED_LIGHT if shaped else VECTORS_PER_LIGHT)
    table = np.array(rows, np.float32).reshape(-1, width)
    return tuple(table[:, i : i + 4] for i in range(0, width, 4))


class ForwardDepth(Pass):
    """Depth pre-pass: the scene depth the shadow mask needs before shading (and early-z for the batches)."""

    name = "forward.depth"
    description = "Depth pre-pass."
    shader_dir = SHADERS

    def setup(self, builder, settings, profile):
        builder.create("depth", "depth24", Size.internal(), view="depth")
        builder.framebuffer("depth", depth="depth", clear=True)
        builder.provide(SCENE_DEPTH, "depth")
        builder.program("depth", "mesh", "depth")

    def execute(self, ctx, data):
        ctx.clear("depth", depth=1.0)
        prog = ctx.program("depth")
        view_proj = ctx.camera().view_projection
        ctx.set_matrix(prog, "u_view_proj", view_proj)
        ctx.state(depth_test="<")
        ctx.geometry.draw(prog, ctx.scene, materials=False, view_proj=view_proj)


@dataclass(frozen=True)
class ShadeData:
    """What a forward shading pass decided in setup: the point falloff, whether the shadow light is
    shadowed, the lights one draw takes (by program: classic or ``SHAPED``), and for the transparent
    pass whether the atlas is compared in hardware."""

    falloff: PointFalloff
    shadows: bool
    max_lights: dict[bool, int]
    hardware_compare: bool = False


def _frame_lights(lights) -> tuple[list, bool]:
    """The lights a forward program shades (distant and point), and whether any is shaped (the ``SHAPED`` variant)."""
    shaded = [light for light in lights if light.kind in ("distant", "point")]
    return shaded, any(light.shaped for light in shaded)


class ForwardShade(Pass):
    name = "forward.shade"
    description = "All lights per pixel into the linear scene target, depth-tested against the pre-pass."
    shader_dir = SHADERS
    settings = (*FALLOFF_SETTINGS, *SURFACE_SETTINGS)  # shared with lpp: passkit.falloff, passkit.surface_model

    def setup(self, builder, settings, profile):
        falloff = PointFalloff.from_settings(settings)
        fmt, _ = scene_format(profile)
        builder.create(SCENE, fmt, Size.internal(), view="radiance", encoding=scene_encoding(profile))
        builder.framebuffer("main", color=[SCENE], depth="depth", depth_writes=False, clear=[SCENE])
        shadows = shadows_enabled(settings)
        if shadows:
            builder.read(SHADOW_MASK)
        vectors = profile.caps["max_fragment_uniform_vectors"]
        data = ShadeData(falloff, shadows, {False: lights_per_batch(vectors), True: lights_per_batch(vectors, VECTORS_PER_SHAPED_LIGHT)})
        for shaped, name in ((False, "shade"), (True, "shade_shaped")):
            builder.program(name, "mesh", "forward", {"MAX_LIGHTS": data.max_lights[shaped], "SHADOWS": int(shadows), "SHAPED": int(shaped),
                                                       **falloff.defines(), **surface_model.defines(settings)})
        return data

    def execute(self, ctx, data):
        scene = ctx.scene
        ctx.clear("main", color=(0.0, 0.0, 0.0, 1.0))  # colour only: the pre-pass owns the depth
        lights, shaped = _frame_lights(scene.lights)
        prog = ctx.program("shade_shaped" if shaped else "shade")
        if data.shadows:
            ctx.bind(prog, "u_shadow_mask", SHADOW_MASK, 1, filter="nearest")
            sw, sh = ctx.size(SHADOW_MASK)
            ctx.set(prog, "u_inv_size", (1.0 / sw, 1.0 / sh))
        view_proj = ctx.camera().view_projection
        ctx.set_matrix(prog, "u_view_proj", view_proj)
        ctx.uniforms(prog, u_eye=scene.camera.eye, u_sh=scene_sh_uniform(scene), u_output_scale=ctx.encoding(SCENE).scale)  # u_sh: SH ambient, or the DomeLight constant (sh.glsl)
        arrays = light_arrays(lights, shadow_light(scene) if data.shadows else None, shaped, data.falloff)
        size = data.max_lights[shaped]
        for index, start in enumerate(range(0, max(len(arrays[0]), 1), size)):
            count = write_light_batch(ctx, prog, arrays, start, size)
            ctx.set(prog, "u_light_count", count)
            ctx.set(prog, "u_base", 1.0 if index == 0 else 0.0)
            ctx.state(depth_test="<=", blend=None if index == 0 else ("one", "one"))  # later batches add
            ctx.geometry.draw(prog, scene, view_proj=view_proj)


class ForwardTransparent(Pass):
    """Blended surfaces (``opacity < 1`` without a threshold) over the scene target, back to front.

    After the opaque passes of either pipeline: each blended copy (mesh, or instance of
    one) is drawn in its own draw, sorted by the view depth of its box centre (farthest
    first), depth-tested against the opaque depth without writing it, and composited with
    the premultiplied "over" (``ONE, ONE_MINUS_SRC_ALPHA``): the surface's lit colour,
    emission and ambient times its opacity, plus the scene behind times one minus it.
    Lit per copy by every distant light (the shadow light through the atlas itself,
    one cascade per copy, :class:`passkit.shadows.ShadowLookup`) and the
    :data:`TRANSPARENT_POINT_LIGHTS` point lights nearest its box, within the program's
    uniform budget. Triangles of one copy are not sorted.
    """

    name = "forward.transparent"
    description = "Blended surfaces over the scene target, back to front, premultiplied over."
    shader_dir = SHADERS
    settings = (*FALLOFF_SETTINGS, *SURFACE_SETTINGS)  # shared with lpp: passkit.falloff, passkit.surface_model

    def setup(self, builder, settings, profile):
        falloff = PointFalloff.from_settings(settings)
        builder.write(SCENE)
        builder.framebuffer("over", color=[SCENE], depth="depth", depth_writes=False)
        shadows = shadows_enabled(settings)
        defines = {"TRANSPARENT": 1, "SHADOWS": int(shadows), **falloff.defines(), **surface_model.defines(settings)}
        hardware = False
        if shadows:
            hardware = compare_mode(settings, profile, self.name) == "hardware"
            builder.read(ATLAS, compare=hardware)
            builder.consume(LOOKUP, optional=True)
            defines.update(SHADOW_WORLD_LOOKUP=1, **lookup_defines(settings, profile, self.name))
        vectors = profile.caps["max_fragment_uniform_vectors"]
        reserved = RESERVED_FRAGMENT_VECTORS + TRANSPARENT_EXTRA_VECTORS
        max_lights = {False: lights_per_batch(vectors, VECTORS_PER_LIGHT, reserved), True: lights_per_batch(vectors, VECTORS_PER_SHAPED_LIGHT, reserved)}
        for shaped, name in ((False, "transparent"), (True, "transparent_shaped")):
            builder.program(name, "mesh", "forward", {**defines, "MAX_LIGHTS": max_lights[shaped], "SHAPED": int(shaped)})
        return ShadeData(falloff, shadows, max_lights, hardware)

    def execute(self, ctx, data):
        scene = ctx.scene
        if not any(p.material.blended for m in scene.meshes for p in m.parts):
            return
        ctx.use("over")  # depth attached for testing only
        lights, shaped = _frame_lights(scene.lights)
        prog = ctx.program("transparent_shaped" if shaped else "transparent")
        camera = ctx.camera()
        ctx.set_matrix(prog, "u_view_proj", camera.view_projection)
        ctx.uniforms(prog, u_eye=scene.camera.eye, u_sh=scene_sh_uniform(scene), u_output_scale=ctx.encoding(SCENE).scale, u_base=1.0)
        lookup = ctx.consume(LOOKUP) if data.shadows else None
        if lookup is not None:
            if data.hardware_compare:
                ctx.bind_compare(prog, "u_atlas", ATLAS, 1)
            else:
                ctx.bind(prog, "u_atlas", ATLAS, 1, filter="nearest")
            ctx.set(prog, "u_atlas_size", lookup.atlas_size)
        shadowed = shadow_light(scene) if lookup is not None else None
        size = data.max_lights[shaped]

        def per_copy(mesh, copy):
            lo, hi = mesh.instance_bounds[copy]
            arrays = light_arrays(nearest_lights(lights, lo, hi, size, data.falloff), shadowed, shaped, data.falloff)
            ctx.set(prog, "u_light_count", write_light_batch(ctx, prog, arrays, 0, size))
            if data.shadows:
                shadow = lookup.object_uniforms(lo, hi) if lookup is not None else {"u_shadow_tile": np.zeros(4)}
                for name, value in shadow.items():
                    if name == "u_shadow_world_to_atlas":
                        ctx.set_matrix(prog, name, value)
                    else:
                        ctx.set(prog, name, value)

        ctx.state(depth_test="<=", blend=("one", "one_minus_src_alpha"))  # premultiplied over
        ctx.geometry.draw_blended(prog, scene, camera.view, camera.view_projection, per_copy)


def nearest_lights(lights, lo, hi, limit: int, falloff: PointFalloff = LINEAR) -> list:
    """Every distant light, then the point lights whose falloff radius (``falloff.radius``) reaches the box (lo, hi), nearest first, ``limit`` in all."""
    distant = [light for light in lights if light.kind == "distant"]
    centre = (np.asarray(lo) + np.asarray(hi)) / 2
    reach = []
    for light in lights:
        if light.kind == "point":
            gap = float(np.linalg.norm(np.maximum(np.maximum(lo - light.position, light.position - hi), 0.0)))
            if gap < falloff.radius(light):
                reach.append((float(np.linalg.norm(light.position - centre)), light))
    reach.sort(key=lambda item: item[0])
    return (distant + [light for _, light in reach[:TRANSPARENT_POINT_LIGHTS]])[:limit]


@dataclass(frozen=True)
class NormalsData:
    """``forward.normals``' data: whether the normals are encoded into rgba8 (no half-float targets)."""

    encode: bool


class ForwardNormals(Pass):
    """The ``normals`` AOV: world-space unit normals (``n * 0.5 + 0.5`` in an rgba8 target).

    Nothing in the pipeline reads it, so the graph culls it unless ``--aov normals`` asks for it.
    """

    name = "forward.normals"
    description = "World-space normals AOV (culled unless requested)."
    shader_dir = SHADERS

    def setup(self, builder, settings, profile):
        encode = not profile.caps["color_half_float"]
        builder.create("normals", "rgba8" if encode else "rgba16f", Size.internal(), view="normal")
        builder.create("normals_depth", "depth24", Size.internal(), view="depth")
        builder.framebuffer("aov", color=["normals"], depth="normals_depth", clear=True)
        builder.program("normals", "mesh", "normals")
        return NormalsData(encode)

    def execute(self, ctx, data):
        ctx.clear("aov", color=(0.0, 0.0, 0.0, 0.0), depth=1.0)
        prog = ctx.program("normals")
        view_proj = ctx.camera().view_projection
        ctx.set_matrix(prog, "u_view_proj", view_proj)
        ctx.set(prog, "u_encode", 1.0 if data.encode else 0.0)
        ctx.state(depth_test="<")
        ctx.geometry.draw(prog, ctx.scene, materials=False, view_proj=view_proj)



PASSKIT_API = "1.2"  # the passkit plugin API this plugin is written for (docs/plugins.md)


@hookimpl
def passkit_passes():
    return [ForwardDepth, ForwardShade, ForwardTransparent, ForwardNormals]


@hookimpl
def passkit_pipelines():
    return [
        Pipeline(
            "forward",
            (
                "forward.depth", "csm.shadowmap", "csm.mask", "csm.blur", "csm.cascades", "forward.shade", "shlight.dome", "forward.transparent", "forward.normals",
                "post.bloom", "post.bloom_add", "post.tonemap", "post.photofilter", "post.present",
            ),
            description="Forward reference: depth pre-pass, shadows, every light per pixel, blended surfaces back to front, then HDR post.",
        )
    ]
