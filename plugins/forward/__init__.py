"""The forward reference pipeline (``forward``): every light per pixel, in one shading pass.

It is the correctness reference of every deferred pipeline and the
benchmark baseline: the same BRDF (:mod:`passkit.core.lighting`), light
convention and falloff as the light pre-pass. Lights go to the shader in
uniform arrays of ``MAX_LIGHTS`` (two vec4 each), sized from the profile's
``max_fragment_uniform_vectors``; more lights than fit are drawn in further
batches added with blending (the multi-pass forward of ES 2.0 devices).
"""

from __future__ import annotations

from pathlib import Path

import moderngl
import numpy as np

from passkit import Pass, Pipeline, hookimpl
from passkit.core.geometry import gl_matrix
from passkit.core.graph import Size
from passkit.core.hdr import SCENE, scene_format
from passkit.core.lighting import encode_entry, light_entries
from passkit.core.sh import scene_sh_uniform
from passkit.core.shadows import MASK as SHADOW_MASK
from passkit.core.shadows import shadow_light, shadows_enabled

SHADERS = Path(__file__).parent / "shaders"
#: fragment uniform vectors the forward shader uses besides the light arrays
#: (5 material, u_eye, u_base, u_output_scale, u_light_count, u_sh[7] of sh.glsl, u_inv_size)
RESERVED_FRAGMENT_VECTORS = 17
MAX_LIGHTS_CAP = 32


