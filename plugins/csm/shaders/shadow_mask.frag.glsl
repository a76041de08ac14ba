// shadow_mask.frag.glsl: the deferred shadow mask: position from depth, cascade, 2x2 PCF compare.
// R: 1 = lit, 0 = shadowed (1 beyond the last cascade and where nothing was drawn);
// GBA: the view depth / u_depth_scale in 24 bits, so the blur reads one texture per tap.
#include "scene_depth.glsl"
#include "shadow_lookup.glsl"

VARYING vec2 v_uv;

uniform vec4 u_proj_ray;
uniform mat4 u_view_to_atlas[MAX_CASCADES];  // view space -> atlas (uv, depth) of each cascade
uniform vec4 u_splits;  // far view depth of cascades 0..3
uniform vec4 u_receiver_bias;  // per cascade, in atlas depth units (csm.bias.receiver texels)
uniform float u_count;
uniform float u_depth_scale;  // metres: view depths are stored divided by it

void main() {
    float depth = scene_view_depth(v_uv);
    vec3 p = view_position(v_uv * 2.0 - 1.0, max(depth, 1e-3), u_proj_ray, u_proj_depth);
    vec4 coord = vec4(0.0);
    float tile = -1.0;
    for (int i = 0; i < MAX_CASCADES; i++) {
        if (tile < 0.0 && float(i) < u_count && depth < u_splits[i]) {
            coord = u_view_to_atlas[i] * vec4(p, 1.0);
            coord.z -= u_receiver_bias[i];
            tile = float(i);
        }
    }
    float lit = 1.0;
    if (depth > 0.0 && tile >= 0.0) lit = shadow_in_tile(coord.xyz, tile / u_count, (tile + 1.0) / u_count);
    FRAG_COLOR = vec4(lit, pack_unit3(clamp(depth / u_depth_scale, 0.0, 0.999999)));
}
