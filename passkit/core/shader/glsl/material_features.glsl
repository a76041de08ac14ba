// material_features.glsl: the MAT_* defines of a material variant (passkit/core/shader/variants.py sets them
// per material and mesh; docs/shaders.md "Material variants"). Every one defaults to off here, so a
// program compiled without a material (the base variant) sees none of them.
#ifndef MAT_TEXTURES
#define MAT_TEXTURES 0            // distinct material textures (sampler slots of u_mat_tex)
#endif
#ifndef MAT_ST_SETS
#define MAT_ST_SETS 0             // UsdTransform2d'd texture-coordinate sets (0: v_uv is the raw st)
#endif
#ifndef MAT_COLORS
#define MAT_COLORS 0              // a_color: per-vertex diffuseColor (rgb) and opacity (a) from primvars
#endif
#ifndef MAT_TANGENTS
#define MAT_TANGENTS 0            // a_tangent: tangent frames for a normal map
#endif
#ifndef MAT_PARAMS
#define MAT_PARAMS 0              // u_mat_params / u_mat_occlusion: constants the per-pixel features read
#endif
#ifndef INSTANCED
#define INSTANCED 0               // per-instance model and normal matrices as vertex attributes
#endif
