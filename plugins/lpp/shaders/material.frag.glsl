// material.frag.glsl: albedo * diffuse + specular * A * chroma(diffuse) + emissive + albedo * ambient.
// chroma(diffuse) = diffuse / max(lum, eps) + u_spec_chroma * max(eps - lum, 0) / eps, lum = luminance(diffuse),
// eps = 1e-4: the single-channel specular takes the colour of the diffuse light at the pixel (exact for one light), or, where the
// light buffer holds no diffuse (specular-only lights), u_spec_chroma: the unit-luminance colour of
// the specular-only lights (numpy twin: encoding.resolve). ambient = sh_irradiance(world normal).
// UsdPreviewSurface (surface.model preview): occlusion * (albedo / pi * (1 - F0) * diffuse + (F0 + clearcoat F0c) * A * chroma)
// + emissive + the ambient lobes of surface.glsl, the same as forward's; the fresnel of each light is that of a
// light at the eye (F = F0), so the approximation is exact for camera lights (docs/lpp.md).
#include "common.glsl"
#include "material.glsl"
#include "surface.glsl"

uniform sampler2D u_light_buffer;
uniform vec2 u_inv_size;
uniform float u_light_decode;  // 1, or LIGHT_RANGE for an rgba8 light buffer
uniform vec3 u_spec_chroma;
uniform float u_output_scale;
uniform vec4 u_eye;  // the camera's eye, homogeneous world coordinates (Camera.eye)

void main() {
    material_clip();
    Surface s = material_surface();
    vec4 light = TEXTURE2D(u_light_buffer, gl_FragCoord.xy * u_inv_size) * u_light_decode;
    float lum = luminance(light.rgb);
    vec3 chroma = light.rgb / max(lum, 1e-4) + u_spec_chroma * (max(1e-4 - lum, 0.0) * 1e4);  // no mediump overflow
#if SURFACE_SIMPLE_LIGHTING  // Blinn-Phong, or Storm's fallback surface (its specular from the light buffer's lobe)
    vec3 color = s.diffuse * light.rgb + s.specular * light.a * chroma + s.emissive + s.diffuse * s.occlusion * sh_irradiance(s.normal);
#else
    vec3 amb_diffuse, amb_specular;
    surface_ambient(s, toward_eye(u_eye, v_world_pos), amb_diffuse, amb_specular);
    vec3 f0 = s.specular + s.coat.x * s.coat.z;
    vec3 color = s.occlusion * (s.diffuse / PS_PI * (vec3(1.0) - s.specular) * light.rgb + f0 * light.a * chroma)
        + s.emissive + amb_diffuse + amb_specular;
#endif
    FRAG_COLOR = vec4(color * u_output_scale, 1.0);
}
