// present.frag.glsl: the last post pass, internal size -> back buffer.
//   COMBINED 1: per texel of the 2x2 bilinear footprint of the scene target, exposed radiance
//     + intensity * bloom -> filmic tone map -> photo filter; the four results are interpolated
//     bilinearly, then display-encoded. Grading each texel before the interpolation is what the
//     separate chain does (its passes run at the internal size), so the two agree.
//   COMBINED 0: the graded target of the separate chain, bilinear, display-encoded; with LDR_SQRT
//     (rgba8, sqrt-encoded) the four texels are decoded before the interpolation, as above.
#include "post.glsl"

VARYING vec2 v_uv;
uniform float u_gamma;  // > 0: power law; <= 0: sRGB curve
uniform vec2 u_src_size;  // the internal size: of the scene target, or of the graded target
#if COMBINED
uniform sampler2D u_scene;
uniform float u_scale;  // decode * 2^post.exposure * the camera's exposure scale
uniform float u_bias;
uniform vec3 u_tint;
uniform float u_density;
#if BLOOM
uniform sampler2D u_bloom;
uniform float u_bloom_scale;  // intensity * decode of the bloom targets
#endif

vec3 grade(vec2 uv, vec3 bloom) {
    return post_grade(TEXTURE2D(u_scene, uv).rgb * u_scale + bloom, u_bias, u_tint, u_density);
}
#else
uniform sampler2D u_graded;

vec3 grade(vec2 uv, vec3 bloom) {
    return ldr_load(TEXTURE2D(u_graded, uv).rgb);
}
#endif

void main() {
#if COMBINED || LDR_SQRT
    vec3 bloom = vec3(0.0);
#if COMBINED && BLOOM
    bloom = TEXTURE2D(u_bloom, v_uv).rgb * u_bloom_scale;
#endif
    vec2 lo, hi, f;
    bilinear_footprint(v_uv, u_src_size, lo, hi, f);
    vec3 bottom = mix(grade(lo, bloom), grade(vec2(hi.x, lo.y), bloom), f.x);
    vec3 top = mix(grade(vec2(lo.x, hi.y), bloom), grade(hi, bloom), f.x);
    vec3 ldr = mix(bottom, top, f.y);
#else
    vec3 ldr = TEXTURE2D(u_graded, v_uv).rgb;
#endif
    FRAG_COLOR = vec4(display_encode(ldr, u_gamma), 1.0);
}
