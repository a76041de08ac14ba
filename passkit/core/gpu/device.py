"""The GPU device: the one place that creates the GL context and every GL resource.

The context is a headless moderngl context over EGL (Mesa llvmpipe on a
machine without a GPU). Every texture, renderbuffer, framebuffer, sampler and
program is created through :class:`Device`, which enforces the active
profile's capabilities so desktop GL behaves like the declared device:

=================================  ==========================================
request                            capability that must allow it
=================================  ==========================================
colour format ``rgba8``            always
colour format ``rgba16f``          ``color_half_float``
colour format ``rgba32f``          ``color_float``
sampled depth (depth *texture*)    ``depth_texture`` (else renderbuffer only)
depth-compare sampler              ``shadow_samplers``
stencil (``depth24_stencil8``)     ``stencil_bits >= 8``
any side                           ``<= max_texture_size``
colour attachments per framebuffer ``<= max_draw_buffers``
=================================  ==========================================

A violation raises :class:`~passkit.errors.CapabilityError` naming the pass,
the resource, the capability and the profile. The render graph runs the same
checks (:mod:`passkit.core.graph.capabilities`) at compile time,
before any GL work; the device repeats them so nothing slips past a pass
that creates resources some other way.
"""

from __future__ import annotations

import threading

import moderngl

from passkit.core.gpu.glstate import GLState
from passkit.core.config.profile import Profile
from passkit.core.gpu.stencil import Stencil, attach_depth_stencil, make_depth_stencil
from passkit.core.graph.capabilities import check_framebuffer, check_resource
from passkit.errors import CapabilityError, NoGLError, PasskitError
from passkit.resources import FORMATS


_context_lock = threading.Lock()
_shared_context: moderngl.Context | None = None
_context_thread: int | None = None  # the thread the context was made (and is current) in


def gl_context() -> moderngl.Context:
    """The process-wide headless context (created on first use; GL 3.3 core or newer).

    It is current in the thread that created it, and used from that thread only: another thread
    asking for it gets a PasskitError (GL calls from it would reach no context). Parallel renders
    are processes.
    """
    global _shared_context, _context_thread
    with _context_lock:
        if _shared_context is not None and threading.get_ident() != _context_thread:
            raise PasskitError(
                f"passkit's OpenGL context belongs to thread {_context_thread}; thread {threading.get_ident()} cannot draw with it "
                "(one rendering thread per process; render in parallel with processes)"
            )
        if _shared_context is None:
            _context_thread = threading.get_ident()
            try:
                _shared_context = moderngl.create_standalone_context(backend="egl", require=330)
            except Exception as err:  # the EGL/Mesa stack is missing or broken: an install problem
                raise NoGLError(
                    f"cannot create a headless EGL OpenGL context ({err}); install Mesa's EGL drivers "
                    "(apt-get install libegl1 libgl1-mesa-dri libegl-mesa0)"
                ) from None
        return _shared_context


def is_software_renderer(ctx: moderngl.Context) -> bool:
    """True on llvmpipe/softpipe, where timer queries do not cover rasterisation."""
    renderer = ctx.info.get("GL_RENDERER", "").lower()
    return any(name in renderer for name in ("llvmpipe", "softpipe", "swrast", "lavapipe"))


