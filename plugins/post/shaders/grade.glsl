// grade.glsl: the combined chain's grade of one scene texel, shared by post.present's two methods
// (post.grade): exposed radiance + intensity * bloom -> tone curve -> photo filter (tonemap.glsl),
// tone-mapped linear [0, 1] (above 1 where the photo filter lifts a channel).
#include "post.glsl"

#ifndef BLOOM
#define BLOOM 0
#endif

uniform sampler2D u_scene;
uniform float u_scale;  // decode * 2^post.exposure * the camera's exposure scale
uniform float u_bias;
uniform vec3 u_tint;
uniform float u_density;
#if BLOOM
uniform sampler2D u_bloom;
uniform float u_bloom_scale;  // intensity * decode of the bloom targets
#endif

// intensity * bloom at uv (bilinear: bloom0 is at half the internal size); 0 without bloom.
vec3 bloom_term(vec2 uv) {
#if BLOOM
    return TEXTURE2D(u_bloom, uv).rgb * u_bloom_scale;
#else
    return vec3(0.0);
#endif
}

// The scene texel at uv (a texel centre, nearest) with `bloom` added, graded.
vec3 grade_texel(vec2 uv, vec3 bloom) {
    return post_grade(TEXTURE2D(u_scene, uv).rgb * u_scale + bloom, u_bias, u_tint, u_density);
}
