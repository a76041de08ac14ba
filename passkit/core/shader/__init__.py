"""Shaders: the passkit dialect and ``#include`` (:mod:`.dialect`), the per-device check through glslang
(:mod:`.check`), material variants (:mod:`.variants`), the core GLSL (``glsl/``) and numpy twins."""
