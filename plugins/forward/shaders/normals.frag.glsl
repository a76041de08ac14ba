// normals.frag.glsl: the normals AOV, world-space unit shading normals (normal maps applied, xyz) and 1 in
// alpha where there is geometry.
#include "material.glsl"
uniform float u_encode;  // 1: store n * 0.5 + 0.5 (8-bit targets); 0: store n as is

void main() {
    material_clip();
    vec3 n = material_surface().normal;
    FRAG_COLOR = vec4(mix(n, n * 0.5 + 0.5, u_encode), 1.0);
}
