// scene_depth.glsl: the scene's positive linear view depth at a screen uv (0 where nothing was drawn).
// The scene depth is the depth texture `depth` (u_scene_depth), or, on profiles without depth
// textures (SCENE_DEPTH_PACKED), linear view depth in the R channel of the packed G-buffer.
#include "position.glsl"

uniform sampler2D u_scene_depth;
uniform vec4 u_proj_depth;  // position.glsl

float scene_view_depth(vec2 uv) {
#if SCENE_DEPTH_PACKED
    return TEXTURE2D(u_scene_depth, uv).r;
#else
    float d = TEXTURE2D(u_scene_depth, uv).r;
    return d < 1.0 ? linear_depth(d, u_proj_depth) : 0.0;
#endif
}
