// fullscreen.vert.glsl: one triangle covering the viewport; v_uv in [0, 1] over the screen.
ATTRIBUTE vec2 a_position;
VARYING vec2 v_uv;

void main() {
    v_uv = a_position * 0.5 + 0.5;
    gl_Position = vec4(a_position, 0.0, 1.0);
}
