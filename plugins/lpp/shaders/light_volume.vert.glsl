// light_volume.vert.glsl: a convex sphere (unit inradius) scaled to each point light's volume, or
// (SILHOUETTE 1) a flat polygon (unit inradius, xy) around the volume's silhouette, drawn at its far depth.
#ifndef SILHOUETTE
#define SILHOUETTE 0
#endif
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

#if SILHOUETTE
// The silhouette polygon of a sphere (view-space centre c, radius r) whose every point is farther than
// r + 2 near from the eye (plugins/lpp volumes_at_the_near_plane): the polygon lies in the plane through c
// perpendicular to the axis from the eye (perspective; -Z for orthographic) and circumscribes the circle
// where the sphere's tangent cone from the eye meets that plane, so it covers every pixel whose ray
// enters the sphere. Its depth is the sphere's farthest view depth, c.z - r, at every vertex, so
// the depth test `>=` passes exactly the surfaces in front of that plane, like the volume's back faces.
// (Twin: passkit_lpp.volume.silhouette_polygon.)
vec4 silhouette_vertex(vec3 c, float r, vec2 corner) {
    bool ortho = u_proj[3][3] > 0.5;  // P[3][3]: 1 orthographic, 0 perspective
    float d = length(c);
    vec3 axis = ortho ? vec3(0.0, 0.0, -1.0) : c / d;
    float rho = ortho ? r : r * d / sqrt(max(d * d - r * r, 1e-12));  // the tangent cone's radius at c
    // the helper axis swaps from +Y to +X at |axis.y| 0.99, as passkit.basis_from_direction's (BASIS_HELPER_SWAP)
    vec3 u = normalize(cross(axis, abs(axis.y) < 0.99 ? vec3(0.0, 1.0, 0.0) : vec3(1.0, 0.0, 0.0)));
    vec3 v = cross(axis, u);
    vec4 clip = u_proj * vec4(c + rho * (corner.x * u + corner.y * v), 1.0);
    float z_far = c.z - r;  // GL view space looks down -Z: the farthest depth is the most negative z
    clip.z = (u_proj[2][2] * z_far + u_proj[3][2]) / (u_proj[2][3] * z_far + u_proj[3][3]) * clip.w;
    return clip;
}
#endif

void main() {
    v_light = vec4((u_view * vec4(i_light_a.xyz, 1.0)).xyz, i_light_a.w);
    v_color = i_light_b;
#if SHAPED
    v_orientation = i_light_c;
    v_shape = i_light_d;
#endif
#if SILHOUETTE
    gl_Position = silhouette_vertex(v_light.xyz, i_light_a.w, a_position.xy);
#else
    gl_Position = u_proj * (u_view * vec4(i_light_a.xyz + a_position * i_light_a.w, 1.0));
    if (u_clamp_far > 0.5) gl_Position.z = min(gl_Position.z, gl_Position.w);
#endif
}
