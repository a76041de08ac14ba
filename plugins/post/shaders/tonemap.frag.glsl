// tonemap.frag.glsl (separate mode): the tone curve of post.tonemap.curve, at the internal size.
#include "post.glsl"

VARYING vec2 v_uv;
uniform sampler2D u_hdr;
uniform float u_decode;
uniform float u_bias;

void main() {
    FRAG_COLOR = vec4(ldr_store(tone_curve(TEXTURE2D(u_hdr, v_uv).rgb * u_decode, u_bias)), 1.0);
}
