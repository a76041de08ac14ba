// gbuffer.glsl: the light pre-pass G-buffer layouts (numpy twins in plugins/lpp/encoding.py).
//
// GBUFFER_PACKED = 1 ("packed", no depth texture): one rgba16f target,
//   R = positive linear view depth (metres), GB = spheremap-encoded view normal, A = the encoded lobe.
// GBUFFER_PACKED = 0 ("depth"): RGB = view normal without encoding (n * 0.5 + 0.5 when
//   GBUFFER_UNORM, i.e. an 8-bit target), A = the encoded lobe; depth from the depth texture, read
//   through its copy (lpp.depth_copy: 24 bits in RGB, coverage in A) by the passes that also test
//   against the depth buffer.
#include "common.glsl"
#include "depth_pack.glsl"
#include "position.glsl"

const float GLOSS_LOG2_MAX = 11.0;  // glossiness exponents 1 .. 2048
#ifndef SURFACE_BLINN_PHONG
#define SURFACE_BLINN_PHONG 0
#endif

// Spheremap transform of "A bit more deferred - CryEngine 3", z negated for GL view space
// (visible normals point toward +Z). Output in [0, 1].
vec2 encode_normal(vec3 n) {
    float len = length(n.xy);
    vec2 dir = len > 1e-8 ? n.xy / len : vec2(1.0, 0.0);
    return dir * sqrt(max(n.z * 0.5 + 0.5, 0.0)) * 0.5 + 0.5;
}

vec3 decode_normal(vec2 stored) {
    vec2 e = stored * 2.0 - 1.0;
    float len2 = dot(e, e);
    float z = 2.0 * len2 - 1.0;
    vec2 xy = e / max(sqrt(len2), 1e-8) * sqrt(max(1.0 - z * z, 0.0));
    return vec3(xy, z);
}

// The specular lobe's parameter in A: the Blinn-Phong exponent as log2(gloss) / 11 (SURFACE_BLINN_PHONG),
// else UsdPreviewSurface's roughness, clamped to [0, 1] (surface.model; passkit.surface_model).
float encode_gloss(float gloss) {
#if SURFACE_BLINN_PHONG
    return log2(clamp(gloss, 1.0, 2048.0)) / GLOSS_LOG2_MAX;
#else
    return clamp(gloss, 0.0, 1.0);
#endif
}

float decode_gloss(float stored) {
#if SURFACE_BLINN_PHONG
    return exp2(stored * GLOSS_LOG2_MAX);
#else
    return stored;
#endif
}

// The G-buffer texel for a view-space unit normal, the lobe parameter (gloss or roughness) and a positive view depth.
vec4 gbuffer_encode(vec3 n, float gloss, float depth) {
#if GBUFFER_PACKED
    return vec4(depth, encode_normal(n), encode_gloss(gloss));
#elif GBUFFER_UNORM
    return vec4(n * 0.5 + 0.5, encode_gloss(gloss));
#else
    return vec4(n, encode_gloss(gloss));
#endif
}

uniform sampler2D u_gbuffer;
#if !GBUFFER_PACKED
uniform sampler2D u_depth_copy;
#endif
uniform vec4 u_proj_depth;  // position.glsl

// Decode the G-buffer at uv: unit view normal, lobe parameter (gloss or roughness) and positive view depth (0 where nothing was drawn).
float gbuffer_decode(vec2 uv, out vec3 n, out float gloss) {
    vec4 g = TEXTURE2D(u_gbuffer, uv);
    gloss = decode_gloss(g.a);
#if GBUFFER_PACKED
    n = decode_normal(g.gb);
    return g.r;  // cleared to 0 where nothing was drawn
#else
#if GBUFFER_UNORM
    n = normalize(g.rgb * 2.0 - 1.0);
#else
    n = normalize(g.rgb);
#endif
    vec4 copy = TEXTURE2D(u_depth_copy, uv);
    if (copy.a < 0.5) n = vec3(0.0, 0.0, 1.0);  // nothing drawn: a finite normal, so callers can weight by 0
    return copy.a > 0.5 ? linear_depth(unpack_unit3(copy.rgb), u_proj_depth) : 0.0;
#endif
}
