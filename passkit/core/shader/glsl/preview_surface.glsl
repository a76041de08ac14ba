// preview_surface.glsl: UsdPreviewSurface's BRDF as Storm evaluates it (OpenUSD 24.08's usdShaders
// previewSurface.glslfx: Preview.Lighting and Preview.LightIntegration), per light and for the ambient.
// numpy twin: passkit/preview.py. Conventions (docs/attributes.md "UsdPreviewSurface"):
//   * a light's colour is its radiance scale as Storm's HdStLight gives it (colour * intensity * 2^exposure ...);
//     the diffuse lobe is albedo / pi, so a white Lambertian surface facing a light of colour c shows c / pi;
//   * fresnel: Schlick's (1 - E.H)^5 between F0 and F90; distribution: GGX of alpha = roughness^2 with
//     Storm's epsilon (D = (alpha^2 + 0.001) / (pi (N.H^2 (alpha^2 - 1) + 1)^2)); visibility: Schlick-GGX
//     with k = alpha / 2 per direction over (4 N.L N.E + 0.001); roughness floored at 0.001;
//   * the diffuse is weighted by 1 - F (glancing light leaves less diffuse), occlusion scales every lobe;
//   * clearcoat: a second specular lobe of F0 = ((1 - ior) / (1 + ior))^2, F90 = 1 and its own roughness.
//   * the ambient (sh_irradiance, a DomeLight's irradiance as Storm's irradiance map holds it: what a white
//     Lambertian surface shows) lights diffuse as Storm's dome does: albedo (1 - F0) E(n); its specular is
//     Storm's split sum with the SH irradiance at the reflection vector standing in for the prefiltered map
//     and Karis's analytic fit standing in for the BRDF table (exact for a constant dome up to that fit).
#include "common.glsl"

const float PS_PI = 3.14159265;
const float PS_EPSILON = 0.001;

// (1 - E.H)^5, E.H clamped to [0, 1].
float ps_fresnel(float e_dot_h) {
    return pow(max(1.0 - e_dot_h, 0.0), 5.0);
}

// GGX normal distribution of alpha = roughness^2 (Storm's NormalDistribution).
float ps_distribution(float roughness, float n_dot_h) {
    float a = roughness * roughness;
    float a2 = a * a;
    float d = n_dot_h * n_dot_h * (a2 - 1.0) + 1.0;
    return (a2 + PS_EPSILON) / (PS_PI * d * d);
}

// Schlick-GGX shadowing-masking, k = alpha / 2 (Storm's Geometric).
float ps_geometric(float roughness, float n_dot_l, float n_dot_e) {
    float k = roughness * roughness * 0.5;
    return n_dot_e / (n_dot_e * (1.0 - k) + k) * (n_dot_l / (n_dot_l * (1.0 - k) + k));
}

// One specular lobe F D G / (4 N.L N.E + eps), F = mix(f0, f90, fresnel).
vec3 ps_specular_lobe(vec3 f0, vec3 f90, float roughness, float fresnel, float n_dot_l, float n_dot_e, float n_dot_h) {
    float r = max(roughness, PS_EPSILON);
    float dg = ps_distribution(r, n_dot_h) * ps_geometric(r, n_dot_l, n_dot_e);
    return mix(f0, f90, fresnel) * (dg / (4.0 * n_dot_l * n_dot_e + PS_EPSILON));
}

// What a light of unit colour along l (unit, toward the light) adds seen along e (unit, toward the eye), normal n:
// out_diffuse and out_specular, N.L and occlusion included. albedo: the diffuse colour after the metallic
// workflow (base (1 - metallic)); coat = (clearcoat amount, clearcoat roughness, clearcoat F0).
void ps_light(vec3 albedo, vec3 f0, vec3 f90, float roughness, vec3 coat, float occlusion, vec3 n, vec3 l, vec3 e,
              out vec3 out_diffuse, out vec3 out_specular) {
    vec3 hv = e + l;
    vec3 h = hv / max(length(hv), 1e-6);
    float n_dot_l = max(dot(n, l), 0.0);
    float n_dot_e = max(dot(n, e), 0.0);
    float n_dot_h = max(dot(n, h), 0.0);
    float fresnel = ps_fresnel(max(dot(e, h), 0.0));
    vec3 specular = ps_specular_lobe(f0, f90, roughness, fresnel, n_dot_l, n_dot_e, n_dot_h);
    if (coat.x > 0.0) {
        specular += coat.x * ps_specular_lobe(vec3(coat.z), vec3(1.0), coat.y, fresnel, n_dot_l, n_dot_e, n_dot_h);
    }
    out_diffuse = occlusion * n_dot_l * albedo / PS_PI * (vec3(1.0) - mix(f0, f90, fresnel));
    out_specular = occlusion * n_dot_l * specular;
}

// Karis's analytic fit of the split-sum BRDF table ("Physically Based Shading on Mobile"): (scale of F0, bias).
vec2 ps_env_brdf(float roughness, float n_dot_e) {
    vec4 r = roughness * vec4(-1.0, -0.0275, -0.572, 0.022) + vec4(1.0, 0.0425, 1.04, -0.04);
    float a004 = min(r.x * r.x, exp2(-9.28 * n_dot_e)) * r.x + r.y;
    return vec2(-1.04, 1.04) * a004 + r.zw;
}

// The ambient lobes under an environment of irradiance `e_n` along n and `e_r` along the reflection vector
// (both what a white Lambertian surface shows), as Storm's dome light: diffuse albedo (1 - F0) E(n), specular
// E(r) (F0 A + B) (+ the clearcoat's E(r) (amount F0c A + B)), occlusion included.
void ps_ambient(vec3 albedo, vec3 f0, float roughness, vec3 coat, float occlusion, vec3 n, vec3 e, vec3 e_n, vec3 e_r,
                out vec3 out_diffuse, out vec3 out_specular) {
    float n_dot_e = max(dot(n, e), 0.0);
    vec2 ab = ps_env_brdf(max(roughness, PS_EPSILON), n_dot_e);
    vec3 specular = e_r * (f0 * ab.x + ab.y);
    if (coat.x > 0.0) {  // as Storm: the base lobe's table entry, the bias not scaled by the amount
        specular += e_r * (coat.x * coat.z * ab.x + ab.y);
    }
    out_diffuse = occlusion * albedo * (vec3(1.0) - f0) * e_n;
    out_specular = occlusion * specular;
}