class Device:
    """GL resource factory bound to one profile. Pass names label every request for error messages."""

    def __init__(self, profile: Profile, ctx: moderngl.Context | None = None):
        self.profile = profile
        self.gl = ctx or gl_context()
        self._owned: dict[int, object] = {}  # id -> object, in creation order
        self._depth_stencil: set[int] = set()
        self.stencil = Stencil(self.gl)
        self.state = GLState(self.gl, self.stencil)  # the passes' declared draw state (passkit.drawstate)
        self.software = is_software_renderer(self.gl)  # a CPU rasteriser (llvmpipe): PassContext.software_rasterizer

    # -- render targets -------------------------------------------------------------
    def render_target(self, pass_name: str, resource: str, fmt: str, size: tuple[int, int], *, sampled: bool = True):
        """A colour texture, depth texture or depth renderbuffer for ``resource``.

        Depth that no pass samples becomes a renderbuffer; colour targets are
        always textures (a pass may sample them later).
        """
        check_resource(self.profile, pass_name, resource, fmt, size, sampled=sampled)
        f = FORMATS[fmt]
        if f.depth:
            obj = self.gl.depth_texture(size) if sampled else self.gl.depth_renderbuffer(size)
            if sampled:
                obj.compare_func = ""  # moderngl defaults depth textures to compare mode; plain sampling needs it off
                obj.filter = (moderngl.NEAREST, moderngl.NEAREST)
            if f.stencil:
                make_depth_stencil(obj, size)
                self._depth_stencil.add(id(obj))
        else:
            obj = self.gl.texture(size, f.components, dtype=f.dtype)
            obj.filter = (moderngl.LINEAR, moderngl.LINEAR)
            obj.repeat_x = obj.repeat_y = False
        return self._own(obj)

    def framebuffer(self, pass_name: str, name: str, colors: list, depth=None) -> moderngl.Framebuffer:
        check_framebuffer(self.profile, pass_name, name, len(colors))
        fbo = self.gl.framebuffer(color_attachments=colors, depth_attachment=depth)
        if depth is not None and id(depth) in self._depth_stencil:
            attach_depth_stencil(fbo, depth)
        return self._own(fbo)

    def compare_sampler(self, pass_name: str, resource: str, texture) -> moderngl.Sampler:
        """A depth-compare (``sampler2DShadow``) sampler with GL_LINEAR, i.e. 2x2 PCF."""
        if not self.profile.caps["shadow_samplers"]:
            raise CapabilityError.refuse(
                profile=self.profile.name, pass_name=pass_name, resource=resource,
                capability="shadow_samplers", detail="a depth-compare sampler (sampler2DShadow)",
            )
        sampler = self.gl.sampler(texture=texture, compare_func="<=", filter=(moderngl.LINEAR, moderngl.LINEAR), repeat_x=False, repeat_y=False)
        return self._own(sampler)

    def sampled_texture(self, pixels) -> moderngl.Texture:
        """A material texture from (H, W, C) linear float pixels, bottom row first.

        Stored as half float (OES_texture_half_float sampling, on every built-in
        profile) so linear values keep their precision; trilinear mipmapped, repeating.
        """
        import numpy as np

        data = np.ascontiguousarray(pixels, dtype=np.float16)
        h, w, c = data.shape
        if max(w, h) > self.profile.caps["max_texture_size"]:
            raise CapabilityError.refuse(
                profile=self.profile.name, pass_name="scene", resource="texture", capability="max_texture_size",
                detail=f"a {w}x{h} texture exceeds {self.profile.caps['max_texture_size']}",
            )
        tex = self.gl.texture((w, h), c, data.tobytes(), dtype="f2")
        tex.build_mipmaps()
        tex.filter = (moderngl.LINEAR_MIPMAP_LINEAR, moderngl.LINEAR)
        return self._own(tex)

    # -- programs and buffers ---------------------------------------------------------
    def program(self, pass_name: str, name: str, vertex: str, fragment: str) -> moderngl.Program:
        try:
            return self._own(self.gl.program(vertex_shader=vertex, fragment_shader=fragment))
        except moderngl.Error as err:
            first = str(err).strip().splitlines()
            raise PasskitError(f"pass '{pass_name}': program '{name}' failed to compile on the desktop context: {' '.join(first[:3])}") from None

    def buffer(self, data) -> moderngl.Buffer:
        return self._own(self.gl.buffer(data))

    def vertex_array(self, program: moderngl.Program, content, **kwargs) -> moderngl.VertexArray:
        return self._own(self.gl.vertex_array(program, content, **kwargs))

    def _own(self, obj):
        self._owned[id(obj)] = obj
        return obj

    def live_objects(self) -> dict[str, int]:
        """GL objects this device created and has not released, by kind (``Buffer``, ``Texture``, ``VertexArray``...)."""
        counts: dict[str, int] = {}
        for obj in self._owned.values():
            kind = type(obj).__name__
            counts[kind] = counts.get(kind, 0) + 1
        return counts

    def release_object(self, obj) -> None:
        """Free one object this device created, before the device itself goes."""
        if self._owned.pop(id(obj), None) is not None:
            obj.release()

    def release(self) -> None:
        """Free every GL object this device created (the shared context stays)."""
        for obj in reversed(list(self._owned.values())):
            obj.release()
        self._owned.clear()
