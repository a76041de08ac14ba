// grade.frag.glsl (post.grade = internal): the grade of each internal texel, once, into post_graded
// (linear in rgba16f; sqrt-encoded in rgba8), which post.present then upsamples. The separate
// chain's bloom add, tone curve and photo filter in one draw.
#include "grade.glsl"

VARYING vec2 v_uv;

void main() {
    FRAG_COLOR = vec4(ldr_store(grade_texel(v_uv, bloom_term(v_uv))), 1.0);
}
