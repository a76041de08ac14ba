// bloom_add.frag.glsl (separate mode): exposed scene radiance + intensity * bloom, at the internal size.
#include "post.glsl"

VARYING vec2 v_uv;
uniform sampler2D u_scene;
uniform float u_scale;  // decode * 2^post.exposure * the camera's exposure scale
uniform float u_store_scale;  // 1, or 1 / the range encoding of an rgba8 target
#if BLOOM
uniform sampler2D u_bloom;
uniform float u_bloom_scale;  // intensity * decode of the bloom targets
#endif

void main() {
    vec3 hdr = TEXTURE2D(u_scene, v_uv).rgb * u_scale;
#if BLOOM
    hdr += TEXTURE2D(u_bloom, v_uv).rgb * u_bloom_scale;
#endif
    FRAG_COLOR = vec4(hdr * u_store_scale, 1.0);
}
