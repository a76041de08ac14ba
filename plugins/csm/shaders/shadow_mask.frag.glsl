// shadow_mask.frag.glsl: the deferred shadow mask: position from depth, cascade, 2x2 PCF compare.
// R: 1 = lit, 0 = shadowed (1 beyond the last cascade and where nothing was drawn);
// GBA: the view depth / u_depth_scale in 24 bits, so the blur reads one texture per tap.
#include "scene_depth.glsl"
#include "depth_pack.glsl"

VARYING vec2 v_uv;

uniform vec4 u_proj_ray;
uniform mat4 u_view_to_atlas[MAX_CASCADES];  // view space -> atlas (uv, depth) of each cascade
uniform vec4 u_splits;  // far view depth of cascades 0..3
uniform vec4 u_receiver_bias;  // per cascade, in atlas depth units (csm.bias.receiver texels)
uniform float u_count;
uniform vec2 u_atlas_size;  // texels
uniform float u_depth_scale;  // metres: view depths are stored divided by it

#if COMPARE_HARDWARE
uniform sampler2DShadow u_atlas;
#else
uniform sampler2D u_atlas;
#endif

float stored_depth(vec2 uv) {
#if SHADOW_PACKED
    return unpack_depth(TEXTURE2D(u_atlas, uv));
#elif COMPARE_HARDWARE
    return 0.0;  // unused
#else
    return TEXTURE2D(u_atlas, uv).r;
#endif
}

// Lit fraction at atlas uv for reference depth ref: GL_LINEAR on a compare sampler, or the same
// bilinear weights over four compares in the shader (twin: passkit_csm.cascades.pcf_2x2).
float shadow_compare(vec2 uv, float ref) {
#if COMPARE_HARDWARE
    return SHADOW2D(u_atlas, vec3(uv, ref));
#else
    vec2 st = uv * u_atlas_size - 0.5;
    vec2 base = floor(st);
    vec2 f = st - base;
    vec2 t = (base + 0.5) / u_atlas_size;
    vec2 dx = vec2(1.0 / u_atlas_size.x, 0.0);
    vec2 dy = vec2(0.0, 1.0 / u_atlas_size.y);
    float a = ref <= stored_depth(t) ? 1.0 : 0.0;
    float b = ref <= stored_depth(t + dx) ? 1.0 : 0.0;
    float c = ref <= stored_depth(t + dy) ? 1.0 : 0.0;
    float d = ref <= stored_depth(t + dx + dy) ? 1.0 : 0.0;
    return mix(mix(a, b, f.x), mix(c, d, f.x), f.y);
#endif
}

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
    if (depth > 0.0 && tile >= 0.0 && coord.z < 1.0) {
        // keep the 2x2 footprint inside the cascade's tile
        float lo = tile / u_count + 0.5 / u_atlas_size.x;
        float hi = (tile + 1.0) / u_count - 0.5 / u_atlas_size.x;
        vec2 uv = vec2(clamp(coord.x, lo, hi), clamp(coord.y, 0.5 / u_atlas_size.y, 1.0 - 0.5 / u_atlas_size.y));
        lit = shadow_compare(uv, coord.z);
    }
    FRAG_COLOR = vec4(lit, pack_unit3(clamp(depth / u_depth_scale, 0.0, 0.999999)));
}
