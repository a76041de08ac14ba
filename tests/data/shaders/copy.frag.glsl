// copy.frag.glsl: the bound texture as it is (tests).
uniform sampler2D u_tex;
VARYING vec2 v_uv;

void main() {
    FRAG_COLOR = TEXTURE2D(u_tex, v_uv);
}
