// lightbuffer.glsl: what one light adds to the light buffer (numpy twin: encoding.accumulate).
// RGB += N.L * att * colour * diffuse; A += (N.H)^gloss * N.L * att * luminance(colour) * specular.
#include "lighting.glsl"

vec4 light_contribution(vec3 n, vec3 l, vec3 v, float gloss, float att, vec3 color) {
    vec2 ds = blinn_phong(n, l, v, gloss) * att;
    return vec4(ds.x * color, ds.y * luminance(color));
}

// UsdLux inputs:diffuse / inputs:specular multipliers (x, y): RGB *= diffuse, A *= specular.
vec4 light_terms(vec4 contribution, vec2 terms) {
    return contribution * vec4(terms.xxx, terms.y);
}

// A point-light row carries the multipliers as signs (passkit.lighting.encode_entry):
// a negated colour lights specular only, an exponent (or k) stored as -1 - e lights diffuse only.
// Returns the (diffuse, specular) weights; `color` and `exponent_or_k` are decoded in place.
vec2 entry_terms(inout vec3 color, inout float exponent_or_k) {
    vec2 terms = vec2(min(color.r, min(color.g, color.b)) < 0.0 ? 0.0 : 1.0, exponent_or_k < 0.0 ? 0.0 : 1.0);
    color = abs(color);
    exponent_or_k = exponent_or_k < 0.0 ? -1.0 - exponent_or_k : exponent_or_k;
    return terms;
}

// Point-light falloff inside the volume of radius `radius`: linear saturate(1 - d/radius)^exponent,
// or (FALLOFF_INVERSE_QUADRATIC) 1 / (1 + k d + k d^2), cut at the volume.
float point_falloff(float d, float radius, float exponent_or_k) {
#if FALLOFF_INVERSE_QUADRATIC
    return d < radius ? falloff_inverse_quadratic(d, exponent_or_k) : 0.0;
#else
    return falloff_linear(d, radius, exponent_or_k);
#endif
}
