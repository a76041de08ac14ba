"""HDR post-processing (``passkit_post``): bloom, tone curve, photo filter, display gamma.

Every built-in pipeline ends with these passes (full description: ``docs/post.md``). The defaults
are neutral, as usdrecord writes Storm's picture: no bloom, no tone curve, no photo filter, only
the exposure and the display encode. A stage or profile that wants a look authors it (the sample
stages author the look of "Light Pre Pass Renderer on iPhone": filmic, bloom 0.3, a warming
filter at 0.25).

``post.bloom``
    Bright pass (the part of each scene texel whose luminance is above
    ``post.bloom.threshold``, at half the internal size), a downsample chain of
    ``post.bloom.levels`` (>= 3) levels, a separable Gaussian of sigma
    ``post.bloom.radius`` texels at each level, and accumulation from the
    coarsest level up into ``bloom0`` (the mean of the blurred levels). Culled
    when ``post.bloom.intensity`` is 0.
``post.present``
    The last pass, internal size -> back buffer. ``post.combined = true``
    (default): bloom add + tone curve + photo filter + display encode + bilinear
    upsample; ``post.grade`` says where the grade runs: ``internal`` (once per
    internal texel into ``post_graded``, then one filtered tap per back-buffer
    pixel; ``auto`` where ``post_graded`` is half-float) or ``backbuffer`` (the
    four texels under each back-buffer pixel graded in one draw). ``false``: only
    the display encode and the upsample of the separate chain's result.
``post.bloom_add``, ``post.tonemap``, ``post.photofilter``
    The separate chain (``post.combined = false``), each into its own target at
    the internal size; they declare nothing (and are culled) in combined mode.

Formulas live in ``passkit/core/shader/glsl/tonemap.glsl`` (one include for every
pass) with numpy twins in :mod:`passkit.core.shader.tonemap`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from passkit import FullscreenDraw, Pass, Setting, declare_fullscreen, hookimpl
from passkit.color import gamma_uniform, parse_gamma, srgb_encode
from passkit.resources import BACKBUFFER, Size
from passkit.hdr import SCENE, scene_format
from passkit.display import StoredRadiance

SHADERS = Path(__file__).parent / "shaders"
HDR, LDR, GRADED = "post_hdr", "post_ldr", "post_graded"
#: Photoshop's default Photo Filter: "Warming Filter (85)", RGB (236, 138, 0), density 25 %.
WARMING_85 = (236 / 255, 138 / 255, 0.0)


def parse_color(value) -> tuple[float, float, float]:
    """``post.photofilter.color``: "r,g,b" (or a 3-sequence, e.g. a USD color3f), each in [0, 1]."""
    if isinstance(value, str):
        parts = [p for p in value.replace(" ", ",").split(",") if p]
    elif isinstance(value, (tuple, list)):
        parts = list(value)
    else:
        raise ValueError(f"expected 'r,g,b', got {value!r}")
    try:
        rgb = tuple(float(p) for p in parts)
    except (TypeError, ValueError):
        raise ValueError(f"expected 'r,g,b' with numbers, got {value!r}") from None
    if len(rgb) != 3 or not all(0.0 <= c <= 1.0 for c in rgb):
        raise ValueError(f"expected three values in [0, 1] ('r,g,b'), got {value!r}")
    return rgb


def bloom_name(level: int) -> str:
    return f"bloom{level}"


def gaussian_taps(sigma: float, bilinear: bool) -> np.ndarray:
    """(offset, weight) rows of a normalised 1D Gaussian over +-ceil(3 sigma) texels.

    ``bilinear``: texel pairs (k, k+1) merged into one linearly filtered tap at
    ``(k w_k + (k+1) w_k+1) / (w_k + w_k+1)`` of weight ``w_k + w_k+1`` (the
    bilinear-tap trick), else one nearest tap per texel.
    """
    k = max(1, math.ceil(3.0 * sigma))
    x = np.arange(-k, k + 1, dtype=np.float64)
    w = np.exp(-0.5 * (x / sigma) ** 2)
    w /= w.sum()
    if not bilinear:
        return np.stack([x, w], 1)
    half = w[k:]  # weights of offsets 0..k
    rows = [(0.0, half[0])]
    for i in range(1, k + 1, 2):
        w1, w2 = half[i], half[i + 1] if i + 1 <= k else 0.0
        rows.append(((i * w1 + (i + 1) * w2) / (w1 + w2), w1 + w2))
    rows = [(-o, wt) for o, wt in reversed(rows[1:])] + rows
    return np.array(rows, np.float64)


def blur_taps_define(taps: np.ndarray) -> str:
    """``BLUR_TAPS`` of ``bloom_blur.frag.glsl``: the (offset, weight) rows as ``TAP(o, w) ...``, each
    number the float32 the uniform table held (so the unrolled sum adds the same terms in the same order)."""
    return " ".join(f"TAP({float(np.float32(o))!r}, {float(np.float32(w))!r})" for o, w in taps)


@dataclass(frozen=True)
class PostConfig:
    """What the post passes decide from the settings and the profile (same in every pass)."""

    combined: bool
    bloom: bool
    filmic: bool  # post.tonemap.curve = filmic
    levels: int
    taps: np.ndarray
    bilinear_taps: bool
    #: formats: bloom targets and the separate chain's HDR target hold radiance * store (rgba8: 1/4)
    hdr_format: str
    store: float
    ldr_format: str
    ldr_sqrt: bool


def post_config(settings, profile) -> PostConfig:
    fmt, store = scene_format(profile)
    bilinear = settings["post.bloom.filter"] == "bilinear"
    return PostConfig(
        combined=settings["post.combined"],
        bloom=settings["post.bloom.intensity"] > 0.0,
        filmic=settings["post.tonemap.curve"] == "filmic",
        levels=settings["post.bloom.levels"],
        taps=gaussian_taps(settings["post.bloom.radius"], bilinear),
        bilinear_taps=bilinear,
        hdr_format=fmt,
        store=store,
        ldr_format="rgba8" if fmt == "rgba8" else "rgba16f",
        ldr_sqrt=fmt == "rgba8",
    )



def exposure(ctx) -> float:
    """The radiance multiplier before bloom and tone mapping: ``2^post.exposure`` times the
    camera's ``exposure_scale`` (``UsdGeom.Camera.ComputeLinearExposureScale``)."""
    return float(2.0 ** ctx.settings["post.exposure"] * ctx.scene.camera.exposure_scale)


