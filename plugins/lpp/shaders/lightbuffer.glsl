// lightbuffer.glsl: what one light adds to the light buffer (numpy twin: encoding.accumulate / lobes).
// RGB += N.L * att * colour * diffuse; A += spec * att * luminance(colour) * specular, where spec is
// (N.H)^gloss * N.L (SURFACE_BLINN_PHONG) or UsdPreviewSurface's specular lobe without its fresnel colour,
// D G / (4 N.L N.E + 0.001) * N.L of the G-buffer's roughness (preview_surface.glsl): the material pass
// multiplies it by the surface's F0 (docs/lpp.md "UsdPreviewSurface").
#include "lighting.glsl"
#include "preview_surface.glsl"

vec4 light_contribution(vec3 n, vec3 l, vec3 v, float gloss, float att, vec3 color) {
#if SURFACE_BLINN_PHONG
    vec2 ds = blinn_phong(n, l, v, gloss) * att;
#else
    vec3 hv = l + v;
    vec3 h = hv / max(length(hv), 1e-6);
    float n_dot_l = max(dot(n, l), 0.0);
    float spec = ps_specular_lobe(vec3(1.0), vec3(1.0), gloss, 0.0, n_dot_l, max(dot(n, v), 0.0), max(dot(n, h), 0.0)).x;
    vec2 ds = vec2(n_dot_l, spec * n_dot_l) * att;
#endif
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

