// scene.glsl: the scene target (linear radiance, passkit.hdr.SCENE) as a reading pass sees it.
// Bind it with ctx.bind(program, "u_scene", SCENE, unit): the context writes u_scene_decode from the
// target's declared encoding (passkit.resources.Encoding: 1 on float targets, LDR_RANGE = 4 on rgba8
// ones), so scene_decode() returns radiance on every profile.
uniform sampler2D u_scene;
uniform float u_scene_decode;

vec3 scene_decode(vec2 uv) {
    return TEXTURE2D(u_scene, uv).rgb * u_scene_decode;
}
