// shadow_lookup.glsl: sampling the shadow atlas of the shadow contract (passkit/shadows.py), for the
// deferred mask and for passes that shade a surface the mask does not cover (the transparent pass).
// COMPARE_HARDWARE: a depth-compare sampler, GL_LINEAR = 2x2 PCF; else the same bilinear weights over four
// compares in the shader (twin: passkit_csm.cascades.pcf_2x2). SHADOW_PACKED: depth in RGBA8 (depth_pack.glsl).
// Both come from passkit.shadows.lookup_defines(); without them (an include is unconditional) the file
// declares nothing.
#include "depth_pack.glsl"
#ifdef COMPARE_HARDWARE

#if COMPARE_HARDWARE
uniform sampler2DShadow u_atlas;
#else
uniform sampler2D u_atlas;
#endif
uniform vec2 u_atlas_size;  // texels

float stored_depth(vec2 uv) {
#if SHADOW_PACKED
    return unpack_depth(TEXTURE2D(u_atlas, uv));
#elif COMPARE_HARDWARE
    return 0.0;  // unused
#else
    return TEXTURE2D(u_atlas, uv).r;
#endif
}

// Lit fraction at atlas uv for reference depth ref.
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

// Lit fraction of atlas coordinates (uv, depth, receiver bias already taken) inside the cascade tile that spans
// u in [lo, hi]: the 2x2 footprint is kept inside the tile; 1 beyond the cascade's depth.
float shadow_in_tile(vec3 coord, float lo, float hi) {
    if (coord.z >= 1.0) return 1.0;
    vec2 uv = vec2(clamp(coord.x, lo + 0.5 / u_atlas_size.x, hi - 0.5 / u_atlas_size.x),
                   clamp(coord.y, 0.5 / u_atlas_size.y, 1.0 - 0.5 / u_atlas_size.y));
    return shadow_compare(uv, coord.z);
}

#ifdef SHADOW_WORLD_LOOKUP
// One cascade per drawn object (passkit.shadows.ShadowLookup.object_uniforms): world -> its atlas
// coordinates, its tile's u range (lo, hi), its receiver bias, and 1 where the object lies in a cascade.
uniform mat4 u_shadow_world_to_atlas;
uniform vec4 u_shadow_tile;

float shadow_at(vec3 world) {
    if (u_shadow_tile.w < 0.5) return 1.0;
    vec4 coord = u_shadow_world_to_atlas * vec4(world, 1.0);
    return shadow_in_tile(vec3(coord.xy, coord.z - u_shadow_tile.z), u_shadow_tile.x, u_shadow_tile.y);
}
#endif
#endif  // COMPARE_HARDWARE defined