def _scale(ctx) -> float:
    """Scene texel -> exposed radiance: the scene target's declared decode times the exposure."""
    return float(exposure(ctx) * ctx.encoding(SCENE).decode)


def _bloom_scale(ctx, cfg: PostConfig) -> float:
    return float(ctx.settings["post.bloom.intensity"] / cfg.store)


def _hdr_store(cfg: PostConfig, exposure_factor: float) -> float:
    """Exposed radiance -> post_hdr texel. rgba8 (no float targets): the scene's range encoding
    divided by the exposure, so the separate chain clips where the scene target does, not earlier."""
    return cfg.store if cfg.store == 1.0 else float(cfg.store / exposure_factor)


def ldr_view(pixels, info) -> np.ndarray:
    """``post_ldr`` / ``post_graded``: tone-mapped linear values (sqrt-encoded in rgba8), sRGB-encoded."""
    c = pixels[..., :3].astype(np.float64)
    return srgb_encode(c * c if info.format == "rgba8" else c)


@dataclass(frozen=True)
class BloomData:
    """``post.bloom``'s data: the post configuration."""

    cfg: PostConfig


class Bloom(Pass):
    name = "post.bloom"
    description = "Bright pass, downsample chain, separable Gaussian per level, accumulation into bloom0 (half internal size)."
    shader_dir = SHADERS
    settings = (
        Setting("post.bloom.threshold", 0.7, "Bright-pass threshold: the part of each pixel's exposed luminance above it blooms (hue kept).", kind=float, minimum=0.0),
        Setting("post.bloom.intensity", 0.0, "Bloom added to the exposed radiance: intensity * mean of the blurred levels; 0 (default) turns bloom off (the pass is culled); 'Light Pre Pass Renderer on iPhone' uses 0.3.", kind=float, minimum=0.0),
        Setting("post.bloom.radius", 2.0, "Gaussian sigma in texels at every level of the chain (level l is 2^(l+1) internal pixels per texel).", kind=float, minimum=0.5, maximum=4.0),
        Setting("post.bloom.levels", 3, "Levels of the downsample chain (1/2, 1/4, 1/8, ... of the internal size).", kind=int, minimum=3, maximum=6),
        Setting("post.bloom.filter", "nearest", "Blur taps: bilinear (texel pairs merged into one filtered tap, half the taps) or nearest (one tap per texel; faster on llvmpipe, see docs/post.md).", choices=("bilinear", "nearest")),
    )

    def setup(self, builder, settings, profile):
        cfg = post_config(settings, profile)
        if not cfg.bloom:
            return None
        builder.read(SCENE)
        source = SCENE
        for level in range(cfg.levels):
            for name in (bloom_name(level) + "_down", bloom_name(level)):
                builder.create(name, cfg.hdr_format, Size.scale(source, 0.5), view=StoredRadiance(cfg.store))
                builder.framebuffer(name, color=[name], overwrite=True, samples_after=True)  # the downsample chain, the ping-pong blur
            source = bloom_name(level) + "_down"
        builder.program("bright", "fullscreen", "bloom_bright")
        builder.program("down", "fullscreen", "bloom_down")
        builder.program("combine", "fullscreen", "bloom_combine")
        builder.program("blur", "fullscreen", "bloom_blur", {"BLUR_TAPS": blur_taps_define(cfg.taps)})
        return BloomData(cfg)

    def execute(self, ctx, data):
        cfg, levels = data.cfg, data.cfg.levels
        down = [bloom_name(level) + "_down" for level in range(levels)]
        # bright pass: scene -> bloom0_down
        ctx.use(down[0])
        prog = ctx.program("bright")
        ctx.bind(prog, "u_scene", SCENE, 0, filter="nearest")
        w, h = ctx.size(SCENE)
        ctx.uniforms(prog, u_src_texel=(1.0 / w, 1.0 / h), u_scale=_scale(ctx), u_threshold=ctx.settings["post.bloom.threshold"], u_store_scale=cfg.store)
        ctx.draw_fullscreen(prog)
        # downsample chain: 2x2 box averages
        prog = ctx.program("down")
        for level in range(1, levels):
            ctx.use(down[level])
            ctx.bind(prog, "u_src", down[level - 1], 0)
            ctx.draw_fullscreen(prog)
        # coarsest first: (level + coarser result upsampled, as a running mean) -> Gaussian H -> V
        blur = ctx.program("blur")
        filt = "linear" if cfg.bilinear_taps else "nearest"
        result = ""
        for level in reversed(range(levels)):
            ping, pong = down[level], bloom_name(level)
            coarser = levels - 1 - level  # levels already accumulated in `result`
            if coarser:
                prog = ctx.program("combine")
                ctx.use(pong)
                ctx.bind(prog, "u_src", ping, 0, filter="nearest")
                ctx.bind(prog, "u_coarse", result, 1)
                ctx.set(prog, "u_mix", (1.0 / (coarser + 1), coarser / (coarser + 1)))
                ctx.draw_fullscreen(prog)
                ping, pong = pong, ping
            w, h = ctx.size(ping)
            for src, dst, direction in ((ping, pong, (1.0 / w, 0.0)), (pong, ping, (0.0, 1.0 / h))):
                ctx.use(dst)
                ctx.bind(blur, "u_src", src, 0, filter=filt)
                ctx.set(blur, "u_dir", direction)
                ctx.draw_fullscreen(blur)
            result = ping
        assert result == bloom_name(0)


