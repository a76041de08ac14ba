// material.glsl: the fragment side of the shared geometry path: mesh.vert.glsl's varyings and the
// UsdPreviewSurface inputs of the material being drawn (bound by passkit/core/shader/variants.py), as the Surface
// that surface.glsl lights (Storm's UsdPreviewSurface, or the Blinn-Phong model). numpy twin:
// passkit.core.shader.variants.surface().
//
// The base variant (no MAT_* feature) reads only the four constants below, as every material without
// textures or primvars does. A variant adds, by define (material_features.glsl):
//   MAT_<INPUT>_TEX  sampler slot of u_mat_tex holding the input's texture, with
//   MAT_<INPUT>_SWZ  the channels it reads, MAT_<INPUT>_UV its texture coordinates and
//   MAT_<INPUT>_BORDER the texture's size in texels on each axis whose wrap mode is black, else 0
//   (mat_texel: a transparent black border, as Storm's clamp-to-border);
//   INPUT in DIFFUSE EMISSIVE SPECULAR METALNESS ROUGHNESS OPACITY NORMAL OCCLUSION;
//   MAT_VERTEX_COLOR / MAT_VERTEX_OPACITY  diffuseColor / opacity from v_color;
//   MAT_PER_PIXEL_METALLIC  the metallic workflow evaluated per pixel (base or metallic varies);
//   MAT_MASKED  discard below opacityThreshold; MAT_BLENDED  drawn by the transparent pass (opacity read);
//   MAT_AO  occlusion (u_mat_occlusion or a texture) read;
//   MAT_SIMPLE  Storm's fallback surface: lit by Blinn-Phong under either surface.model (surface.glsl).
#include "common.glsl"
#include "material_features.glsl"

VARYING vec3 v_world_pos;
VARYING vec3 v_normal;
VARYING vec2 v_uv;
#if MAT_ST_SETS > 1
VARYING vec4 v_uv_x;  // texture-coordinate sets 1 (xy) and 2 (zw)
#endif
#if MAT_COLORS
VARYING vec4 v_color;
#endif
#if MAT_TANGENTS
VARYING vec4 v_tangent;
#endif

// Constants (passkit.core.shader.variants.constant_uniforms): the diffuse albedo after the workflow (with
// MAT_PER_PIXEL_METALLIC: u_diffuse is the base colour and u_specular unused), the specular F0, the
// emissive colour; u_surface = (Blinn-Phong exponent, roughness, clearcoat, clearcoatRoughness);
// u_f90 = (F90, ((1 - ior) / (1 + ior))^2: the dielectric F0 of the metallic workflow and the clearcoat's).
uniform vec3 u_diffuse;
uniform vec3 u_specular;
uniform vec3 u_emissive;
uniform vec4 u_surface;
uniform vec4 u_f90;
uniform float u_flip_back;     // 1: a back face's normal turns toward the viewer (doubleSided; passkit.core.scene.sides)
#if MAT_PARAMS
uniform vec4 u_mat_params;     // metallic, roughness, opacity, opacityThreshold
uniform float u_mat_occlusion;
#endif
#if MAT_TEXTURES > 0
uniform sampler2D u_mat_tex[MAT_TEXTURES];
#endif

struct Surface {
    vec3 diffuse;    // diffuse albedo: base (1 - metallic), or base in the specular workflow
    vec3 specular;   // specular colour at normal incidence (F0); the Blinn-Phong model's specular colour
    vec3 f90;        // specular colour at grazing incidence (UsdPreviewSurface's F90)
    vec3 emissive;   // emitted radiance
    float roughness; // UsdPreviewSurface roughness
    float gloss;     // Blinn-Phong exponent, 1 .. 2048 (from roughness)
    vec3 coat;       // clearcoat amount, clearcoat roughness, clearcoat F0
    float opacity;   // 1 = opaque
    float occlusion; // scales every lobe (UsdPreviewSurface), the ambient only (Blinn-Phong)
    vec3 normal;     // world-space unit shading normal (turned to the viewer on double-sided back faces)
};

// A texel through the "black" wrap mode on the axes where `border` holds the texture's size in texels
// (0 elsewhere): GL's clamp-to-border with a transparent black border, as Storm samples it (the
// sampler clamps to the edge; the weight of the in-range taps of the bilinear footprint scales it:
// clamp(min(uv, 1 - uv) * size + 0.5, 0, 1) per axis, so the border fades in over the outer half texel
// and reads 0 from half a texel outside [0, 1] on). numpy twin: passkit.core.shader.variants.sample.
vec4 mat_texel(sampler2D s, vec2 uv, vec2 border) {
    vec2 edge = clamp(min(uv, 1.0 - uv) * border + 0.5, 0.0, 1.0);
    vec2 keep = mix(vec2(1.0), edge, vec2(greaterThan(border, vec2(0.0))));
    return TEXTURE2D(s, uv) * (keep.x * keep.y);
}

