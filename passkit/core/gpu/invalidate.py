"""The load/store plan applied on the GL context around each pass (setting ``graph.loadstore``).

:func:`passkit.core.graph.loadstore.plan_load_store` decides, without GL, what
each attachment's load and store actions are; :class:`Invalidator` turns the
``dont_care`` loads and ``discard`` stores into ``glInvalidateFramebuffer``
calls, or into poison fills that make a wrong declaration visible
(``docs/loadstore.md``).
"""

from __future__ import annotations

import ctypes
import logging
from typing import TYPE_CHECKING

from passkit.core.gpu.glext import gl
from passkit.core.gpu.stencil import GL_DEPTH_STENCIL_ATTACHMENT, GL_FRAMEBUFFER, GL_FRAMEBUFFER_BINDING
from passkit.core.graph.loadstore import CLEAR, DONT_CARE, POISON_COLOR, POISON_DEPTH, POISON_STENCIL
from passkit.resources import format_info

if TYPE_CHECKING:  # pragma: no cover
    import moderngl

    from passkit.core.gpu.device import Device
    from passkit.core.graph.compile import CompiledGraph

log = logging.getLogger("passkit")

GL_COLOR_ATTACHMENT0 = 0x8CE0
GL_DEPTH_ATTACHMENT = 0x8D00


def has_invalidate(ctx) -> bool:
    """Whether the moderngl context has ``glInvalidateFramebuffer`` (GL 4.3, or ARB_invalidate_subdata)."""
    return ctx.version_code >= 430 or "GL_ARB_invalidate_subdata" in ctx.extensions


class Invalidator:
    """Applies a compiled graph's plan around each pass (:func:`passkit.core.gpu.frame.execute` calls it).

    Mode ``graph.loadstore``: ``invalidate`` calls ``glInvalidateFramebuffer`` on each
    ``dont_care`` attachment before its pass and on each one nothing needs after its
    pass (off where the context lacks it); ``poison`` fills every attachment whose
    contents are undefined before the pass (``clear`` and ``dont_care``) and every one
    nothing needs after it with :data:`POISON_COLOR` / depth :data:`POISON_DEPTH` /
    stencil :data:`POISON_STENCIL`, so rendering changes if a pass's declaration or
    a rule is wrong; ``off`` does nothing.
    """

    def __init__(self, graph: "CompiledGraph", device: "Device", framebuffers: dict[tuple[str, str], "moderngl.Framebuffer"], objects: dict[str, object]):
        """``framebuffers``: (pass, framebuffer name) -> the allocated framebuffer; ``objects``: resource -> its texture or renderbuffer."""
        self._graph, self._device, self._objects = graph, device, objects
        mode = graph.settings.get("graph.loadstore", "invalidate")
        if mode == "invalidate" and not has_invalidate(device.gl):
            log.debug("graph.loadstore: the context has no glInvalidateFramebuffer (GL 4.3 / ARB_invalidate_subdata); no invalidation")
            mode = "off"
        self.mode = mode
        self._before: dict[str, list] = {}
        self._after: dict[str, list] = {}
        self._poison_fbos: dict[int, object] = {}
        if mode == "off":
            return
        for traffic in graph.load_store().passes:
            before, after = self._before.setdefault(traffic.name, []), self._after.setdefault(traffic.name, [])
            for fb in traffic.framebuffers:
                starting = [a for a in fb.attachments if a.load == DONT_CARE or (mode == "poison" and a.load == CLEAR)]
                ending = [a for a in fb.attachments if not a.needed_after]
                for chosen, calls in ((starting, before), (ending, after)):
                    if not chosen:
                        continue
                    if mode == "poison":
                        calls.extend(self._poison_target(a.resource) for a in chosen)
                    else:
                        enums = (ctypes.c_uint * len(chosen))(*(_attachment_enum(a.point) for a in chosen))
                        calls.append((framebuffers[traffic.name, fb.name].glo, enums))

    def begin(self, pass_name: str) -> None:
        """Before ``pass_name`` runs."""
        self._apply(self._before.get(pass_name, ()))

    def end(self, pass_name: str) -> None:
        """After ``pass_name`` ran."""
        self._apply(self._after.get(pass_name, ()))

    def _apply(self, calls) -> None:
        if not calls:
            return
        if self.mode == "poison":
            for fbo, stencil in calls:
                fbo.use()  # moderngl's clear rebinds the framebuffer bound before, which may be a released one
                fbo.clear(*POISON_COLOR, depth=POISON_DEPTH)
                if stencil:
                    self._device.stencil.clear(fbo, POISON_STENCIL)
            return
        g = gl()
        prev = g.get_int(GL_FRAMEBUFFER_BINDING)
        for glo, enums in calls:
            g.glBindFramebuffer(GL_FRAMEBUFFER, glo)
            g.glInvalidateFramebuffer(GL_FRAMEBUFFER, len(enums), enums)
        g.glBindFramebuffer(GL_FRAMEBUFFER, prev)

    def _poison_target(self, res: str) -> tuple:
        """(a framebuffer of ``res`` alone, whether it has stencil), made once per GL object at allocation."""
        obj = self._objects[res]
        f = format_info(self._graph.resources[res].decl.format)
        fbo = self._poison_fbos.get(id(obj))
        if fbo is None:
            fbo = self._poison_fbos[id(obj)] = self._device.framebuffer("graph.loadstore", f"poison {res}", [] if f.depth else [obj], obj if f.depth else None)
        return fbo, f.stencil


def _attachment_enum(point: str) -> int:
    if point == "depth_stencil":
        return GL_DEPTH_STENCIL_ATTACHMENT
    if point == "depth":
        return GL_DEPTH_ATTACHMENT
    return GL_COLOR_ATTACHMENT0 + int(point[len("color"):])