@dataclass(frozen=True)
class PostStepData:
    """A post pass's data: the post configuration and its full-screen draw."""

    cfg: PostConfig
    draw: FullscreenDraw


def _bloom_input(cfg: PostConfig) -> list[tuple[str, str, str]]:
    """The bloom result, when bloom is on, as the input after the scene (bilinear: it is at half size)."""
    return [("u_bloom", bloom_name(0), "linear")] if cfg.bloom else []


@dataclass(frozen=True)
class PresentData:
    """``post.present``'s data: the configuration and its draws.

    ``grade``: the draw of every internal texel's grade into ``post_graded`` (combined,
    ``post.grade = internal``), else ``None``; ``final``: the draw into the back buffer
    (the four-texel grade of ``post.grade = backbuffer``, or the upsample of ``post_graded``).
    """

    cfg: PostConfig
    grade: FullscreenDraw | None
    final: FullscreenDraw


GRADE_METHODS = ("auto", "internal", "backbuffer")


def grade_method(setting: str, cfg: PostConfig) -> str:
    """``post.grade`` resolved: ``auto`` is ``internal`` where ``post_graded`` is a float target,
    ``backbuffer`` where it would be rgba8 (stored as ``sqrt(c)`` clipped to [0, 1], it would clip the
    photo filter's values above 1 before the interpolation: up to 13/255 on ``lights_300`` under iphone4)."""
    if setting == "auto":
        return "backbuffer" if cfg.ldr_sqrt else "internal"
    return setting


