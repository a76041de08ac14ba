// depth.frag.glsl: the forward depth pre-pass writes depth only (cut-outs discard, material_clip).
#include "material.glsl"

void main() {
    material_clip();
}
