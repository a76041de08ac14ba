// lighting.glsl: the shared BRDF and falloff (numpy twins in passkit/core/lighting.py).
// Lambert diffuse + unnormalised Blinn-Phong specular, light colour convention of
// the SH seed post: a light of colour c facing a white Lambertian surface shows c (no 1/pi).
#include "common.glsl"

// Linear falloff saturate(1 - d / range) ^ exponent; 0 at and beyond range.
float falloff_linear(float d, float range, float exponent) {
    return pow(saturate(1.0 - d / range), exponent);
}

// Unit vector from p toward the eye given in homogeneous coordinates of the same space:
// (position, 1) for a perspective camera, (backward axis, 0) for an orthographic one.
vec3 toward_eye(vec4 eye, vec3 p) {
    return normalize(eye.xyz - p * eye.w);
}

// (N.L, (N.H)^gloss * N.L) for unit N, L (toward the light) and V (toward the eye).
vec2 blinn_phong(vec3 n, vec3 l, vec3 v, float gloss) {
    float ndl = saturate(dot(n, l));
    vec3 h = normalize(l + v);
    float spec = ndl > 0.0 ? pow(saturate(dot(n, h)), gloss) * ndl : 0.0;
    return vec2(ndl, spec);
}

// Inverse-quadratic falloff 1 / (1 + k d + k d^2), k in 1/metres (and 1/metres^2).
float falloff_inverse_quadratic(float d, float k) {
    return 1.0 / (1.0 + k * d + k * d * d);
}
