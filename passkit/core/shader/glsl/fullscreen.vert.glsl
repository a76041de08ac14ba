// fullscreen.vert.glsl: one triangle covering the viewport; v_uv in [0, 1] over the screen.
// FULLSCREEN_FAR 1: the triangle lies on the far plane (window depth 1), so a pass testing the scene's
// depth buffer with `>` runs only where something was drawn (the cleared value 1 fails the test).
#ifndef FULLSCREEN_FAR
#define FULLSCREEN_FAR 0
#endif
ATTRIBUTE vec2 a_position;
VARYING vec2 v_uv;

void main() {
    v_uv = a_position * 0.5 + 0.5;
    gl_Position = vec4(a_position, float(FULLSCREEN_FAR), 1.0);
}
