// depth_copy.frag.glsl: the G-buffer depth as 24 bits in RGB (pack_unit3) and coverage in A (1 where
// geometry was drawn), for lpp.lights: it depth- and stencil-tests against the depth buffer, so it may not
// also sample it (a feedback loop). numpy twin: passkit_lpp.encoding.copy_depth.
#include "common.glsl"
#include "depth_pack.glsl"

VARYING vec2 v_uv;
uniform sampler2D u_depth;

void main() {
    float d = TEXTURE2D(u_depth, v_uv).r;
    FRAG_COLOR = d < 1.0 ? vec4(pack_unit3(d), 1.0) : vec4(0.0);
}
