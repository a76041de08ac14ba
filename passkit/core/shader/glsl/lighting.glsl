// lighting.glsl: falloffs, shaped-light emission and the Blinn-Phong lobe (numpy twins in passkit/lighting.py).
// blinn_phong is the surface.model = blinn-phong lobe (surface.glsl): Lambert diffuse + unnormalised Blinn-Phong
// specular, where a light of colour c facing a white Lambertian surface shows c (no 1/pi; "Extracting dominant
// light from Spherical Harmonics"). UsdPreviewSurface's BRDF as Storm evaluates it is preview_surface.glsl.
#include "common.glsl"

// Linear falloff saturate(1 - d / range) ^ exponent; 0 at and beyond range for every exponent >= 0.
// Exponent 0 is "no falloff inside the range": 1 for d < range, 0 from range on. GLSL leaves
// pow(0, y) undefined for y <= 0, so the base 0 (d >= range) never reaches pow.
float falloff_linear(float d, float range, float exponent) {
    float x = saturate(1.0 - d / range);
    return x > 0.0 ? pow(x, exponent) : 0.0;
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

// Storm's inverse-square falloff 1 / d^2 (d in metres, >= INVERSE_SQUARE_MIN_D; the light's colour
// is its intensity at 1 m), 0 from `radius` on (where colour / d^2 falls to 1/256).
#define FALLOFF_INVERSE_SQUARE 1000.0
#define INVERSE_SQUARE_MIN_D 1e-3
float falloff_inverse_square(float d, float radius) {
    float r = max(d, INVERSE_SQUARE_MIN_D);
    return d < radius ? 1.0 / (r * r) : 0.0;
}

// Point-light falloff within `radius` (passkit.core.falloff, the lpp.falloff setting): linear
// falloff_linear(d, radius, exponent), Storm's inverse square for a light whose exponent slot
// holds FALLOFF_INVERSE_SQUARE (a UsdLux light without passkit:range), or
// (FALLOFF_INVERSE_QUADRATIC, every light) 1 / (1 + k d + k d^2) cut to 0 from `radius` on,
// the distance where it drops below lpp.falloff.threshold.
#ifndef FALLOFF_INVERSE_QUADRATIC
#define FALLOFF_INVERSE_QUADRATIC 0
#endif
float point_falloff(float d, float radius, float exponent_or_k) {
#if FALLOFF_INVERSE_QUADRATIC
    return d < radius ? falloff_inverse_quadratic(d, exponent_or_k) : 0.0;
#else
    // halfway: a varying interpolated between equal values may land a hair below them
    return exponent_or_k > 0.5 * FALLOFF_INVERSE_SQUARE ? falloff_inverse_square(d, radius) : falloff_linear(d, radius, exponent_or_k);
#endif
}

// v rotated by the inverse of the unit quaternion q = (x, y, z, w): into the frame q rotates to.
vec3 quat_rotate_inverse(vec4 q, vec3 v) {
    vec3 u = -q.xyz;
    vec3 t = 2.0 * cross(u, v);
    return v + q.w * t + cross(u, t);
}

// Hermite smoothstep that is a step at edge0 when the edges meet (GLSL's is undefined there).
float smoothstep_safe(float edge0, float edge1, float x) {
    float t = saturate((x - edge0) / max(edge1 - edge0, 1e-6));
    return t * t * (3.0 - 2.0 * t);
}

// Angular factor of a shaped point light toward e (unit, from the light, in the light's frame:
// primary axis -Z, a cylinder's axis X). shape = (lobe: 0 none, 1 cosine max(-e.z, 0), 2 sine
// sqrt(1 - e.x^2); focus; cone angle; smooth start), angles in radians: UsdLux ShapingAPI's cone
// (0 beyond the angle, 1 - smoothstep(start, angle, theta) inside) and focus |cos theta|^focus.
float emission_shape(vec3 e, vec4 shape) {
    float c = -e.z;
    float lobe = 1.0;
    if (shape.x > 1.5) {
        lobe = sqrt(max(1.0 - e.x * e.x, 0.0));
    } else if (shape.x > 0.5) {
        lobe = max(c, 0.0);
    }
    float theta = acos(clamp(c, -1.0, 1.0));
    float cone = theta > shape.z ? 0.0 : 1.0 - smoothstep_safe(shape.w, shape.z, theta);
    float focus = shape.y > 0.0 ? pow(abs(c), shape.y) : 1.0;
    return lobe * cone * focus;
}
