// surface.glsl: what one light and the ambient give a Surface (material.glsl), in the model the
// surface.model setting picks (passkit.surface_model; docs/attributes.md "UsdPreviewSurface"):
//   SURFACE_BLINN_PHONG 0 (default): UsdPreviewSurface as Storm evaluates it (preview_surface.glsl);
//   SURFACE_BLINN_PHONG 1: Lambert + unnormalised Blinn-Phong, a light of colour c on a white surface shows c
//     ("Light Pre Pass Renderer on iPhone"; the ambient lights the diffuse only, occlusion scales it).
// MAT_SIMPLE (a material variant: Storm's fallback surface for geometry without a material) takes the
// Blinn-Phong path under either model, as Storm lights it with its simple lighting.
// numpy twin: passkit.surface_model.light / ambient.
#include "lighting.glsl"
#include "sh.glsl"
#include "preview_surface.glsl"
#ifndef SURFACE_BLINN_PHONG
#define SURFACE_BLINN_PHONG 0
#endif
#if SURFACE_BLINN_PHONG || defined(MAT_SIMPLE)
#define SURFACE_SIMPLE_LIGHTING 1
#else
#define SURFACE_SIMPLE_LIGHTING 0
#endif

// (diffuse, specular) radiance a light of unit colour along l adds, seen along v (both unit, world space).
void surface_light(Surface s, vec3 l, vec3 v, out vec3 diffuse, out vec3 specular) {
#if SURFACE_SIMPLE_LIGHTING
    vec2 ds = blinn_phong(s.normal, l, v, s.gloss);
    diffuse = s.diffuse * ds.x;
    specular = s.specular * ds.y;
#else
    ps_light(s.diffuse, s.specular, s.f90, s.roughness, s.coat, s.occlusion, s.normal, l, v, diffuse, specular);
#endif
}

// (diffuse, specular) radiance of the ambient (sh_irradiance: SH or the DomeLight constant) seen along v.
void surface_ambient(Surface s, vec3 v, out vec3 diffuse, out vec3 specular) {
#if SURFACE_SIMPLE_LIGHTING
    diffuse = s.diffuse * s.occlusion * sh_irradiance(s.normal);
    specular = vec3(0.0);
#else
    vec3 r = reflect(-v, s.normal);
    ps_ambient(s.diffuse, s.specular, s.roughness, s.coat, s.occlusion, s.normal, v, sh_irradiance(s.normal), sh_irradiance(r), diffuse, specular);
#endif
}
