// common.glsl: tiny helpers every pass may include (passkit shader dialect).
// Include it with an include directive; it is spliced once per translation unit.

// Relative luminance of a linear Rec.709 colour.
float luminance(vec3 c) {
    return dot(c, vec3(0.2126, 0.7152, 0.0722));
}

// Clamp to [0, 1].
float saturate(float x) { return clamp(x, 0.0, 1.0); }
vec3 saturate(vec3 x) { return clamp(x, 0.0, 1.0); }
