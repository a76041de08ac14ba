// depth_pack.glsl: a [0, 1) depth in an RGBA8 colour target, for profiles without depth textures.
// pack: e = fract(d * (1, 255, 255^2, 255^3)); e -= e.yzww * (1/255, 1/255, 1/255, 0)
// unpack: d = dot(e, (1, 1/255, 1/255^2, 1/255^3))   (numpy twins: passkit.packing)
vec4 pack_depth(float d) {
    vec4 e = fract(d * vec4(1.0, 255.0, 65025.0, 16581375.0));
    return e - e.yzww * vec4(1.0 / 255.0, 1.0 / 255.0, 1.0 / 255.0, 0.0);
}

float unpack_depth(vec4 e) {
    return dot(e, vec4(1.0, 1.0 / 255.0, 1.0 / 65025.0, 1.0 / 16581375.0));
}

// The same in three channels (24 bits), for a [0, 1) value stored beside the shadow mask.
vec3 pack_unit3(float x) {
    vec3 e = fract(x * vec3(1.0, 255.0, 65025.0));
    return e - e.yzz * vec3(1.0 / 255.0, 1.0 / 255.0, 0.0);
}

float unpack_unit3(vec3 e) {
    return dot(e, vec3(1.0, 1.0 / 255.0, 1.0 / 65025.0));
}
