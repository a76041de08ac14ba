// position.glsl: view-space position from depth, and the eye (numpy twins in passkit/depth.py).
//
// Method ("Position From Depth 3", MJP), for a GL projection P (column-vector convention) that is
// a glFrustum (perspective) or a glOrtho (orthographic) matrix. With D the positive view depth and
// w(D) = P[3][3] - P[3][2] D its clip w (D for perspective, 1 for orthographic):
//   z_ndc = 2 * d - 1,  D = (P[2][3] - z_ndc P[3][3]) / (P[2][2] - z_ndc P[3][2])   (d: depth-buffer value)
//   p     = ((x_ndc + P[0][2] - P[0][3]) / P[0][0] * w(D), (y_ndc + ...) / P[1][1] * w(D), -D)
//   eye   = (0, 0, P[3][3], -P[3][2]) in homogeneous view coordinates (origin, or +Z at infinity)
// u_proj_depth = (P[2][2], P[2][3], P[3][2], P[3][3]);
// u_proj_ray   = (1 / P[0][0], 1 / P[1][1], P[0][2] - P[0][3], P[1][2] - P[1][3]).

// Positive view depth (metres in front of the camera) from a depth-buffer value.
float linear_depth(float d, vec4 proj_depth) {
    float z_ndc = 2.0 * d - 1.0;
    return (proj_depth.y - z_ndc * proj_depth.w) / (proj_depth.x - z_ndc * proj_depth.z);
}

// View-space position at ndc with positive view depth `depth`.
vec3 view_position(vec2 ndc, float depth, vec4 proj_ray, vec4 proj_depth) {
    float w = proj_depth.w - proj_depth.z * depth;
    return vec3((ndc + proj_ray.zw) * proj_ray.xy * w, -depth);
}

// The eye in homogeneous view coordinates, for toward_eye() of lighting.glsl.
vec4 view_eye(vec4 proj_depth) {
    return vec4(0.0, 0.0, proj_depth.w, -proj_depth.z);
}
