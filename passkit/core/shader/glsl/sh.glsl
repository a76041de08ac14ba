// sh.glsl: ambient from spherical harmonics, bands 0 to 2 (numpy twin: passkit/sh.py eval_packed).
// u_sh holds the environment's radiance coefficients convolved with the clamped cosine over pi
// (A_l / pi = 1, 2/3, 1/4), packed as 7 vec4 (passkit.sh.pack_irradiance):
//   u_sh[0..2] = A_r, A_g, A_b dotted with (x, y, z, 1); u_sh[3..5] = B_r, B_g, B_b dotted with
//   (xy, yz, zz, zx); u_sh[6].rgb times (xx - yy). Without SH the constant ambient is in A.w.
// sh_irradiance(n) is what a white Lambertian surface with world normal n shows (no 1/pi), >= 0.
uniform vec4 u_sh[7];

vec3 sh_irradiance(vec3 n) {
    vec4 n1 = vec4(n, 1.0);
    vec4 b = n.xyzz * n.yzzx;
    vec3 r = vec3(dot(u_sh[0], n1) + dot(u_sh[3], b),
                  dot(u_sh[1], n1) + dot(u_sh[4], b),
                  dot(u_sh[2], n1) + dot(u_sh[5], b));
    r += u_sh[6].rgb * (n.x * n.x - n.y * n.y);
    return max(r, vec3(0.0));
}
