"""The GL stencil binding: the few entry points moderngl 5.13 does not wrap.

moderngl has no stencil API, so passkit calls the GL functions itself, on
moderngl's own context (:mod:`passkit.core.gpu.glext`). moderngl never touches
stencil state, so what is set here stays set until changed here.

What it covers:

* depth-stencil storage: :func:`make_depth_stencil` re-specifies a moderngl
  depth texture or renderbuffer as ``GL_DEPTH24_STENCIL8``, and
  :func:`attach_depth_stencil` attaches it to a framebuffer's
  ``GL_DEPTH_STENCIL_ATTACHMENT`` (moderngl only knows the depth point);
* state: :class:`Stencil` ``enable``/``disable``, ``func`` (compare,
  reference, mask), ``op`` (stencil-fail, depth-fail, pass), ``write_mask``,
  each per face (``front``, ``back``, ``both``: two-sided stencil) and
  ``clear``.

Only :mod:`passkit.core.gpu.device` creates depth-stencil objects; passes
drive state through ``ctx.stencil``.
"""

from __future__ import annotations

from contextlib import contextmanager

import moderngl

from passkit.core.gpu.glext import GL_TEXTURE_2D, GL_TEXTURE_BINDING_2D, gl

GL_RENDERBUFFER = 0x8D41
GL_FRAMEBUFFER = 0x8D40
GL_FRAMEBUFFER_BINDING = 0x8CA6
GL_DEPTH_STENCIL_ATTACHMENT = 0x821A
GL_DEPTH24_STENCIL8 = 0x88F0
GL_DEPTH_STENCIL = 0x84F9
GL_UNSIGNED_INT_24_8 = 0x84FA
GL_STENCIL_TEST = 0x0B90
GL_STENCIL_BUFFER_BIT = 0x0400
GL_RENDERBUFFER_BINDING = 0x8CA7

FACES = {"front": 0x0404, "back": 0x0405, "both": 0x0408}
FUNCS = {"never": 0x0200, "<": 0x0201, "==": 0x0202, "<=": 0x0203, ">": 0x0204, "!=": 0x0205, ">=": 0x0206, "always": 0x0207}
OPS = {
    "keep": 0x1E00,
    "zero": 0,
    "replace": 0x1E01,
    "incr": 0x1E02,
    "decr": 0x1E03,
    "invert": 0x150A,
    "incr_wrap": 0x8507,
    "decr_wrap": 0x8508,
}

def make_depth_stencil(obj, size: tuple[int, int]) -> None:
    """Re-specify a moderngl depth texture/renderbuffer's storage as GL_DEPTH24_STENCIL8."""
    g = gl()
    w, h = size
    if isinstance(obj, moderngl.Texture):
        prev = g.get_int(GL_TEXTURE_BINDING_2D)
        g.glBindTexture(GL_TEXTURE_2D, obj.glo)
        g.glTexImage2D(GL_TEXTURE_2D, 0, GL_DEPTH24_STENCIL8, w, h, 0, GL_DEPTH_STENCIL, GL_UNSIGNED_INT_24_8, None)
        g.glBindTexture(GL_TEXTURE_2D, prev)
    else:
        prev = g.get_int(GL_RENDERBUFFER_BINDING)
        g.glBindRenderbuffer(GL_RENDERBUFFER, obj.glo)
        g.glRenderbufferStorage(GL_RENDERBUFFER, GL_DEPTH24_STENCIL8, w, h)
        g.glBindRenderbuffer(GL_RENDERBUFFER, prev)


def attach_depth_stencil(fbo: moderngl.Framebuffer, obj) -> None:
    """Attach a depth-stencil object to ``fbo``'s GL_DEPTH_STENCIL_ATTACHMENT."""
    g = gl()
    prev = g.get_int(GL_FRAMEBUFFER_BINDING)
    g.glBindFramebuffer(GL_FRAMEBUFFER, fbo.glo)
    if isinstance(obj, moderngl.Texture):
        g.glFramebufferTexture2D(GL_FRAMEBUFFER, GL_DEPTH_STENCIL_ATTACHMENT, GL_TEXTURE_2D, obj.glo, 0)
    else:
        g.glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_DEPTH_STENCIL_ATTACHMENT, GL_RENDERBUFFER, obj.glo)
    g.glBindFramebuffer(GL_FRAMEBUFFER, prev)


def _lookup(table: dict[str, int], key: str, what: str) -> int:
    try:
        return table[key]
    except KeyError:
        raise ValueError(f"unknown stencil {what} {key!r} (one of {', '.join(table)})") from None


class Stencil:
    """Stencil state on the current context. Faces: ``front``, ``back``, ``both``."""

    def __init__(self, ctx: moderngl.Context):
        self.ctx = ctx

    def enable(self) -> None:
        gl().glEnable(GL_STENCIL_TEST)

    def disable(self) -> None:
        gl().glDisable(GL_STENCIL_TEST)

    def func(self, compare: str, ref: int, mask: int = 0xFF, face: str = "both") -> None:
        """Pass a fragment when ``(ref & mask) <compare> (stencil & mask)``."""
        gl().glStencilFuncSeparate(_lookup(FACES, face, "face"), _lookup(FUNCS, compare, "function"), ref, mask)

    def op(self, stencil_fail: str, depth_fail: str, depth_pass: str, face: str = "both") -> None:
        gl().glStencilOpSeparate(
            _lookup(FACES, face, "face"), _lookup(OPS, stencil_fail, "op"), _lookup(OPS, depth_fail, "op"), _lookup(OPS, depth_pass, "op")
        )

    def write_mask(self, mask: int, face: str = "both") -> None:
        gl().glStencilMaskSeparate(_lookup(FACES, face, "face"), mask)

    def clear(self, fbo: moderngl.Framebuffer, value: int = 0) -> None:
        """Clear ``fbo``'s stencil to ``value`` (with the write mask fully open)."""
        g = gl()
        fbo.use()
        self.write_mask(0xFF)
        g.glClearStencil(value)
        g.glClear(GL_STENCIL_BUFFER_BIT)

    def reset(self) -> None:
        """Back to GL defaults: test off, always pass, keep, full write mask."""
        self.disable()
        self.func("always", 0)
        self.op("keep", "keep", "keep")
        self.write_mask(0xFF)

    @contextmanager
    def test(self):
        """Enable the stencil test for a block; reset to defaults afterwards."""
        self.enable()
        try:
            yield self
        finally:
            self.reset()
