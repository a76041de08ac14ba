// forward.frag.glsl: every light per pixel (a batch of up to MAX_LIGHTS per draw), world space.
// Batches after the first add with blending; only the first adds emissive and ambient (u_base = 1).
// TRANSPARENT (forward.transparent): one batch per blended surface, the shadow light looked up in the atlas
// (shadow_lookup.glsl), premultiplied for the "over" blend: UsdPreviewSurface premultiplies its diffuse by the
// opacity and adds specular and emission whole, as Storm does; the Blinn-Phong model premultiplies everything.
#include "material.glsl"
#include "surface.glsl"
#ifndef TRANSPARENT
#define TRANSPARENT 0
#endif

uniform vec4 u_eye;  // the camera's eye, homogeneous world coordinates (Camera.eye)
uniform float u_base;
uniform float u_output_scale;
uniform float u_light_count;
// xyz: position (w = falloff radius > 0, point light: passkit.core.falloff) or unit direction toward the light (w = 0).
uniform vec4 u_light_a[MAX_LIGHTS];
#include "shadow_lookup.glsl"
#if SHADOWS && !TRANSPARENT
uniform sampler2D u_shadow_mask;  // csm's deferred mask at the internal size: R = lit fraction
uniform vec2 u_inv_size;
#endif
// rgb: colour (color * intensity * 2^exposure * UsdLux diffuse/specular); a: falloff exponent (or k, FALLOFF_INVERSE_QUADRATIC).
// Specular-only entry: rgb negated; diffuse-only entry: a = -1 - exponent (passkit.lighting.encode_entry).
uniform vec4 u_light_b[MAX_LIGHTS];
#if SHAPED
// Shaped lights (passkit.lighting.shape_entry): c = the light's frame as a unit quaternion
// (light -> world); d = (lobe, focus, cone angle, smooth start) of emission_shape (lighting.glsl).
uniform vec4 u_light_c[MAX_LIGHTS];
uniform vec4 u_light_d[MAX_LIGHTS];
#endif

void main() {
    material_clip();
    Surface s = material_surface();
    vec3 v = toward_eye(u_eye, v_world_pos);

    float shadow = 1.0;  // for the shadow-casting light (a.w < 0)
#if SHADOWS && TRANSPARENT
    shadow = shadow_at(v_world_pos);
#elif SHADOWS
    shadow = TEXTURE2D(u_shadow_mask, gl_FragCoord.xy * u_inv_size).r;
#endif
    vec3 diffuse = vec3(0.0);
    vec3 specular = vec3(0.0);
    for (int i = 0; i < MAX_LIGHTS; i++) {
        if (float(i) >= u_light_count) break;
        vec4 a = u_light_a[i];
        vec4 b = u_light_b[i];
        vec3 l = a.xyz;
        float att = 1.0;
        float spec_only = min(b.r, min(b.g, b.b)) < 0.0 ? 1.0 : 0.0;
        float diff_only = b.a < 0.0 ? 1.0 : 0.0;
        vec3 c = abs(b.rgb);
        if (a.w > 0.0) {
            vec3 to_light = a.xyz - v_world_pos;
            float d = length(to_light);
            l = to_light / max(d, 1e-6);
            att = point_falloff(d, a.w, b.a < 0.0 ? -1.0 - b.a : b.a);
#if SHAPED
            att *= emission_shape(quat_rotate_inverse(u_light_c[i], -l), u_light_d[i]);
#endif
        } else if (a.w < 0.0) {
            att = shadow;
        }
        vec3 ld, ls;
        surface_light(s, l, v, ld, ls);
        diffuse += ld * (att * (1.0 - spec_only)) * c;
        specular += ls * (att * (1.0 - diff_only)) * c;
    }
    vec3 amb_diffuse, amb_specular;
    surface_ambient(s, v, amb_diffuse, amb_specular);
    diffuse += u_base * amb_diffuse;
    specular += u_base * amb_specular;
    vec3 emissive = u_base * s.emissive;
#if TRANSPARENT && SURFACE_SIMPLE_LIGHTING
    FRAG_COLOR = vec4((diffuse + specular + emissive) * s.opacity * u_output_scale, s.opacity);  // premultiplied over
#elif TRANSPARENT
    FRAG_COLOR = vec4((diffuse * s.opacity + specular + emissive) * u_output_scale, s.opacity);  // Storm: diffuse premultiplied
#else
    FRAG_COLOR = vec4((diffuse + specular + emissive) * u_output_scale, 1.0);
#endif
}
