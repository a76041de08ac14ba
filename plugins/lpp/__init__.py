"""The Light Pre-Pass pipeline (``lpp``) of "Light Pre Pass Renderer on iPhone", for devices without MRT.

``lpp.gbuffer`` -> ``lpp.lights`` -> ``lpp.material`` -> ``post.present``:

1. **G-buffer** (one colour target, so it runs with ``max_draw_buffers = 1``):
   view-space normal and gloss, plus depth; layouts ``depth`` and ``packed``
   (see :mod:`passkit_lpp.encoding`). With ``depth``, ``lpp.depth_copy`` copies the
   depth into an rgba8 target (24 bits + coverage) for the lights pass, which tests
   against the depth buffer and so may not sample it.
2. **Lights** into the light buffer: directional lights as full-screen
   passes, point lights as light volumes (:mod:`passkit_lpp.volume`) culled
   with the stencil buffer.
3. **Material**: the geometry again, reading the light buffer at the pixel.

Everything runs at the profile's internal size.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from passkit import SCENE, SCENE_DEPTH, CapabilityError, Encoding, Pass, Pipeline, Setting, Size, declare_fullscreen, hookimpl, scene_encoding, scene_format
from passkit.depth import projection_uniforms
from passkit.falloff import SETTINGS as FALLOFF_SETTINGS
from passkit import surface_model
from passkit.surface_model import SETTINGS as SURFACE_SETTINGS
from passkit.falloff import PointFalloff
from passkit.lighting import encode_entry, light_entries, shape_entry
from passkit.sh import scene_sh_uniform
from passkit.shadows import MASK as SHADOW_MASK
from passkit.shadows import shadow_light, shadows_enabled
from passkit.display import StoredRadiance

from .encoding import LIGHT_RANGE, specular_chroma
from .display import packed_gbuffer_view
from .volume import VOLUME_CIRCUMRADIUS, light_volume, silhouette_polygon

SHADERS = Path(__file__).parent / "shaders"
STENCIL_BITS = 8  # lights marked per stencil sweep: one bit each
ADD = ("one", "one")  # lights add into the light buffer
MAX_DIRECTIONAL = 4  # directional lights per full-screen pass
GBUFFER, DEPTH, DEPTH_COPY, LIGHT_BUFFER = "gbuffer", "depth", "depth_copy", "light_buffer"


def volumes_at_the_near_plane(camera, centres: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """Which light volumes (world ``centres``, circumradii in metres) may reach the near plane.

    Their front faces may be clipped, so they are drawn with back faces alone (the
    camera-inside case). Perspective: the volume comes within ``2 near`` of the eye.
    Orthographic: the near plane spans the whole image, so any volume reaching the
    view depth ``2 near``, wherever it lies across the image.
    """
    margin = radii + 2.0 * camera.near
    if camera.orthographic:
        return -(centres @ camera.view[2, :3] + camera.view[2, 3]) < margin
    return np.linalg.norm(centres - camera.world_position, axis=1) < margin


def volumes_past_the_far_plane(camera, centres: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """Which light volumes (world ``centres``, circumradii in metres) may reach the far plane.

    The far plane would clip their back faces, and with them the light of every surface
    in front of the clipped part (a 100 m range in a 1 m scene, or an authored far plane
    cutting the scene). They are drawn with back faces alone, the depth test off and
    the vertices pulled onto the far plane (``u_clamp_far``): every pixel of the volume's
    footprint is shaded, the fragment shader's range test keeps the light exact.
    """
    if camera.orthographic:
        depth = -(centres @ camera.view[2, :3] + camera.view[2, 3])
    else:
        depth = np.linalg.norm(centres - camera.world_position, axis=1)
    return depth + radii > 0.999 * camera.far


@dataclass(frozen=True)
class Layout:
    """The resolved G-buffer layout for a profile and settings."""

    name: str  # "depth" or "packed"
    format: str
    depth_format: str

    @property
    def packed(self) -> bool:
        return self.name == "packed"

    @property
    def unorm(self) -> bool:
        return self.format == "rgba8"

    def defines(self) -> dict[str, int]:
        return {"GBUFFER_PACKED": int(self.packed), "GBUFFER_UNORM": int(self.unorm)}


def gbuffer_layout(settings, profile) -> Layout:
    """``depth`` when the profile has depth textures, else ``packed`` (unless the setting forces one)."""
    name = settings["lpp.gbuffer.layout"]
    if name == "auto":
        name = "depth" if profile.caps["depth_texture"] else "packed"
    half = profile.caps["color_half_float"]
    if name == "packed":
        if not half:
            raise CapabilityError.refuse(
                profile=profile.name, pass_name="lpp.gbuffer", resource=GBUFFER, capability="color_half_float",
                detail="the packed G-buffer layout stores linear depth in a 16-bit float target",
            )
        fmt = "rgba16f"
    else:
        precision = settings["lpp.gbuffer.precision"]
        fmt = "rgba16f" if (precision == 16 or (precision == 0 and half)) else "rgba8"
    depth_format = "depth24" if settings["lpp.stencil"] in ("off", "silhouette") else "depth24_stencil8"
    return Layout(name, fmt, depth_format)


class GBufferPass(Pass):
    name = "lpp.gbuffer"
    description = "View-space normal + gloss in one colour target, and depth."
    shader_dir = SHADERS
    settings = (
        Setting("lpp.gbuffer.layout", "auto", "G-buffer layout: depth (normal + gloss, depth texture), packed (linear depth + encoded normal + gloss in rgba16f), auto (depth when the profile has depth textures).", choices=("auto", "depth", "packed")),
        Setting("lpp.gbuffer.precision", 0, "Bits per channel of the depth layout's normal target: 8, 16, or 0 for 16 when the profile has half-float targets.", kind=int, choices=(0, 8, 16)),
        *SURFACE_SETTINGS,  # shared with forward and the other lpp passes: passkit.surface_model
    )

    def setup(self, builder, settings, profile):
        layout = gbuffer_layout(settings, profile)
        builder.create(GBUFFER, layout.format, Size.internal(), view=packed_gbuffer_view if layout.packed else "normal")
        builder.create(DEPTH, layout.depth_format, Size.internal(), view="depth")
        builder.framebuffer("gbuffer", color=[GBUFFER], depth=DEPTH, clear=True)
        builder.provide(SCENE_DEPTH, GBUFFER if layout.packed else DEPTH)  # linear depth in R, or window depth
        builder.program("gbuffer", "mesh", "gbuffer", {**layout.defines(), **surface_model.defines(settings)})
        return layout

    def execute(self, ctx, layout):
        stencil = 0 if layout.depth_format == "depth24_stencil8" else None
        ctx.clear("gbuffer", color=(0.0, 0.0, 0.0, 0.0), depth=1.0, stencil=stencil)
        prog = ctx.program("gbuffer")
        camera = ctx.camera()
        ctx.set_matrix(prog, "u_view_proj", camera.view_projection)
        ctx.set_matrix(prog, "u_view", camera.view)
        ctx.state(depth_test="<")
        ctx.geometry.draw(prog, ctx.scene, view_proj=camera.view_projection)


class DepthCopyPass(Pass):
    name = "lpp.depth_copy"
    description = "The G-buffer depth into an rgba8 target (24 bits + coverage) that lpp.lights samples while it tests against the depth buffer."
    shader_dir = SHADERS

    def setup(self, builder, settings, profile):
        # the packed layout keeps linear depth in the G-buffer: nobody reads the copy and the graph culls this pass
        return declare_fullscreen(
            builder, "depth_copy", DEPTH_COPY, inputs=[("u_depth", DEPTH, "nearest")], create={"format": "rgba8", "size": Size.internal()},
            framebuffer="copy", program="copy",
        )

    def execute(self, ctx, draw):
        draw.run(ctx)


@dataclass(frozen=True)
class LightsConfig:
    """``lpp.lights``' data: what it decided from the settings and profile."""

    layout: Layout
    mode: str  # lpp.stencil: auto, simple, full, off or silhouette (auto is chosen per frame: ctx.software_rasterizer)
    falloff: PointFalloff
    store_scale: float  # light buffer texel = light * store_scale (rgba8: 1 / LIGHT_RANGE)
    shadows: bool


