// shadow_mask.frag.glsl: the deferred shadow mask: position from depth, cascade, 2x2 PCF compare.
// R: 1 = lit, 0 = shadowed (1 beyond the last cascade and where nothing was drawn);
// GBA: the view depth / u_depth_scale in 24 bits, so the blur reads one texture per tap.
#include "scene_depth.glsl"
#include "shadow_lookup.glsl"

VARYING vec2 v_uv;

uniform vec4 u_proj_ray;
uniform mat4 u_view_to_light;  // view space -> the cascades' shared light basis (passkit_csm.cascades.shared_basis)
uniform vec3 u_cascade_scale[MAX_CASCADES];  // light basis -> atlas (uv, depth) of each cascade: q * scale + offset
uniform vec3 u_cascade_offset[MAX_CASCADES];  // its z less the receiver bias (csm.bias.receiver texels)
uniform vec4 u_splits;  // far view depth of cascades 0..3
uniform float u_count;
uniform float u_depth_scale;  // metres: view depths are stored divided by it

void main() {
    float depth = scene_view_depth(v_uv);
    vec3 p = view_position(v_uv * 2.0 - 1.0, max(depth, 1e-3), u_proj_ray, u_proj_depth);
    // the first cascade reaching past the depth, picked from the last down (twin: passkit_csm.cascades.cascade_coords)
    float tile = -1.0;
    vec3 scale = vec3(0.0);
    vec3 offset = vec3(0.0);
    for (int i = MAX_CASCADES - 1; i >= 0; i--) {
        bool here = float(i) < u_count && depth < u_splits[i];
        tile = here ? float(i) : tile;
        scale = here ? u_cascade_scale[i] : scale;
        offset = here ? u_cascade_offset[i] : offset;
    }
    vec3 coord = (u_view_to_light * vec4(p, 1.0)).xyz * scale + offset;
    float lit = 1.0;
    if (depth > 0.0 && tile >= 0.0) lit = shadow_in_tile(coord, tile / u_count, (tile + 1.0) / u_count);
    FRAG_COLOR = vec4(lit, pack_unit3(clamp(depth / u_depth_scale, 0.0, 0.999999)));
}
