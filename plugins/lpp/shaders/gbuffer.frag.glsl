// gbuffer.frag.glsl: view-space normal, the lobe parameter (gloss or roughness, surface.model) and, in the
// packed layout, linear depth per pixel.
#include "gbuffer.glsl"

#include "material.glsl"

uniform mat4 u_view;

void main() {
    material_clip();
    Surface s = material_surface();
    vec3 n_view = normalize(mat3(u_view) * s.normal);
    float depth = -(u_view * vec4(v_world_pos, 1.0)).z;
#if SURFACE_BLINN_PHONG
    FRAG_COLOR = gbuffer_encode(n_view, s.gloss, depth);
#else
    FRAG_COLOR = gbuffer_encode(n_view, s.roughness, depth);
#endif
}