class LightsPass(Pass):
    name = "lpp.lights"
    description = "Directional lights full-screen, point lights as stencil-culled volumes, into the light buffer."
    shader_dir = SHADERS
    settings = (
        Setting("lpp.stencil", "auto", "Point-light culling: simple (mark the volume in the stencil with a minimal shader, then light), full (mark with the full lighting shader, the slower variant 'Light Pre Pass Renderer on iPhone' measured), off (the volumes' back faces without stencil), silhouette (no stencil; a flat 8-sided polygon around each volume's silhouette at the volume's far depth: 6 triangles instead of the volume's 80), auto (default: silhouette on a CPU rasteriser such as llvmpipe, where marking costs more than it saves and every triangle edge costs shading, else simple). Every mode lights the same pixels alike.", choices=("auto", "simple", "full", "off", "silhouette")),
        *FALLOFF_SETTINGS,  # shared with forward: passkit.falloff
        *SURFACE_SETTINGS,
    )

    def setup(self, builder, settings, profile):
        half = profile.caps["color_half_float"]
        cfg = LightsConfig(gbuffer_layout(settings, profile), settings["lpp.stencil"], PointFalloff.from_settings(settings), 1.0 if half else 1.0 / LIGHT_RANGE, shadows_enabled(settings))
        builder.create(LIGHT_BUFFER, "rgba16f" if half else "rgba8", Size.internal(), view=StoredRadiance(cfg.store_scale), encoding=Encoding(cfg.store_scale))
        builder.read(GBUFFER)
        if not cfg.layout.packed:
            builder.read(DEPTH_COPY)
        # the stencil is scratch, back to 0 after every light group, and depth is only tested:
        # to the graph the pass leaves `depth` as it found it, so it orders as a reader
        builder.framebuffer("lights", color=[LIGHT_BUFFER], depth=DEPTH, depth_writes=False, clear=[LIGHT_BUFFER])
        if cfg.shadows:
            builder.read(SHADOW_MASK)
        defines = {**cfg.layout.defines(), **cfg.falloff.defines(), **surface_model.defines(settings)}
        builder.program("directional", "fullscreen", "light_directional", {**defines, "SHADOWS": int(cfg.shadows), "MAX_DIRECTIONAL": MAX_DIRECTIONAL, "FULLSCREEN_FAR": 1})
        # shaped lights (area lobes, ShapingAPI) take a variant with two more vec4 per volume;
        # a frame without any keeps the classic program
        builder.program("point", "light_volume", "light_point", {**defines, "SHAPED": 0})
        builder.program("point_shaped", "light_volume", "light_point", {**defines, "SHAPED": 1})
        if cfg.mode in ("silhouette", "auto"):
            builder.program("point_silhouette", "light_volume", "light_point", {**defines, "SHAPED": 0, "SILHOUETTE": 1})
            builder.program("point_shaped_silhouette", "light_volume", "light_point", {**defines, "SHAPED": 1, "SILHOUETTE": 1})
        if cfg.mode in ("simple", "auto"):
            builder.program("mark", "light_volume", "stencil_mark", {**defines, "SHAPED": 0})
        return cfg

    @staticmethod
    def point_data(cfg, scene, view: np.ndarray, shaped: bool) -> np.ndarray:
        """Instance rows: (position, volume radius, colour, exponent or k) per point light entry,
        and with ``shaped`` (:func:`passkit.lighting.shape_entry`) the light's frame as a
        view-space quaternion and its shape row.

        A light whose UsdLux diffuse and specular multipliers differ gives a diffuse-only and a
        specular-only row, flagged by signs (:func:`passkit.lighting.encode_entry`).
        """
        rows = []
        for light in scene.lights:
            if light.kind == "point":
                r = cfg.falloff.radius(light)
                extra = shape_entry(light, view[:3, :3]) if shaped else ()
                for color, lights_diffuse, lights_specular in light_entries(light.color, light.diffuse, light.specular):
                    rgb, e = encode_entry(color, cfg.falloff.parameter(light), lights_diffuse, lights_specular)
                    rows.append([*light.position, r, *rgb, e, *extra])
        return np.array(rows, np.float32).reshape(-1, 16 if shaped else 8)

    @staticmethod
    def _bind_gbuffer(ctx, cfg, prog, proj) -> None:
        ctx.bind(prog, "u_gbuffer", GBUFFER, 0, filter="nearest")
        if not cfg.layout.packed:
            ctx.bind(prog, "u_depth_copy", DEPTH_COPY, 1, filter="nearest")
        depth_u, ray_u = projection_uniforms(proj)
        ctx.set(prog, "u_proj_depth", depth_u)
        ctx.set(prog, "u_proj_ray", ray_u)
        ctx.set(prog, "u_store_scale", cfg.store_scale)

    def execute(self, ctx, cfg):
        scene = ctx.scene
        ctx.clear("lights", color=(0.0, 0.0, 0.0, 0.0))  # colour only: the depth is attached for testing (the G-buffer's)
        view, proj = ctx.camera()
        self.directional(ctx, cfg, scene, view, proj)
        shaped = any(light.shaped for light in scene.lights)
        data = self.point_data(cfg, scene, view, shaped)
        if len(data):
            mode = cfg.mode
            if mode == "auto":
                mode = "silhouette" if ctx.software_rasterizer else "simple"
            self.points(ctx, cfg, data, view, proj, shaped, mode)

    def directional(self, ctx, cfg, scene, view, proj) -> None:
        prog = ctx.program("directional")
        self._bind_gbuffer(ctx, cfg, prog, proj)
        # on the far plane, tested `>` against the G-buffer's depth: pixels where nothing was drawn
        # (they would add 0) are not shaded
        ctx.state(blend=ADD, depth_test=">")
        shadowed = shadow_light(scene) if cfg.shadows else None
        if shadowed is not None:
            ctx.bind(prog, "u_shadow_mask", SHADOW_MASK, 2, filter="nearest")
        lights = [light for light in scene.lights if light.kind == "distant"]
        for start in range(0, len(lights), MAX_DIRECTIONAL):
            group = lights[start : start + MAX_DIRECTIONAL]
            dirs, colors, terms = (np.zeros((MAX_DIRECTIONAL, 4), np.float32) for _ in range(3))
            for i, light in enumerate(group):
                dirs[i] = [*(view[:3, :3] @ light.direction), 1.0 if light is shadowed else 0.0]
                colors[i, :3] = light.color
                terms[i, :2] = light.diffuse, light.specular
            ctx.set(prog, "u_dir_count", float(len(group)))
            ctx.set(prog, "u_dir", dirs)
            ctx.set(prog, "u_dir_color", colors)
            ctx.set(prog, "u_dir_terms", terms)
            ctx.draw_fullscreen(prog)

    @staticmethod
    def _shape(ctx, kind: str, shaped: bool):
        """The instanced light volume (``kind`` "volume") or silhouette polygon ("silhouette")."""
        positions, triangles = light_volume() if kind == "volume" else silhouette_polygon()
        names = ("i_light_a", "i_light_b", "i_light_c", "i_light_d") if shaped else ("i_light_a", "i_light_b")
        return ctx.geometry.shape(f"lpp.light_{kind}{'_shaped' if shaped else ''}", positions, triangles, names)

    def points(self, ctx, cfg, data, view, proj, shaped: bool, mode: str) -> None:
        shape = self._shape(ctx, "volume", shaped)
        point = ctx.program("point_shaped" if shaped else "point")
        lighting = [point]  # the programs that light, and so read the G-buffer
        if mode == "silhouette":
            lighting.append(ctx.program("point_shaped_silhouette" if shaped else "point_silhouette"))
        w, h = ctx.size(LIGHT_BUFFER)
        for prog in lighting:
            self._bind_gbuffer(ctx, cfg, prog, proj)
            ctx.set(prog, "u_inv_size", (1.0 / w, 1.0 / h))
        programs = lighting + ([ctx.program("mark")] if mode == "simple" else [])
        for prog in programs:
            ctx.set_matrix(prog, "u_view", view)
            ctx.set_matrix(prog, "u_proj", proj)
        radii = data[:, 3] * VOLUME_CIRCUMRADIUS
        unbounded = volumes_past_the_far_plane(ctx.scene.camera, data[:, :3], radii)
        if unbounded.any():
            self.unbounded(ctx, shape, point, data[unbounded])
        data, radii = data[~unbounded], radii[~unbounded]
        if mode == "off":
            # back faces behind the scene surface: the surface lies in front of the volume's far side
            ctx.state(blend=ADD, cull="front", depth_test=">=")
            with ctx.count("shaded_pixels"):
                shape.draw(point, data)
            return
        inside = volumes_at_the_near_plane(ctx.scene.camera, data[:, :3], radii)
        if inside.any():
            self.inside(ctx, shape, point, data[inside])
        outside = data[~inside]
        if mode == "silhouette":
            # the polygon faces the eye either way round: no culling; its depth is the volume's farthest
            ctx.state(blend=ADD, depth_test=">=")
            with ctx.count("shaded_pixels"):
                self._shape(ctx, "silhouette", shaped).draw(lighting[-1], outside)
            return
        mark = programs[-1]  # the minimal shader (simple) or the lighting shader itself (full)
        for start in range(0, len(outside), STENCIL_BITS):
            self.outside(ctx, shape, mark, point, outside[start : start + STENCIL_BITS])

    @staticmethod
    def unbounded(ctx, shape, point, rows) -> None:
        """Volumes reaching the far plane (:func:`volumes_past_the_far_plane`): back faces, no depth test, clamped to far."""
        ctx.state(blend=ADD, cull="front")
        ctx.set(point, "u_clamp_far", 1.0)
        with ctx.count("shaded_pixels"):
            shape.draw(point, rows)
        ctx.set(point, "u_clamp_far", 0.0)

    @staticmethod
    def inside(ctx, shape, point, rows) -> None:
        """Camera inside the volume: every surface in front of a back face is inside it; no stencil needed."""
        ctx.state(blend=ADD, cull="front", depth_test=">=")
        with ctx.count("shaded_pixels"):
            shape.draw(point, rows)

    @staticmethod
    def outside(ctx, shape, mark, point, rows) -> None:
        """Up to eight lights, camera outside each, one stencil bit per light.

        1. mark, per light i: front faces, depth ``<`` (the surface lies behind the
           volume's near side) set bit i; colour writes off;
        2. light, per light i: back faces, depth ``>=`` (the surface lies in front of
           the far side) where bit i is set: shade, and clear bit i whether the depth
           test passes or fails, so the stencil is 0 again after the group.

        Marking eight lights before lighting them keeps the program and state changes
        per light to a stencil mask and reference, which on llvmpipe is what a light costs.
        """
        st = ctx.stencil
        ctx.state(cull="back", depth_test="<", color_write=False, stencil_test=True)
        st.func("always", 0xFF)
        st.op("keep", "keep", "replace")
        shape.draw_each(mark, rows, lambda bit: st.write_mask(1 << bit))
        ctx.state(blend=ADD, cull="front", depth_test=">=", stencil_test=True)
        st.op("keep", "zero", "zero")
        def select(bit: int) -> None:
            st.func("==", 0xFF, 1 << bit)
            st.write_mask(1 << bit)

        with ctx.count("shaded_pixels"):
            shape.draw_each(point, rows, select)


