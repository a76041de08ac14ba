// light_volume.vert.glsl: a convex sphere (unit inradius) scaled to each point light's volume.
ATTRIBUTE vec3 a_position;
INSTANCE_ATTRIBUTE vec4 i_light_a;  // world position xyz, volume radius (metres) w
INSTANCE_ATTRIBUTE vec4 i_light_b;  // colour rgb, falloff exponent (linear) or k (inverse quadratic)
#if SHAPED
INSTANCE_ATTRIBUTE vec4 i_light_c;  // the light's frame as a unit quaternion, light -> view space
INSTANCE_ATTRIBUTE vec4 i_light_d;  // (lobe, focus, cone angle, smooth start): emission_shape (lighting.glsl)
#endif

uniform mat4 u_view;
uniform mat4 u_proj;
uniform float u_clamp_far;  // 1: pull vertices beyond the far plane onto it (volumes the far plane would cut)

VARYING vec4 v_light;  // view-space position, volume radius
VARYING vec4 v_color;
#if SHAPED
VARYING vec4 v_orientation;
VARYING vec4 v_shape;
#endif

void main() {
    vec4 view = u_view * vec4(i_light_a.xyz + a_position * i_light_a.w, 1.0);
    v_light = vec4((u_view * vec4(i_light_a.xyz, 1.0)).xyz, i_light_a.w);
    v_color = i_light_b;
#if SHAPED
    v_orientation = i_light_c;
    v_shape = i_light_d;
#endif
    gl_Position = u_proj * view;
    if (u_clamp_far > 0.5) gl_Position.z = min(gl_Position.z, gl_Position.w);
}