class Present(Pass):
    name = "post.present"
    description = "Last post pass, internal size -> back buffer: (combined) bloom add, tone curve, photo filter; display gamma; upsample."
    shader_dir = SHADERS
    settings = (
        Setting("post.exposure", 0.0, "Exposure in stops: radiance is multiplied by 2^exposure (and by the camera's UsdGeom exposure scale) before bloom and tone mapping.", kind=float),
        Setting(
            "post.gamma",
            "srgb",
            "Display encoding: 'srgb' for the sRGB curve, or a power-law gamma ('Light Pre Pass Renderer on iPhone' uses 2.0).",
            parse=parse_gamma,
        ),
        Setting("post.combined", True, "true: bloom add, tone map, photo filter, gamma and upsample in post.present (post.grade says how); false: bloom add, tone map and photo filter as separate passes with their own targets.", kind=bool),
        Setting(
            "post.grade",
            "auto",
            "Where post.present grades (post.combined = true): internal (once per internal texel into post_graded, then one filtered tap per back-buffer pixel), "
            "backbuffer (for each of the four internal texels under every back-buffer pixel, in one draw: no intermediate target, four times the grading), "
            "auto (default: internal where post_graded is a half-float target, backbuffer on rgba8-only profiles such as iphone4, where it would clip "
            "values above 1 before the interpolation). See docs/post.md.",
            choices=GRADE_METHODS,
        ),
        Setting("post.tonemap.curve", "none", "Tone curve: none (default; the exposed radiance clipped to [0, 1], as usdrecord writes Storm's picture) or filmic (Hable's curve; 'Light Pre Pass Renderer on iPhone').", choices=("none", "filmic")),
        Setting("post.tonemap.bias", 2.0, "Exposure bias of the filmic curve: ldr = f(bias * hdr) / f(11.2) (Hable uses 2); white is reached at hdr = 11.2 / bias.", kind=float, minimum=1e-3),
        Setting("post.photofilter.color", WARMING_85, "Photo filter colour 'r,g,b' in [0, 1] (default: Warming Filter (85), 236,138,0 / 255).", parse=parse_color),
        Setting("post.photofilter.density", 0.0, "Photo filter density in [0, 1] (luminosity preserved); 0 (default) turns it off; 'Light Pre Pass Renderer on iPhone' uses 0.25.", kind=float, minimum=0.0, maximum=1.0),
    )

    def setup(self, builder, settings, profile):
        cfg = post_config(settings, profile)
        defines = {"BLOOM": int(cfg.bloom), "LDR_SQRT": int(cfg.ldr_sqrt), "FILMIC": int(cfg.filmic), "DISPLAY_SQRT": int(settings["post.gamma"] == 2.0)}
        # post_graded: sqrt-encoded rgba8 is decoded per texel before the interpolation, so nearest taps
        graded = [("u_graded", GRADED, "nearest" if cfg.ldr_sqrt else "linear")]
        if not cfg.combined:  # the separate chain's post.photofilter made post_graded
            return PresentData(cfg, None, declare_fullscreen(builder, "present", BACKBUFFER, inputs=graded, defines={**defines, "COMBINED": 0}))
        sources = [("u_scene", SCENE, "nearest"), *_bloom_input(cfg)]
        if grade_method(settings["post.grade"], cfg) == "backbuffer":
            return PresentData(cfg, None, declare_fullscreen(builder, "present", BACKBUFFER, inputs=sources, defines={**defines, "COMBINED": 1}))
        inputs = tuple((sampler, builder.read(resource), filt) for sampler, resource, filt in sources)
        builder.create(GRADED, cfg.ldr_format, Size.internal(), view=ldr_view)
        builder.framebuffer("graded", color=[GRADED], overwrite=True, samples_after=True)  # sampled by the upsample below
        builder.program("grade", "fullscreen", "grade", defines)
        builder.framebuffer("out", color=[BACKBUFFER], overwrite=True)
        builder.program("upsample", "fullscreen", "present", {**defines, "COMBINED": 0})
        return PresentData(cfg, FullscreenDraw("graded", "grade", inputs), FullscreenDraw("out", "upsample", tuple(graded)))

    def execute(self, ctx, data):
        cfg = data.cfg
        display = {"u_gamma": gamma_uniform(ctx.settings["post.gamma"])}
        if not cfg.combined:
            data.final.run(ctx, u_src_size=ctx.size(GRADED), **display)
            return
        grade = {
            "u_scale": _scale(ctx), "u_bias": ctx.settings["post.tonemap.bias"],
            "u_tint": ctx.settings["post.photofilter.color"], "u_density": ctx.settings["post.photofilter.density"],
        }
        if cfg.bloom:
            grade["u_bloom_scale"] = _bloom_scale(ctx, cfg)
        if data.grade is None:  # post.grade = backbuffer
            data.final.run(ctx, u_src_size=ctx.size(SCENE), **grade, **display)
        else:
            data.grade.run(ctx, **grade)
            data.final.run(ctx, u_src_size=ctx.size(GRADED), **display)


