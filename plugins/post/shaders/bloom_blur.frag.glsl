// bloom_blur.frag.glsl: one direction of the separable Gaussian. BLUR_TAPS is the tap table of
// passkit_post.gaussian_taps written out as TAP(offset, weight) TAP(offset, weight) ... (offsets in
// source texels along u_dir; bilinear pairs or single texels): the sum is unrolled with constant
// offsets and weights, which llvmpipe runs in about 0.6 of the time of a loop over a uniform table.
VARYING vec2 v_uv;
uniform sampler2D u_src;
uniform vec2 u_dir;  // one texel of the source along the blur direction

#define TAP(offset, weight) sum += TEXTURE2D(u_src, v_uv + u_dir * (offset)).rgb * (weight);

void main() {
    vec3 sum = vec3(0.0);
    BLUR_TAPS
    FRAG_COLOR = vec4(sum, 1.0);
}
