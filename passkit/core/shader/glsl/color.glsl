// color.glsl: display encoding (numpy twins in passkit/color.py).
#include "common.glsl"

// The sRGB transfer function (IEC 61966-2-1), linear [0, 1] -> encoded.
vec3 srgb_encode(vec3 c) {
    c = saturate(c);
    vec3 lo = c * 12.92;
    vec3 hi = 1.055 * pow(c, vec3(1.0 / 2.4)) - 0.055;
    return mix(lo, hi, step(vec3(0.0031308), c));
}

// gamma > 0: c^(1/gamma); gamma <= 0 selects the sRGB curve.
vec3 display_encode(vec3 c, float gamma) {
    return gamma > 0.0 ? pow(saturate(c), vec3(1.0 / gamma)) : srgb_encode(c);
}
