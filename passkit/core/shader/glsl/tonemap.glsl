// tonemap.glsl: HDR -> display, shared by every post pass (numpy twins in passkit/core/shader/tonemap.py).
//
// Filmic tone curve (John Hable, "Filmic Tonemapping Operators", filmicgames.com/archives/75):
//   f(x) = (x (A x + C B) + D E) / (x (A x + B) + D F) - E / F
//   ldr  = f(bias * hdr) / f(W)          hdr: exposed linear radiance (radiance * 2^post.exposure * camera exposure scale)
// A = 0.15 (shoulder strength), B = 0.50 (linear strength), C = 0.10 (linear angle),
// D = 0.20 (toe strength), E = 0.02 (toe numerator), F = 0.30 (toe denominator), W = 11.2 (white point).
// The result reaches 1 at hdr = W / bias and is clipped there by the display encode.
// post.tonemap.curve = none (FILMIC 0, the default): no curve, the exposed radiance clipped to [0, 1], as
// usdrecord (Storm) writes its colour buffer to an 8-bit image.
//
// Photo filter (the classic "Photo Filter" adjustment, "Preserve Luminosity" on):
//   filtered = mix(c, c * tint, density)                          (multiply by the filter colour, at density)
//   out      = filtered * luminance(c) / max(luminance(filtered), 1e-5)
#include "color.glsl"

const float HABLE_A = 0.15;
const float HABLE_B = 0.50;
const float HABLE_C = 0.10;
const float HABLE_D = 0.20;
const float HABLE_E = 0.02;
const float HABLE_F = 0.30;
const float HABLE_W = 11.2;

vec3 hable_curve(vec3 x) {
    return (x * (HABLE_A * x + HABLE_C * HABLE_B) + HABLE_D * HABLE_E) / (x * (HABLE_A * x + HABLE_B) + HABLE_D * HABLE_F) - HABLE_E / HABLE_F;
}

float hable_curve(float x) {
    return (x * (HABLE_A * x + HABLE_C * HABLE_B) + HABLE_D * HABLE_E) / (x * (HABLE_A * x + HABLE_B) + HABLE_D * HABLE_F) - HABLE_E / HABLE_F;
}

// Exposed linear radiance -> tone-mapped linear [0, 1] (above 1 past the white point).
vec3 tonemap_filmic(vec3 hdr, float bias) {
    return hable_curve(bias * max(hdr, vec3(0.0))) / hable_curve(HABLE_W);
}

// Tint at density in [0, 1] with the luminance of c kept.
vec3 photo_filter(vec3 c, vec3 tint, float density) {
    vec3 filtered = mix(c, c * tint, density);
    return filtered * (luminance(c) / max(luminance(filtered), 1e-5));
}

#ifndef FILMIC
#define FILMIC 0
#endif

// The tone curve post.tonemap.curve names: filmic (FILMIC 1), or none (clipped to [0, 1], nothing else).
vec3 tone_curve(vec3 hdr, float bias) {
#if FILMIC
    return tonemap_filmic(hdr, bias);
#else
    return clamp(hdr, 0.0, 1.0);
#endif
}

// The whole grade before the display encode: tone curve, then photo filter.
vec3 post_grade(vec3 hdr, float bias, vec3 tint, float density) {
    return photo_filter(tone_curve(hdr, bias), tint, density);
}