def lights_per_batch(max_fragment_uniform_vectors: int) -> int:
    """Lights one draw can take: two vec4 each, after the material and camera uniforms."""
    return max(1, min(MAX_LIGHTS_CAP, (max_fragment_uniform_vectors - RESERVED_FRAGMENT_VECTORS) // 2))


def light_arrays(lights, shadowed=None) -> tuple[np.ndarray, np.ndarray]:
    """(a, b) uniform arrays, one row per entry (:func:`passkit.core.lighting.light_entries`):
    a = position+range, or direction+0 (direction+-1 for the shadow-casting light ``shadowed``),
    b = colour+falloff exponent, the UsdLux diffuse/specular multipliers carried as signs
    (:func:`passkit.core.lighting.encode_entry`)."""
    rows_a, rows_b = [], []
    for light in lights:
        pos = light.direction if light.kind == "distant" else light.position
        rng = (-1.0 if light is shadowed else 0.0) if light.kind == "distant" else light.range
        for color, lights_diffuse, lights_specular in light_entries(light.color, light.diffuse, light.specular):
            rgb, e = encode_entry(color, light.falloff_exponent, lights_diffuse, lights_specular)
            rows_a.append([*pos, rng])
            rows_b.append([*rgb, e])
    return np.array(rows_a, np.float32).reshape(-1, 4), np.array(rows_b, np.float32).reshape(-1, 4)


class ForwardDepth(Pass):
    """Depth pre-pass: the scene depth the shadow mask needs before shading (and early-z for the batches)."""

    name = "forward.depth"
    description = "Depth pre-pass."
    shader_dir = SHADERS

    def setup(self, builder, settings, profile):
        builder.create("depth", "depth24", Size.internal(), view="depth")
        builder.framebuffer("depth", depth="depth")
        builder.program("depth", "mesh", "depth")

    def execute(self, ctx, scene):
        fbo = ctx.framebuffer("depth")
        fbo.use()
        fbo.clear(depth=1.0)
        prog = ctx.program("depth")
        view, proj = ctx.view_projection(ctx.profile.backbuffer[0] / ctx.profile.backbuffer[1])
        prog["u_view_proj"].write(gl_matrix(proj @ view))
        ctx.gl.enable(moderngl.DEPTH_TEST)
        ctx.geometry.draw(prog, scene, materials=False, view_proj=proj @ view)
        ctx.gl.disable(moderngl.DEPTH_TEST)


class ForwardShade(Pass):
    name = "forward.shade"
    description = "All lights per pixel into the linear scene target, depth-tested against the pre-pass."
    shader_dir = SHADERS

    def setup(self, builder, settings, profile):
        fmt, _ = scene_format(profile)
        builder.create(SCENE, fmt, Size.internal(), view="radiance")
        builder.framebuffer("main", color=[SCENE], depth="depth", depth_writes=False)
        self.shadows = shadows_enabled(settings)
        if self.shadows:
            builder.read(SHADOW_MASK)
        self.max_lights = lights_per_batch(profile.caps["max_fragment_uniform_vectors"])
        builder.program("shade", "mesh", "forward", {"MAX_LIGHTS": self.max_lights, "SHADOWS": int(self.shadows)})

    def execute(self, ctx, scene):
        gl = ctx.gl
        fbo = ctx.framebuffer("main")
        fbo.use()
        fbo.depth_mask = False  # the pre-pass owns the depth
        fbo.clear(0.0, 0.0, 0.0, 1.0)
        prog = ctx.program("shade")
        if self.shadows:
            ctx.bind(prog, "u_shadow_mask", SHADOW_MASK, 1, filter="nearest")
            sw, sh = ctx.size(SHADOW_MASK)
            ctx.set(prog, "u_inv_size", (1.0 / sw, 1.0 / sh))
        w, h = ctx.size(SCENE)
        view, proj = ctx.view_projection(ctx.profile.backbuffer[0] / ctx.profile.backbuffer[1])
        prog["u_view_proj"].write(gl_matrix(proj @ view))
        ctx.set(prog, "u_eye", scene.camera.eye)
        ctx.set(prog, "u_sh", scene_sh_uniform(scene))  # SH ambient, or the DomeLight constant (sh.glsl)
        ctx.set(prog, "u_output_scale", scene_format(ctx.profile)[1])
        lights = [light for light in scene.lights if light.kind in ("distant", "sphere")]
        all_a, all_b = light_arrays(lights, shadow_light(scene) if self.shadows else None)
        batches = [(all_a[i : i + self.max_lights], all_b[i : i + self.max_lights]) for i in range(0, len(all_a), self.max_lights)]
        batches = batches or [(all_a, all_b)]
        gl.enable(moderngl.DEPTH_TEST)
        for index, (a, b) in enumerate(batches):
            batch = a
            pad = np.zeros((self.max_lights - len(batch), 4), np.float32)
            prog["u_light_a"].write(np.vstack([a, pad]).tobytes())
            prog["u_light_b"].write(np.vstack([b, pad]).tobytes())
            ctx.set(prog, "u_light_count", len(batch))
            ctx.set(prog, "u_base", 1.0 if index == 0 else 0.0)
            gl.depth_func = "<="
            if index == 0:
                gl.disable(moderngl.BLEND)
            else:
                gl.enable(moderngl.BLEND)
                gl.blend_func = moderngl.ONE, moderngl.ONE
            ctx.geometry.draw(prog, scene, view_proj=proj @ view)
        fbo.depth_mask = True
        gl.disable(moderngl.BLEND)
        gl.disable(moderngl.DEPTH_TEST)
        gl.depth_func = "<"


class ForwardNormals(Pass):
    """The ``normals`` AOV: world-space unit normals (``n * 0.5 + 0.5`` in an rgba8 target).

    Nothing in the pipeline reads it, so the graph culls it unless ``--aov normals`` asks for it.
    """

    name = "forward.normals"
    description = "World-space normals AOV (culled unless requested)."
    shader_dir = SHADERS

    def setup(self, builder, settings, profile):
        self.encode = not profile.caps["color_half_float"]
        builder.create("normals", "rgba8" if self.encode else "rgba16f", Size.internal(), view="normal")
        builder.create("normals_depth", "depth24", Size.internal(), view="depth")
        builder.framebuffer("aov", color=["normals"], depth="normals_depth")
        builder.program("normals", "mesh", "normals")

    def execute(self, ctx, scene):
        fbo = ctx.framebuffer("aov")
        fbo.use()
        fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
        prog = ctx.program("normals")
        view, proj = ctx.view_projection(ctx.profile.backbuffer[0] / ctx.profile.backbuffer[1])
        prog["u_view_proj"].write(gl_matrix(proj @ view))
        prog["u_encode"].value = 1.0 if self.encode else 0.0
        ctx.gl.enable(moderngl.DEPTH_TEST)
        ctx.geometry.draw(prog, scene, materials=False, view_proj=proj @ view)
        ctx.gl.disable(moderngl.DEPTH_TEST)



@hookimpl
def passkit_passes():
    return [ForwardDepth, ForwardShade, ForwardNormals]


@hookimpl
def passkit_pipelines():
    return [
        Pipeline(
            "forward",
            (
                "forward.depth", "csm.shadowmap", "csm.mask", "csm.blur", "csm.cascades", "forward.shade", "forward.normals",
                "post.bloom", "post.bloom_add", "post.tonemap", "post.photofilter", "post.present",
            ),
            description="Forward reference: depth pre-pass, shadows, every light per pixel, then HDR post.",
        )
    ]
