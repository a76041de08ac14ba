// shadow_depth.frag.glsl: casters into the shadow atlas. With a depth texture the depth buffer is the
// map and nothing is written here; with SHADOW_PACKED the depth goes into RGBA8 as well.
// Cut-out (masked) materials discard their holes here too, so the holes let light through.
#include "depth_pack.glsl"
#include "material.glsl"

void main() {
    material_clip();
#if SHADOW_PACKED
    FRAG_COLOR = pack_depth(gl_FragCoord.z);
#endif
}
