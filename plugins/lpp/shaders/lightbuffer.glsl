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

