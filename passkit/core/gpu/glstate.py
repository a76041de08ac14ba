"""Applies the passes' declared :class:`passkit.drawstate.DrawState` to GL, issuing only what changed.

The executor calls :meth:`GLState.begin_pass` before each pass and after the
last (back to :data:`passkit.drawstate.DEFAULT_STATE`); ``ctx.state`` calls
:meth:`declare`; ``SceneGeometry`` overrides culling per mesh through
:meth:`cull_for_mesh` and gives the declared culling back with :meth:`restore_cull`.
"""

from __future__ import annotations

from dataclasses import replace

import moderngl

from passkit.core.gpu.stencil import Stencil
from passkit.drawstate import DEFAULT_STATE, DrawState

_FACTORS = {
    "zero": moderngl.ZERO, "one": moderngl.ONE,
    "src_color": moderngl.SRC_COLOR, "one_minus_src_color": moderngl.ONE_MINUS_SRC_COLOR,
    "dst_color": moderngl.DST_COLOR, "one_minus_dst_color": moderngl.ONE_MINUS_DST_COLOR,
    "src_alpha": moderngl.SRC_ALPHA, "one_minus_src_alpha": moderngl.ONE_MINUS_SRC_ALPHA,
    "dst_alpha": moderngl.DST_ALPHA, "one_minus_dst_alpha": moderngl.ONE_MINUS_DST_ALPHA,
}
_COMPARES = {"never": "0", "always": "1"}  # moderngl's spelling; the others are the same


class GLState:
    """The draw state set on one context, as last applied."""

    def __init__(self, gl: moderngl.Context, stencil: Stencil):
        self.gl, self.stencil = gl, stencil
        self.declared = DEFAULT_STATE
        self._cull: str | None = None
        self._depth: str | None = None
        self._blend: tuple[str, str] | None = None
        self._stencil = False
        self._stencil_used = False
        self._offset = (0.0, 0.0)
        self._masked: moderngl.Framebuffer | None = None  # the framebuffer whose colour writes are off
        self._made: dict[tuple, DrawState] = {}
        self.sync()

    def sync(self) -> None:
        """Set the default state unconditionally (another device on the shared context may have changed it)."""
        gl = self.gl
        gl.disable(moderngl.DEPTH_TEST | moderngl.BLEND | moderngl.CULL_FACE)
        gl.depth_func = "<"
        gl.cull_face = "back"
        gl.polygon_offset = (0.0, 0.0)
        self.stencil.reset()
        if self._masked is not None:
            self._unmask()
        self.declared, self._cull, self._depth, self._blend = DEFAULT_STATE, None, None, None
        self._stencil, self._stencil_used, self._offset = False, False, (0.0, 0.0)

    def begin_pass(self) -> None:
        """Back to the default state (and the stencil to GL defaults if the last pass tested it)."""
        self.declare(DEFAULT_STATE)
        if self._stencil_used:
            self.stencil.reset()
            self._stencil_used = False

    def declare(self, state: DrawState) -> None:
        if state is self.declared:
            return
        gl = self.gl
        self.declared = state
        if state.depth_test != self._depth:
            if state.depth_test is None:
                gl.disable(moderngl.DEPTH_TEST)
                gl.depth_func = "<"  # the default, for whatever enables the test next
            else:
                if self._depth is None:
                    gl.enable(moderngl.DEPTH_TEST)
                gl.depth_func = _COMPARES.get(state.depth_test, state.depth_test)
            self._depth = state.depth_test
        if state.blend != self._blend:
            if state.blend is None:
                gl.disable(moderngl.BLEND)
                gl.blend_func = moderngl.ONE, moderngl.ZERO
            else:
                if self._blend is None:
                    gl.enable(moderngl.BLEND)
                gl.blend_func = tuple(_FACTORS[f] for f in state.blend)  # 2 factors, or 4 with alpha's own
            self._blend = state.blend
        self._set_cull(state.cull)
        if state.stencil_test != self._stencil:
            (self.stencil.enable if state.stencil_test else self.stencil.disable)()
            self._stencil = state.stencil_test
            self._stencil_used = True
        if state.polygon_offset != self._offset:
            gl.polygon_offset = state.polygon_offset  # moderngl enables the offset when non-zero
            self._offset = state.polygon_offset
        self._color_writes(state.color_write)

    def cull_for_mesh(self, cull: str | None) -> None:
        """Culling for one mesh's draws (its material's sidedness), whatever the pass declared."""
        self._set_cull(cull)

    def restore_cull(self) -> None:
        self._set_cull(self.declared.cull)

    def _set_cull(self, cull: str | None) -> None:
        if cull == self._cull:
            return
        if cull is None:
            self.gl.disable(moderngl.CULL_FACE)
            self.gl.cull_face = "back"
        else:
            if self._cull is None:
                self.gl.enable(moderngl.CULL_FACE)
            self.gl.cull_face = cull
        self._cull = cull

    def with_fields(self, base: DrawState, fields: dict) -> DrawState:
        """``base`` with ``fields`` replaced, one object per distinct declaration (``ctx.state`` runs per draw batch)."""
        key = (base, *sorted(fields.items()))
        state = self._made.get(key)
        if state is None:
            state = self._made[key] = replace(base, **fields)
        return state

    def _color_writes(self, on: bool) -> None:
        """moderngl keeps colour masks per framebuffer and applies them when one is bound."""
        if on and self._masked is None:
            return
        fbo = self.gl.fbo
        if not on and self._masked is not fbo:
            if self._masked is not None:
                self._unmask()
            fbo.color_mask = (False, False, False, False)
            fbo.use()
            self._masked = fbo
        elif on and self._masked is not None:
            self._unmask()

    def _unmask(self) -> None:
        masked, self._masked = self._masked, None
        masked.color_mask = (True, True, True, True)
        if self.gl.fbo is masked:
            masked.use()
