// stamp.frag.glsl: magenta (STAMP_RGB) where u < 0.25 (STAMP_U), the rest left as it was.
VARYING vec2 v_uv;

void main() {
    if (v_uv.x >= 0.25) {
        discard;
    }
    FRAG_COLOR = vec4(1.0, 0.0, 1.0, 1.0);
}
