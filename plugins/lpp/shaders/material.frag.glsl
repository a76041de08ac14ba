// material.frag.glsl: albedo * diffuse + specular * A * chroma(diffuse) + emissive + albedo * ambient.
// chroma(diffuse) = diffuse / max(lum, eps) + u_spec_chroma * max(eps - lum, 0) / eps, lum = luminance(diffuse),
// eps = 1e-4: the single-channel specular takes the colour of the diffuse light at the pixel (exact for one light), or, where the
// light buffer holds no diffuse (specular-only lights), u_spec_chroma: the unit-luminance colour of
// the specular-only lights (numpy twin: encoding.resolve). ambient = sh_irradiance(world normal).
#include "common.glsl"
#include "sh.glsl"
#include "material.glsl"

uniform sampler2D u_light_buffer;
uniform vec2 u_inv_size;
uniform float u_light_decode;  // 1, or LIGHT_RANGE for an rgba8 light buffer
uniform vec3 u_spec_chroma;
uniform float u_output_scale;

void main() {
    material_clip();
    Surface s = material_surface();
    vec4 light = TEXTURE2D(u_light_buffer, gl_FragCoord.xy * u_inv_size) * u_light_decode;
    float lum = luminance(light.rgb);
    vec3 chroma = light.rgb / max(lum, 1e-4) + u_spec_chroma * (max(1e-4 - lum, 0.0) * 1e4);  // no mediump overflow
    vec3 color = s.diffuse * light.rgb + s.specular * light.a * chroma + s.emissive + s.diffuse * s.occlusion * sh_irradiance(s.normal);
    FRAG_COLOR = vec4(color * u_output_scale, 1.0);
}
