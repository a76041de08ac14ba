// latlong.glsl: a DomeLight's lat-long map, Storm's convention (numpy twins in passkit/dome.py).
// Dome frame: +Y up, the image centre looks down +Z, a quarter width left of it +X;
// u = fract((atan(d.z, d.x) + pi/2) / 2pi), v = acos(d.y) / pi from the top row. passkit's
// textures are uploaded bottom row first, so the texture coordinate is (u, 1 - v).
#define LATLONG_PI 3.14159265358979

vec2 latlong_texcoord(vec3 d) {
    float u = fract((atan(d.z, d.x) + 0.5 * LATLONG_PI) / (2.0 * LATLONG_PI));
    float v = acos(clamp(d.y, -1.0, 1.0)) / LATLONG_PI;
    return vec2(u, 1.0 - v);
}
