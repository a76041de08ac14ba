// light_directional.frag.glsl: up to MAX_DIRECTIONAL directional lights in one full-screen pass.
// (One pass per light costs a full-screen pass each on a fill-bound device; the G-buffer is
// decoded once here for all of them.)
#include "gbuffer.glsl"
#include "lightbuffer.glsl"

VARYING vec2 v_uv;

uniform vec4 u_proj_ray;
uniform float u_store_scale;
uniform float u_dir_count;
uniform vec4 u_dir[MAX_DIRECTIONAL];  // xyz: view space, unit, toward the light; w: 1 = multiply by the shadow mask
uniform vec4 u_dir_color[MAX_DIRECTIONAL];  // rgb: colour
uniform vec4 u_dir_terms[MAX_DIRECTIONAL];  // x, y: UsdLux inputs:diffuse, inputs:specular
#if SHADOWS
uniform sampler2D u_shadow_mask;
#endif

void main() {
    vec3 n;
    float gloss;
    float depth = gbuffer_decode(v_uv, n, gloss);
    vec3 p = view_position(v_uv * 2.0 - 1.0, max(depth, 1e-3), u_proj_ray, u_proj_depth);
    vec3 v = toward_eye(view_eye(u_proj_depth), p);
    float covered = depth > 0.0 ? 1.0 : 0.0;  // background: add nothing (no discard, see light_point)
    float mask = 1.0;
#if SHADOWS
    mask = TEXTURE2D(u_shadow_mask, v_uv).r;
#endif
    vec4 sum = vec4(0.0);
    for (int i = 0; i < MAX_DIRECTIONAL; i++) {
        if (float(i) >= u_dir_count) break;
        float att = covered * mix(1.0, mask, u_dir[i].w);
        sum += light_terms(light_contribution(n, u_dir[i].xyz, v, gloss, att, u_dir_color[i].rgb), u_dir_terms[i].xy);
    }
    FRAG_COLOR = sum * u_store_scale;
}
