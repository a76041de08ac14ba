// mesh.vert.glsl: the one vertex path of every geometry pass (layout in passkit/core/gpu/geometry.py).
// Positions and normals go object -> world (passkit world: right-handed, +Y up, metres).
// Variants (defined per draw by passkit/core/shader/variants.py and the graph, docs/shaders.md):
// SKINNED: linear-blend skinning by up to 4 joints per vertex from u_palette (3 vec4 rows per joint,
//   MAX_JOINTS joints); a_position/a_normal are then in skeleton bind space and u_model is the
//   Skeleton's world transform (docs/skinning.md).
// INSTANCED: the model and normal matrices come per instance from a_inst_m0..3 / a_inst_n0..2
//   (columns) instead of u_model / u_normal_matrix.
// MAT_*: the vertex streams and texture-coordinate transforms a material variant reads (material.glsl).
#include "material_features.glsl"

ATTRIBUTE vec3 a_position;
ATTRIBUTE vec3 a_normal;
ATTRIBUTE vec2 a_uv;
#ifdef SKINNED
ATTRIBUTE vec4 a_joints;   // joint indices as floats (GLSL ES 1.00 has no integer attributes)
ATTRIBUTE vec4 a_weights;
uniform vec4 u_palette[3 * MAX_JOINTS];
#endif
#if INSTANCED
ATTRIBUTE vec4 a_inst_m0;
ATTRIBUTE vec4 a_inst_m1;
ATTRIBUTE vec4 a_inst_m2;
ATTRIBUTE vec4 a_inst_m3;
ATTRIBUTE vec3 a_inst_n0;
ATTRIBUTE vec3 a_inst_n1;
ATTRIBUTE vec3 a_inst_n2;
#endif
#if MAT_COLORS
ATTRIBUTE vec4 a_color;
VARYING vec4 v_color;
#endif
#if MAT_TANGENTS
ATTRIBUTE vec4 a_tangent;  // xyz: object-space tangent, w: bitangent sign
VARYING vec4 v_tangent;
#endif
#if MAT_ST_SETS > 0
uniform vec3 u_mat_st[2 * MAT_ST_SETS];  // rows of each set's 2x3 UsdTransform2d affine
#endif
#if MAT_ST_SETS > 1
VARYING vec4 v_uv_x;
#endif

uniform mat4 u_model;
uniform mat3 u_normal_matrix;
uniform mat4 u_view_proj;

VARYING vec3 v_world_pos;
VARYING vec3 v_normal;
VARYING vec2 v_uv;

// Passes that re-render the geometry (the light pre-pass material pass) depth-test against
// the depth another program wrote: both use this vertex shader, and invariance makes the
// depths match bit for bit.
invariant gl_Position;

void main() {
#if INSTANCED
    mat4 model = mat4(a_inst_m0, a_inst_m1, a_inst_m2, a_inst_m3);
    mat3 normal_matrix = mat3(a_inst_n0, a_inst_n1, a_inst_n2);
#else
    mat4 model = u_model;
    mat3 normal_matrix = u_normal_matrix;
#endif
    vec3 tangent = vec3(0.0);
#if MAT_TANGENTS
    tangent = a_tangent.xyz;
#endif
#ifdef SKINNED
    int j0 = int(a_joints.x + 0.5) * 3;
    int j1 = int(a_joints.y + 0.5) * 3;
    int j2 = int(a_joints.z + 0.5) * 3;
    int j3 = int(a_joints.w + 0.5) * 3;
    vec4 r0 = a_weights.x * u_palette[j0] + a_weights.y * u_palette[j1] + a_weights.z * u_palette[j2] + a_weights.w * u_palette[j3];
    vec4 r1 = a_weights.x * u_palette[j0 + 1] + a_weights.y * u_palette[j1 + 1] + a_weights.z * u_palette[j2 + 1] + a_weights.w * u_palette[j3 + 1];
    vec4 r2 = a_weights.x * u_palette[j0 + 2] + a_weights.y * u_palette[j1 + 2] + a_weights.z * u_palette[j2 + 2] + a_weights.w * u_palette[j3 + 2];
    vec4 p = vec4(a_position, 1.0);
    vec4 world = model * vec4(dot(r0, p), dot(r1, p), dot(r2, p), 1.0);
    v_normal = normal_matrix * vec3(dot(r0.xyz, a_normal), dot(r1.xyz, a_normal), dot(r2.xyz, a_normal));
    tangent = vec3(dot(r0.xyz, tangent), dot(r1.xyz, tangent), dot(r2.xyz, tangent));
#else
    vec4 world = model * vec4(a_position, 1.0);
    v_normal = normal_matrix * a_normal;
#endif
#if MAT_TANGENTS
    v_tangent = vec4(mat3(model) * tangent, a_tangent.w);
#endif
#if MAT_COLORS
    v_color = a_color;
#endif
    v_world_pos = world.xyz;
#if MAT_ST_SETS > 0
    vec3 st = vec3(a_uv, 1.0);
    v_uv = vec2(dot(u_mat_st[0], st), dot(u_mat_st[1], st));
#else
    v_uv = a_uv;
#endif
#if MAT_ST_SETS > 1
    v_uv_x.xy = vec2(dot(u_mat_st[2], st), dot(u_mat_st[3], st));
    v_uv_x.zw = v_uv_x.xy;
#endif
#if MAT_ST_SETS > 2
    v_uv_x.zw = vec2(dot(u_mat_st[4], st), dot(u_mat_st[5], st));
#endif
    gl_Position = u_view_proj * world;
}
