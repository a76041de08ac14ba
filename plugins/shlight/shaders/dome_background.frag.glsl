// dome_background.frag.glsl: the DomeLight's lat-long map where nothing was drawn (the shlight.dome pass).
// Direction: Storm's sky dome, the point at the pixel on the far plane, normalised, turned from view space
// into the dome's frame (u_view_to_dome); radiance as the map stores it (Storm draws the map itself).
#include "scene_depth.glsl"
#include "latlong.glsl"

VARYING vec2 v_uv;
uniform sampler2D u_dome;
uniform mat3 u_view_to_dome;
uniform vec4 u_proj_ray;  // position.glsl
uniform float u_output_scale;  // the scene target's encoding

void main() {
    if (scene_view_depth(v_uv) > 0.0) {
        discard;  // geometry was drawn here
    }
    float far = linear_depth(1.0, u_proj_depth);
    vec3 p = view_position(v_uv * 2.0 - 1.0, far, u_proj_ray, u_proj_depth);
    vec3 d = normalize(u_view_to_dome * p);
    FRAG_COLOR = vec4(TEXTURE2D(u_dome, latlong_texcoord(d)).rgb * u_output_scale, 1.0);
}
