// post.glsl: helpers of the post passes (the grade itself is passkit/core/shader/glsl/tonemap.glsl).
#include "tonemap.glsl"

#ifndef LDR_SQRT
#define LDR_SQRT 0
#endif
#ifndef DISPLAY_SQRT
#define DISPLAY_SQRT 0
#endif

// The display encode of post.gamma (color.glsl). DISPLAY_SQRT 1 (post.gamma = 2, the iOS profiles):
// c^(1/2) as sqrt, the same curve without pow's exp2(log2) (about a quarter of an upsample's cost on llvmpipe).
vec3 post_display_encode(vec3 c, float gamma) {
#if DISPLAY_SQRT
    return sqrt(saturate(c));
#else
    return display_encode(c, gamma);
#endif
}

// Bright-pass weight: the part of c above the luminance threshold, hue kept.
vec3 bright_part(vec3 c, float threshold) {
    float l = luminance(c);
    return c * (max(l - threshold, 0.0) / max(l, 1e-4));
}

// Tone-mapped intermediates (separate mode): linear in float targets; sqrt-encoded in rgba8
// (no half-float targets), which keeps their step below 1/255 after the display encode.
vec3 ldr_store(vec3 c) {
#if LDR_SQRT
    return sqrt(saturate(c));
#else
    return c;
#endif
}

vec3 ldr_load(vec3 s) {
#if LDR_SQRT
    return s * s;
#else
    return s;
#endif
}

// The 2x2 texel footprint of a bilinear tap at uv in a texture of `size`, clamped to the edge
// like GL_CLAMP_TO_EDGE: texel centres lo and hi, and the weights of hi in f.
void bilinear_footprint(vec2 uv, vec2 size, out vec2 lo, out vec2 hi, out vec2 f) {
    vec2 inv = 1.0 / size;
    vec2 p = uv * size - 0.5;
    vec2 i = floor(p);
    f = p - i;
    lo = clamp((i + 0.5) * inv, 0.5 * inv, 1.0 - 0.5 * inv);
    hi = clamp((i + 1.5) * inv, 0.5 * inv, 1.0 - 0.5 * inv);
}