class SeparateStep(Pass):
    """One step of the separate chain (``post.combined = false``): a full-screen program from its inputs
    into its own target at the internal size. In combined mode it declares nothing, and is culled.

    A step names its ``fragment`` program and ``output`` target and says, from the
    :class:`PostConfig`, what it reads (:meth:`inputs`), its target's format and view
    (:meth:`target`), its ``#define`` s and its uniforms for a frame.
    """

    shader_dir = SHADERS
    fragment: str = ""  # <fragment>.frag.glsl
    output: str = ""  # the target it creates
    program: str | None = None  # the program's name (default: the fragment's)

    def inputs(self, cfg: PostConfig) -> list[tuple[str, str, str]]:
        raise NotImplementedError

    def target(self, cfg: PostConfig, settings) -> dict:
        """``builder.create`` keywords of the output besides its name and size (format, view)."""
        return {"format": cfg.ldr_format, "view": ldr_view}

    def defines(self, cfg: PostConfig) -> dict:
        return {"LDR_SQRT": int(cfg.ldr_sqrt)}

    def uniforms(self, ctx, cfg: PostConfig) -> dict:
        raise NotImplementedError

    def setup(self, builder, settings, profile):
        cfg = post_config(settings, profile)
        if cfg.combined:
            return None
        create = {**self.target(cfg, settings), "size": Size.internal()}
        draw = declare_fullscreen(builder, self.fragment, self.output, inputs=self.inputs(cfg), create=create, defines=self.defines(cfg), program=self.program)
        return PostStepData(cfg, draw)

    def execute(self, ctx, data):
        data.draw.run(ctx, **self.uniforms(ctx, data.cfg))


class BloomAdd(SeparateStep):
    name = "post.bloom_add"
    description = "(post.combined = false) Exposed scene radiance + intensity * bloom into post_hdr, internal size."
    fragment, output, program = "bloom_add", HDR, "add"

    def inputs(self, cfg):
        return [("u_scene", SCENE, "nearest"), *_bloom_input(cfg)]

    def target(self, cfg, settings):  # the camera's exposure is not known at setup
        return {"format": cfg.hdr_format, "view": StoredRadiance(_hdr_store(cfg, 2.0 ** settings["post.exposure"]))}

    def defines(self, cfg):
        return {"BLOOM": int(cfg.bloom)}

    def uniforms(self, ctx, cfg):
        bloom = {"u_bloom_scale": _bloom_scale(ctx, cfg)} if cfg.bloom else {}
        return {"u_scale": _scale(ctx), "u_store_scale": _hdr_store(cfg, exposure(ctx)), **bloom}


class ToneMap(SeparateStep):
    name = "post.tonemap"
    description = "(post.combined = false) The tone curve of post.tonemap.curve, post_hdr -> post_ldr, internal size."
    fragment, output, program = "tonemap", LDR, "tonemap"

    def inputs(self, cfg):
        return [("u_hdr", HDR, "nearest")]

    def defines(self, cfg):
        return {"LDR_SQRT": int(cfg.ldr_sqrt), "FILMIC": int(cfg.filmic)}

    def uniforms(self, ctx, cfg):
        return {"u_decode": 1.0 / _hdr_store(cfg, exposure(ctx)), "u_bias": ctx.settings["post.tonemap.bias"]}


class PhotoFilter(SeparateStep):
    name = "post.photofilter"
    description = "(post.combined = false) Photo filter with luminosity preserved, post_ldr -> post_graded, internal size."
    fragment, output, program = "photofilter", GRADED, "photofilter"

    def inputs(self, cfg):
        return [("u_ldr", LDR, "nearest")]

    def uniforms(self, ctx, cfg):
        return {"u_tint": ctx.settings["post.photofilter.color"], "u_density": ctx.settings["post.photofilter.density"]}


#: Every post pass, in the order pipelines list them (the graph culls the mode not in use).
POST_PASSES = ("post.bloom", "post.bloom_add", "post.tonemap", "post.photofilter", "post.present")


PASSKIT_API = "1.2"  # the passkit plugin API this plugin is written for (docs/plugins.md)


@hookimpl
def passkit_passes():
    return [Bloom, BloomAdd, ToneMap, PhotoFilter, Present]