// The Blinn-Phong exponent of a UsdPreviewSurface roughness (twin: glossiness_from_roughness).
float gloss_from_roughness(float r) {
    float a2 = max(r, 0.01);
    a2 = a2 * a2;
    return clamp(2.0 / (a2 * a2) - 2.0, 1.0, 2048.0);
}

// The opacity at this fragment (1 without opacity features).
float material_opacity() {
    float opacity = 1.0;
#if MAT_PARAMS
    opacity = u_mat_params.z;
#endif
#ifdef MAT_VERTEX_OPACITY
    opacity = v_color.a;
#endif
#ifdef MAT_OPACITY_TEX
    opacity = mat_texel(u_mat_tex[MAT_OPACITY_TEX], MAT_OPACITY_UV, MAT_OPACITY_BORDER).MAT_OPACITY_SWZ;
#endif
    return opacity;
}

// Masked materials (opacityThreshold > 0): drop the fragment below the threshold. Every geometry pass
// calls it, depth-only ones included, so cut-outs cut their shadows too.
void material_clip() {
#ifdef MAT_MASKED
    if (material_opacity() < u_mat_params.w) discard;
#endif
}

// The shading normal: the geometric one, perturbed by a normal map, flipped toward the viewer on
// back faces of double-sided meshes (u_flip_back); a single-sided mesh's back face keeps its normal,
// as Storm shades it (passkit.core.scene.sides).
vec3 material_normal() {
    vec3 n = normalize(v_normal);
#if MAT_TANGENTS && defined(MAT_NORMAL_TEX)
    // tangent frame (mesh.vert.glsl): t along +u, b = cross(n, t) * w; the map is tangent space in [-1, 1]
    vec3 t = normalize(v_tangent.xyz - n * dot(n, v_tangent.xyz));
    vec3 b = cross(n, t) * v_tangent.w;
    vec3 m = mat_texel(u_mat_tex[MAT_NORMAL_TEX], MAT_NORMAL_UV, MAT_NORMAL_BORDER).MAT_NORMAL_SWZ;
    n = normalize(t * m.x + b * m.y + n * m.z);
#endif
    return (gl_FrontFacing || u_flip_back < 0.5) ? n : -n;
}

Surface material_surface() {
    Surface s;
    vec3 base = u_diffuse;
#ifdef MAT_VERTEX_COLOR
    base = v_color.rgb;
#endif
#ifdef MAT_DIFFUSE_TEX
    base = mat_texel(u_mat_tex[MAT_DIFFUSE_TEX], MAT_DIFFUSE_UV, MAT_DIFFUSE_BORDER).MAT_DIFFUSE_SWZ;
#endif
    s.diffuse = base;
    s.specular = u_specular;
#ifdef MAT_SPECULAR_TEX
    s.specular = mat_texel(u_mat_tex[MAT_SPECULAR_TEX], MAT_SPECULAR_UV, MAT_SPECULAR_BORDER).MAT_SPECULAR_SWZ;
#endif
    s.f90 = u_f90.rgb;
#ifdef MAT_PER_PIXEL_METALLIC
    // Storm's metallic workflow: spec = mix(1, base, m), F0 = mix(R^2 spec, spec, m), F90 = spec
    float metallic = u_mat_params.x;
#ifdef MAT_METALNESS_TEX
    metallic = clamp(mat_texel(u_mat_tex[MAT_METALNESS_TEX], MAT_METALNESS_UV, MAT_METALNESS_BORDER).MAT_METALNESS_SWZ, 0.0, 1.0);
#endif
    vec3 spec = mix(vec3(1.0), base, metallic);
    s.diffuse = base * (1.0 - metallic);
    s.specular = mix(u_f90.w * spec, spec, metallic);
    s.f90 = spec;
#endif
    s.emissive = u_emissive;
#ifdef MAT_EMISSIVE_TEX
    s.emissive = mat_texel(u_mat_tex[MAT_EMISSIVE_TEX], MAT_EMISSIVE_UV, MAT_EMISSIVE_BORDER).MAT_EMISSIVE_SWZ;
#endif
    s.gloss = u_surface.x;
    s.roughness = u_surface.y;
#ifdef MAT_ROUGHNESS_TEX
    s.roughness = mat_texel(u_mat_tex[MAT_ROUGHNESS_TEX], MAT_ROUGHNESS_UV, MAT_ROUGHNESS_BORDER).MAT_ROUGHNESS_SWZ;
    s.gloss = gloss_from_roughness(s.roughness);
#endif
    s.coat = vec3(u_surface.zw, u_f90.w);
    s.opacity = material_opacity();
    s.occlusion = 1.0;
#ifdef MAT_AO
    s.occlusion = u_mat_occlusion;
#ifdef MAT_OCCLUSION_TEX
    s.occlusion = mat_texel(u_mat_tex[MAT_OCCLUSION_TEX], MAT_OCCLUSION_UV, MAT_OCCLUSION_BORDER).MAT_OCCLUSION_SWZ;
#endif
#endif
    s.normal = material_normal();
    return s;
}
