"""The few GL entry points moderngl 5.13 does not wrap, called on moderngl's own context.

Function pointers come from ``eglGetProcAddress`` (the context is current on
this thread). :mod:`passkit.core.gpu.stencil` uses them for depth-stencil storage
and state; :func:`set_texture_wrap` for the wrap modes moderngl's ``repeat_x``
cannot express (``GL_MIRRORED_REPEAT``, core in GL ES 2.0 and GL 3.3);
:mod:`passkit.core.graph.loadstore` for ``glInvalidateFramebuffer``.
"""

from __future__ import annotations

import ctypes

import moderngl

GL_TEXTURE_2D = 0x0DE1
GL_TEXTURE_BINDING_2D = 0x8069
GL_TEXTURE_WRAP_S = 0x2802
GL_TEXTURE_WRAP_T = 0x2803
WRAP = {"repeat": 0x2901, "clamp": 0x812F, "mirror": 0x8370}  # GL_REPEAT, GL_CLAMP_TO_EDGE, GL_MIRRORED_REPEAT

_u = ctypes.c_uint
_i = ctypes.c_int
_SIGNATURES = {
    "glEnable": (_u,),
    "glDisable": (_u,),
    "glStencilFuncSeparate": (_u, _u, _i, _u),
    "glStencilOpSeparate": (_u, _u, _u, _u),
    "glStencilMaskSeparate": (_u, _u),
    "glClearStencil": (_i,),
    "glClear": (_u,),
    "glBindFramebuffer": (_u, _u),
    "glFramebufferTexture2D": (_u, _u, _u, _u, _i),
    "glFramebufferRenderbuffer": (_u, _u, _u, _u),
    "glBindTexture": (_u, _u),
    "glTexImage2D": (_u, _i, _i, _i, _i, _i, _u, _u, ctypes.c_void_p),
    "glBindRenderbuffer": (_u, _u),
    "glRenderbufferStorage": (_u, _u, _i, _i),
    "glGetIntegerv": (_u, ctypes.POINTER(_i)),
    "glTexParameteri": (_u, _u, _i),
    "glInvalidateFramebuffer": (_u, _i, ctypes.POINTER(_u)),
}


class _GL:
    """Lazily resolved GL function pointers (valid for whichever context is current)."""

    def __init__(self):
        egl = ctypes.CDLL("libEGL.so.1")
        egl.eglGetProcAddress.restype = ctypes.c_void_p
        egl.eglGetProcAddress.argtypes = [ctypes.c_char_p]
        self._egl = egl

    def __getattr__(self, name: str):
        addr = self._egl.eglGetProcAddress(name.encode())
        if not addr:
            raise RuntimeError(f"GL entry point {name} is not available")
        fn = ctypes.CFUNCTYPE(None, *_SIGNATURES[name])(addr)
        setattr(self, name, fn)
        return fn

    def get_int(self, pname: int) -> int:
        out = _i(0)
        self.glGetIntegerv(pname, ctypes.byref(out))
        return out.value


_gl: _GL | None = None


def gl() -> _GL:
    global _gl
    if _gl is None:
        _gl = _GL()
    return _gl


def set_texture_wrap(texture: moderngl.Texture, wrap_s: str, wrap_t: str) -> None:
    """Set a texture's ``GL_TEXTURE_WRAP_S/T`` to ``repeat``, ``clamp`` (to edge) or ``mirror``."""
    g = gl()
    prev = g.get_int(GL_TEXTURE_BINDING_2D)
    g.glBindTexture(GL_TEXTURE_2D, texture.glo)
    g.glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_S, WRAP[wrap_s])
    g.glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_T, WRAP[wrap_t])
    g.glBindTexture(GL_TEXTURE_2D, prev)
