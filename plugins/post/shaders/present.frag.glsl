// present.frag.glsl: the last post pass's draw into the back buffer, internal size -> back buffer.
//   COMBINED 1 (post.grade = backbuffer): per texel of the 2x2 bilinear footprint of the scene
//     target, exposed radiance + intensity * bloom -> filmic tone map -> photo filter; the four
//     results are interpolated bilinearly, then display-encoded. Grading each texel before the
//     interpolation is what the separate chain does (its passes run at the internal size), so the
//     two agree.
//   COMBINED 0: post_graded (the separate chain's, or post.grade = internal's draw), bilinear,
//     display-encoded; with LDR_SQRT (rgba8, sqrt-encoded) the four texels are decoded before the
//     interpolation, as above.
#include "grade.glsl"

VARYING vec2 v_uv;
uniform float u_gamma;  // > 0: power law; <= 0: sRGB curve
uniform vec2 u_src_size;  // the internal size: of the scene target, or of the graded target
#if COMBINED
vec3 grade(vec2 uv, vec3 bloom) {
    return grade_texel(uv, bloom);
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
#if COMBINED
    bloom = bloom_term(v_uv);
#endif
    vec2 lo, hi, f;
    bilinear_footprint(v_uv, u_src_size, lo, hi, f);
    vec3 bottom = mix(grade(lo, bloom), grade(vec2(hi.x, lo.y), bloom), f.x);
    vec3 top = mix(grade(vec2(lo.x, hi.y), bloom), grade(hi, bloom), f.x);
    vec3 ldr = mix(bottom, top, f.y);
#else
    vec3 ldr = TEXTURE2D(u_graded, v_uv).rgb;
#endif
    FRAG_COLOR = vec4(post_display_encode(ldr, u_gamma), 1.0);
}
