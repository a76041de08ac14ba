// light_point.frag.glsl: one point light, for the pixels its volume covers.
#include "gbuffer.glsl"
#include "lightbuffer.glsl"

VARYING vec4 v_light;
VARYING vec4 v_color;
#if SHAPED
VARYING vec4 v_orientation;  // the light's frame, light -> view space (unit quaternion)
VARYING vec4 v_shape;  // (lobe, focus, cone angle, smooth start)
#endif

uniform vec2 u_inv_size;  // 1 / light-buffer size
uniform vec4 u_proj_ray;
uniform float u_store_scale;  // 1, or 1 / LIGHT_RANGE for an rgba8 light buffer

void main() {
    vec2 uv = gl_FragCoord.xy * u_inv_size;
    vec3 n;
    float gloss;
    float depth = gbuffer_decode(uv, n, gloss);
    // no discard for background pixels (depth 0): it would turn off early depth/stencil rejection
    vec3 p = view_position(uv * 2.0 - 1.0, depth, u_proj_ray, u_proj_depth);
    vec3 to_light = v_light.xyz - p;
    float d = length(to_light);
    vec3 color = v_color.rgb;
    float exponent_or_k = v_color.a;
    vec2 terms = entry_terms(color, exponent_or_k);
    float att = depth > 0.0 ? point_falloff(d, v_light.w, exponent_or_k) : 0.0;
    vec3 l = to_light / max(d, 1e-6);
#if SHAPED
    att *= emission_shape(quat_rotate_inverse(v_orientation, -l), v_shape);
#endif
    FRAG_COLOR = light_terms(light_contribution(n, l, toward_eye(view_eye(u_proj_depth), p), gloss, att, color), terms) * u_store_scale;
}