class MaterialPass(Pass):
    name = "lpp.material"
    description = "Geometry again: albedo x light buffer + specular x chroma, emissive, ambient, into the scene target."
    shader_dir = SHADERS
    settings = SURFACE_SETTINGS

    def setup(self, builder, settings, profile):
        fmt, _ = scene_format(profile)
        builder.read(LIGHT_BUFFER)
        builder.create(SCENE, fmt, Size.internal(), view="radiance", encoding=scene_encoding(profile))
        builder.framebuffer("scene", color=[SCENE], depth=DEPTH, depth_writes=False, clear=[SCENE])
        builder.program("material", "mesh", "material", surface_model.defines(settings))

    def execute(self, ctx, data):
        scene = ctx.scene
        ctx.clear("scene", color=(0.0, 0.0, 0.0, 1.0))  # colour only: the depth is attached for testing (the G-buffer's)
        prog = ctx.program("material")
        view_proj = ctx.camera().view_projection
        ctx.set_matrix(prog, "u_view_proj", view_proj)
        w, h = ctx.size(SCENE)
        ctx.uniforms(
            prog, u_inv_size=(1.0 / w, 1.0 / h), u_light_decode=ctx.encoding(LIGHT_BUFFER).decode,
            u_sh=scene_sh_uniform(scene),  # SH ambient, or the DomeLight constant (sh.glsl)
            u_spec_chroma=specular_chroma(scene.lights), u_output_scale=ctx.encoding(SCENE).scale, u_eye=scene.camera.eye,
        )
        ctx.bind(prog, "u_light_buffer", LIGHT_BUFFER, 1, filter="nearest")
        ctx.state(depth_test="<=")
        ctx.geometry.draw(prog, scene, view_proj=view_proj)


PASSKIT_API = "1.2"  # the passkit plugin API this plugin is written for (docs/plugins.md)


@hookimpl
def passkit_passes():
    return [GBufferPass, DepthCopyPass, LightsPass, MaterialPass]


@hookimpl
def passkit_pipelines():
    return [
        Pipeline(
            "lpp",
            ("lpp.gbuffer", "lpp.depth_copy", "csm.shadowmap", "csm.mask", "csm.blur", "csm.cascades", "lpp.lights", "lpp.material", "shlight.dome", "forward.transparent", "post.bloom", "post.bloom_add", "post.tonemap", "post.photofilter", "post.present"),
            description="Light pre-pass: G-buffer, shadows, stencil-culled light volumes into a light buffer, material pass, HDR post.",
        )
    ]
