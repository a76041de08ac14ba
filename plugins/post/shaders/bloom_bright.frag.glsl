// bloom_bright.frag.glsl: scene target -> half size: the part above the threshold of each of the
// 2x2 source texels (nearest taps), averaged, so the sum of the bright energy is kept.
#include "post.glsl"

VARYING vec2 v_uv;
uniform sampler2D u_scene;
uniform vec2 u_src_texel;  // 1 / the scene target's size
uniform float u_scale;  // decode (1 / the scene's range encoding) * 2^post.exposure * camera exposure scale
uniform float u_threshold;
uniform float u_store_scale;  // 1, or 1 / the range encoding of rgba8 bloom targets

void main() {
    vec2 h = 0.5 * u_src_texel;
    vec3 sum = bright_part(TEXTURE2D(u_scene, v_uv + vec2(-h.x, -h.y)).rgb * u_scale, u_threshold);
    sum += bright_part(TEXTURE2D(u_scene, v_uv + vec2(h.x, -h.y)).rgb * u_scale, u_threshold);
    sum += bright_part(TEXTURE2D(u_scene, v_uv + vec2(-h.x, h.y)).rgb * u_scale, u_threshold);
    sum += bright_part(TEXTURE2D(u_scene, v_uv + vec2(h.x, h.y)).rgb * u_scale, u_threshold);
    FRAG_COLOR = vec4(sum * (0.25 * u_store_scale), 1.0);
}
