"""HDR post-processing: numpy twins vs hand values and GPU read-backs, combined vs separate, bloom halo, settings."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scenes import tiny_profile, y_up_stage

import passkit
from passkit import Pass, Pipeline
from passkit.core.shader import tonemap
from passkit.color import REC709, display_encode
from passkit.resources import BACKBUFFER, Size
from passkit.hdr import LDR_RANGE, SCENE, scene_encoding, scene_format
from passkit.core.output.image import read_image
from passkit.core.registry import build_registry
from passkit.core.renderer import Session
from passkit_post import POST_PASSES, WARMING_85, gaussian_taps, parse_color

from conftest import make_stage

ROOT = Path(__file__).resolve().parents[1]

# -- numpy twins against hand-derived values ----------------------------------------------------


def test_hable_curve_hand_values():
    assert tonemap.hable_curve(0.0) == pytest.approx(0.0, abs=1e-15)  # D E / (D F) - E / F
    # f(1) = (0.15 + 0.05 + 0.004) / (0.15 + 0.5 + 0.06) - 0.02 / 0.3
    assert tonemap.hable_curve(1.0) == pytest.approx(0.204 / 0.71 - 0.02 / 0.3)
    assert tonemap.tonemap_filmic(11.2 / 2.0, 2.0) == pytest.approx(1.0)  # white at W / bias
    assert tonemap.tonemap_filmic(11.2, 1.0) == pytest.approx(1.0)
    x = np.linspace(0, 20, 200)
    assert np.all(np.diff(tonemap.tonemap_filmic(x)) > 0)  # monotonic
    assert tonemap.tonemap_filmic(-1.0) == pytest.approx(0.0, abs=1e-15)  # negatives clamp to black


def test_photo_filter_hand_values():
    rng = np.random.default_rng(3)
    c = rng.uniform(0.05, 1.0, (100, 3))
    out = tonemap.photo_filter(c, WARMING_85, 0.25)
    np.testing.assert_allclose(tonemap.luminance(out), tonemap.luminance(c), rtol=1e-12)  # luminosity kept
    np.testing.assert_allclose(tonemap.photo_filter(c, WARMING_85, 0.0), c)  # density 0: identity
    np.testing.assert_allclose(tonemap.photo_filter(c, (1, 1, 1), 0.7), c)  # white filter: identity
    # grey through a warm filter at full density: (0.5 * tint) rescaled to grey 0.5's luminance
    tint = np.array(WARMING_85)
    want = 0.5 * tint * 0.5 / (0.5 * tint @ REC709)
    np.testing.assert_allclose(tonemap.photo_filter([0.5, 0.5, 0.5], tint, 1.0), want)
    assert out[:, 0].mean() > c[:, 0].mean() and out[:, 2].mean() < c[:, 2].mean()  # warmer


def test_gaussian_taps_bilinear_trick_matches_texel_taps():
    for sigma in (0.5, 1.5, 2.2, 4.0):
        texel = gaussian_taps(sigma, bilinear=False)
        pairs = gaussian_taps(sigma, bilinear=True)
        assert texel[:, 1].sum() == pytest.approx(1.0) and pairs[:, 1].sum() == pytest.approx(1.0)
        assert len(pairs) < len(texel) or len(texel) == 3
        # a bilinear tap at offset o between texels k, k+1 reads (k+1-o) v_k + (o-k) v_k+1: same response
        signal = np.random.default_rng(0).normal(size=64)
        center = 32
        direct = sum(w * signal[center + int(o)] for o, w in texel)
        merged = 0.0
        for o, w in pairs:
            k = int(np.floor(o))
            t = o - k
            merged += w * ((1 - t) * signal[center + k] + t * signal[center + k + 1])
        assert merged == pytest.approx(direct, abs=1e-12)


def test_parse_color():
    assert parse_color("1, 0.5,0") == (1.0, 0.5, 0.0)
    assert parse_color((0.2, 0.3, 0.4)) == (0.2, 0.3, 0.4)
    for bad in ("1,2", "a,b,c", "0,0,2", 5):
        with pytest.raises(ValueError):
            parse_color(bad)


# -- GPU read-backs: a source pass writes an image into the scene target ------------------------


class ImageSource(Pass):
    """Test pass: writes ``ImageSource.image`` (H, W, 3 linear radiance, image order) into the scene target."""

    name = "test.image"
    image: np.ndarray = np.zeros((1, 1, 3))

    def setup(self, builder, settings, profile):
        builder.create(SCENE, scene_format(profile)[0], Size.internal(), encoding=scene_encoding(profile))

    def execute(self, ctx, scene):
        fmt, scale = scene_format(ctx.profile)[0], ctx.encoding(SCENE).scale
        px = np.concatenate([self.image, np.ones_like(self.image[..., :1])], -1)[::-1] * [scale, scale, scale, 1]
        if fmt == "rgba8":
            data = np.clip(np.round(px * 255), 0, 255).astype(np.uint8)
        else:
            data = px.astype(np.float16 if fmt == "rgba16f" else np.float32)
        ctx.texture(SCENE).write(np.ascontiguousarray(data).tobytes())


def stored(image: np.ndarray, profile: str) -> np.ndarray:
    """What the scene target holds of ``image``, decoded: half-float rounding, or rgba8 radiance/4."""
    if profile == "iphone4":
        return np.round(np.clip(image / LDR_RANGE, 0, 1) * 255) / 255 * LDR_RANGE
    return image.astype(np.float16).astype(np.float64)


def run_image(tmp_path, image, inherits, outputs=(), **overrides):
    """Run test.image + every post pass on a profile whose internal size equals the back buffer; (session, reads)."""
    h, w = image.shape[:2]
    reg = build_registry()
    reg.passes["test.image"] = ImageSource
    reg.pipelines["test.post"] = Pipeline("test.post", ("test.image", *POST_PASSES))
    ImageSource.image = image
    profile = tiny_profile(tmp_path, w, h, inherits=inherits)
    stage = y_up_stage(tmp_path, "")
    session = Session(str(stage), str(profile), "test.post", camera="/Cam", overrides=overrides, registry=reg)
    graph = session.compile(outputs)
    session.prepare(graph)
    try:
        session.draw(graph, session.scene_at(session.default_time()))
        reads = {name: session.read(name)[..., :3] for name in (BACKBUFFER, *outputs)}
    finally:
        session.close()
    return session, graph, reads


def ramp(w=128, h=8, top=9.0):
    """A linear ramp 0..top along x; rows of different hues (white, warm, cool, saturated)."""
    x = np.linspace(0.0, top, w)
    hues = np.array([[1, 1, 1], [1, 0.6, 0.3], [0.3, 0.6, 1], [1, 0.1, 0.05], [0.1, 1, 0.2], [0.5, 0.5, 0.5], [0.05, 0.2, 1], [1, 1, 0]])
    return x[None, :, None] * hues[np.arange(h) % len(hues)][:, None, :]


@pytest.mark.gl
@pytest.mark.parametrize("curve", ["filmic", "none"])
@pytest.mark.parametrize("profile", ["iphone4s", "desktop", "iphone4"])
@pytest.mark.parametrize("mode", ["internal", "backbuffer", "separate"])
def test_ramp_through_tonemap_photofilter_gamma_matches_twins(tmp_path, profile, mode, curve):
    """Each way of running the chain (post.grade's two methods, the separate passes) against the twins."""
    image = ramp()
    combined = mode != "separate"
    grade = {"post.grade": mode} if combined else {}
    settings = {"post.combined": str(combined), **grade, "post.bloom.intensity": "0", "post.exposure": "0.5", "post.tonemap.curve": curve,
                "post.photofilter.density": "0.6", "post.photofilter.color": "0.2,0.6,1.0"}
    session, graph, reads = run_image(tmp_path, image, profile, **settings)
    s = session.settings
    assert "post.bloom" in graph.culled  # intensity 0
    gamma = 0.0 if s["post.gamma"] == "srgb" else s["post.gamma"]
    assert gamma == {"iphone4s": 2.0, "iphone4": 2.0, "desktop": 0.0}[profile]
    want = tonemap.post_display(stored(image, profile), exposure=0.5, curve=curve, bias=s["post.tonemap.bias"],
                                tint=(0.2, 0.6, 1.0), density=0.6, gamma=gamma)
    got = reads[BACKBUFFER]
    err = np.abs(got - want).max() * 255
    # rgba8 intermediates of the separate chain on iphone4 (sqrt-encoded): documented 2/255
    limit = 2.0 if (profile == "iphone4" and not combined) else 1.0
    assert err <= limit + 1e-3, f"max error {err:.3f}/255"
    assert got.max() > 0.95 and got[:, 0].max() == 0.0


@pytest.mark.gl
@pytest.mark.parametrize("gamma", ["2.0", "2.2", "srgb"])
def test_gamma_alone_matches_twin(tmp_path, gamma):
    """Photo filter off: the tone curve and each display encode against the twins."""
    image = ramp(64, 2, 5.0)
    _, _, reads = run_image(tmp_path, image, "iphone4s", **{"post.tonemap.curve": "filmic", "post.gamma": gamma})
    g = 0.0 if gamma == "srgb" else float(gamma)
    want = display_encode(tonemap.tonemap_filmic(stored(image, "iphone4s")), g)
    assert np.abs(reads[BACKBUFFER] - want).max() <= 1.0 / 255 + 1e-6


@pytest.mark.gl
def test_the_default_post_chain_is_neutral(tmp_path):
    """No look authored: no bloom (culled), no photo filter, no curve: radiance in [0, 1] shows as it is, sRGB-encoded."""
    image = ramp(64, 2, 2.0)
    session, graph, reads = run_image(tmp_path, image, "desktop")
    assert "post.bloom" in graph.culled
    assert (session.settings["post.tonemap.curve"], session.settings["post.photofilter.density"]) == ("none", 0.0)
    want = display_encode(np.clip(stored(image, "desktop"), 0.0, 1.0), 0.0)
    assert np.abs(reads[BACKBUFFER] - want).max() <= 1.0 / 255 + 1e-6
    assert reads[BACKBUFFER].max() == 1.0  # radiance above 1 clips, as usdrecord's 8-bit picture does


def test_tone_curve_twin_hand_values():
    np.testing.assert_allclose(tonemap.tone_curve([-1.0, 0.25, 1.0, 3.0]), [0.0, 0.25, 1.0, 1.0])
    assert tonemap.tone_curve(11.2 / 2.0, 2.0, "filmic") == pytest.approx(1.0)
    with pytest.raises(ValueError, match="unknown tone curve 'aces'"):
        tonemap.tone_curve(1.0, 2.0, "aces")


# -- bloom: a single bright pixel ---------------------------------------------------------------


def _ring_stats(halo, cx, cy, r, n=64):
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    x, y = cx + r * np.cos(a) - 0.5, cy + r * np.sin(a) - 0.5  # pixel centres at i + 0.5
    x0, y0 = np.floor(x).astype(int), np.floor(y).astype(int)
    tx, ty = x - x0, y - y0
    v = (halo[y0, x0] * (1 - tx) * (1 - ty) + halo[y0, x0 + 1] * tx * (1 - ty)
         + halo[y0 + 1, x0] * (1 - tx) * ty + halo[y0 + 1, x0 + 1] * tx * ty)
    return v.mean(), v.std() / v.mean()


@pytest.mark.gl
@pytest.mark.parametrize("filt", ["nearest", "bilinear"])
def test_single_bright_pixel_blooms_into_a_symmetric_bounded_halo(tmp_path, filt):
    w, h, px, py, value, threshold, intensity = 192, 160, 99, 75, 64.0, 1.0, 1.0
    image = np.zeros((h, w, 3))
    image[py, px] = value
    _, graph, reads = run_image(tmp_path, image, "iphone4s", outputs=("post_hdr",), **{
        "post.combined": "false", "post.bloom.threshold": str(threshold), "post.bloom.intensity": str(intensity),
        "post.bloom.filter": filt})
    assert [graph.resources[f"bloom{i}"].size for i in range(3)] == [(96, 80), (48, 40), (24, 20)]
    halo = (reads["post_hdr"] - stored(image, "iphone4s"))[..., 0]
    above = value - threshold  # the bright part of a white pixel: v * (L - t) / L
    energy = halo.sum()
    # the documented bound: total added energy <= intensity * energy above threshold (1 % filter rounding)
    assert 0.97 * intensity * above <= energy <= 1.01 * intensity * above, energy / above
    assert halo.min() > -0.05  # nothing subtracted (half-float rounding at the bright pixel aside)
    ys, xs = np.mgrid[0:h, 0:w] + 0.5
    cx, cy = (halo * xs).sum() / energy, (halo * ys).sum() / energy
    # centred on the pixel to within the half pixel of the bright pass's 2x2 grid (documented)
    assert abs(cx - (px + 0.5)) < 0.75 and abs(cy - (py + 0.5)) < 0.75
    means = []
    for r in (3, 6, 10, 16, 24, 32):
        mean, cv = _ring_stats(halo, cx, cy, r)
        assert cv < 0.1, (r, cv)  # radially symmetric: a ring's values within 10 % of its mean
        means.append(mean)
    assert np.all(np.diff(means) < 0)  # falls off with distance
    assert halo[:4].max() < 1e-3 * halo.max() and halo[:, :4].max() < 1e-3 * halo.max()  # bounded extent


# -- combined vs separate on the sample stages -------------------------------------------------


@pytest.mark.gl
@pytest.mark.parametrize("stage,pipeline", [("basic.usda", "forward"), ("basic.usda", "lpp"), ("lights_30.usda", "lpp")])
def test_combined_and_separate_agree_on_sample_stages(tmp_path, stage, pipeline):
    """The separate chain and both methods of post.grade, at iphone4s's upsample (360x300 -> 480x320)."""
    images = {}
    for mode, overrides in (("separate", {"post.combined": "false"}), ("internal", {"post.grade": "internal"}), ("backbuffer", {"post.grade": "backbuffer"})):
        out = tmp_path / f"{mode}.png"
        result = passkit.render(str(ROOT / "stages" / stage), str(out), pipeline=pipeline, overrides=overrides)
        names = [p.name for p in result.graph.passes]
        assert names[-1] == "post.present" and "post.bloom" in names
        assert ({"post.bloom_add", "post.tonemap", "post.photofilter"} <= set(names)) == (mode == "separate")
        assert ("post_graded" in result.graph.resources) == (mode != "backbuffer")
        images[mode] = read_image(str(out))[0]
    assert images["internal"].max() > 0.3
    for a, b in (("internal", "backbuffer"), ("internal", "separate"), ("backbuffer", "separate")):
        assert np.abs(images[a] - images[b]).max() <= 1.0 / 255 + 1e-6, (a, b)


def test_grade_auto_grades_at_the_internal_size_where_post_graded_is_half_float():
    """post.grade = auto: post.present creates post_graded (rgba16f) on iphone4s; on iphone4 (rgba8 only,
    which would clip graded values above 1 before the interpolation) it grades under each back-buffer pixel."""
    graph = Session(str(ROOT / "stages" / "basic.usda"), "iphone4s").compile()
    assert graph.resources["post_graded"].decl.format == "rgba16f" and graph.resources["post_graded"].decl.size.kind == "internal"
    present = next(p for p in graph.passes if p.name == "post.present")
    assert set(present.programs) == {"grade", "upsample"} and set(present.framebuffers) == {"graded", "out"}
    assert "post_graded" not in Session(str(ROOT / "stages" / "basic.usda"), "iphone4").compile().resources
    graph = Session(str(ROOT / "stages" / "basic.usda"), "iphone4", overrides={"post.grade": "internal"}).compile()
    assert graph.resources["post_graded"].decl.format == "rgba8"


def test_iphone4_bloom_targets_are_range_encoded(tmp_path):
    graph = Session(str(ROOT / "stages" / "basic.usda"), "iphone4").compile()
    assert graph.resources["scene_hdr"].decl.format == "rgba8"
    assert {graph.resources[f"bloom{i}"].decl.format for i in range(3)} == {"rgba8"}
    graph = Session(str(ROOT / "stages" / "basic.usda"), "iphone4", overrides={"post.combined": "false"}).compile()
    assert [graph.resources[n].decl.format for n in ("post_hdr", "post_ldr", "post_graded")] == ["rgba8"] * 3


# -- settings from the stage ---------------------------------------------------------------------


@pytest.mark.gl
def test_post_settings_from_the_stage_profile_and_set(tmp_path):
    staged = make_stage(tmp_path, "staged.usda", settings={"post.bloom.threshold": 2.5, "post.combined": False, "post.tonemap.bias": 1.5,
                                                          "post.tonemap.curve": "filmic", "post.photofilter.density": 0.5},
                        extra_settings_lines=("color3f passkit:post:photofilter:color = (0.1, 0.2, 0.3)",))
    s = Session(str(staged), "iphone4s").settings
    assert s["post.bloom.threshold"] == 2.5 and s["post.combined"] is False and s["post.tonemap.bias"] == 1.5
    assert s["post.photofilter.color"] == pytest.approx((0.1, 0.2, 0.3))
    assert s.origin("post.combined") == f"{staged}: /Render/Settings"
    assert s["post.gamma"] == 2.0 and s.origin("post.gamma").startswith("profile ")
    # the profile's [settings] lose to the stage, --set wins over both
    prof = tmp_path / "p.toml"
    prof.write_text('inherits = "iphone4s"\n[settings]\n"post.tonemap.bias" = 3.0\n"post.bloom.intensity" = 0.9\n')
    s = Session(str(staged), str(prof), overrides={"post.tonemap.bias": "4"}).settings
    assert (s["post.tonemap.bias"], s.origin("post.tonemap.bias")) == (4.0, "--set")
    assert s["post.bloom.intensity"] == 0.9 and s.origin("post.bloom.intensity").startswith("profile ")
    # and the stage's values reach the shaders: the same image as the same values through --set
    a, b = tmp_path / "a.png", tmp_path / "b.png"
    profile = tiny_profile(tmp_path, 96, 64, inherits="iphone4s")
    passkit.render(str(staged), str(a), profile=str(profile), pipeline="forward")
    plain = make_stage(tmp_path, "plain.usda")
    passkit.render(str(plain), str(b), profile=str(profile), pipeline="forward", overrides={
        "post.bloom.threshold": "2.5", "post.combined": "false", "post.tonemap.bias": "1.5", "post.photofilter.color": "0.1,0.2,0.3",
        "post.tonemap.curve": "filmic", "post.photofilter.density": "0.5"})
    c = tmp_path / "c.png"
    passkit.render(str(plain), str(c), profile=str(profile), pipeline="forward")
    pa, pb, pc = (read_image(str(p))[0] for p in (a, b, c))
    assert np.array_equal(pa, pb) and np.abs(pa - pc).max() > 10 / 255


def test_bad_post_settings_are_errors(tmp_path):
    stage = str(ROOT / "stages" / "basic.usda")
    for key, value in (("post.bloom.levels", "2"), ("post.photofilter.density", "1.5"), ("post.photofilter.color", "red"), ("post.combined", "maybe")):
        with pytest.raises(passkit.PasskitError, match=key.replace(".", r"\.")):
            Session(stage, overrides={key: value})


def test_blur_taps_define_writes_the_float32_table_in_order():
    """BLUR_TAPS (the blur's unrolled sum) holds gaussian_taps' rows as the float32 the uniform table held."""
    from passkit_post import blur_taps_define

    for sigma in (0.5, 2.0, 3.7):
        for bilinear in (False, True):
            taps = gaussian_taps(sigma, bilinear)
            text = blur_taps_define(taps)
            rows = [tuple(float(v) for v in item.split(",")) for item in text.replace("TAP(", "").split(")") if item.strip()]
            assert len(rows) == len(taps) and text.count("TAP(") == len(taps)
            np.testing.assert_array_equal(np.array(rows, np.float32), taps.astype(np.float32))
    assert blur_taps_define(np.array([[-1.0, 0.25], [0.0, 0.5], [1.0, 0.25]])) == "TAP(-1.0, 0.25) TAP(0.0, 0.5) TAP(1.0, 0.25)"
