"""Render-target resources as a pass declares them: size classes, formats, the shared names.

A pass creates a resource with ``builder.create(name, format, size, encoding=...)`` where
``size`` is a :class:`Size` (the back buffer's, the profile's internal size,
fixed pixels, or a scale of another resource) and ``format`` one of
:data:`FORMATS`. :data:`BACKBUFFER` is the profile's back buffer (the image
the frame ends in); :data:`passkit.hdr.SCENE` the linear-radiance scene
target pipelines accumulate into (its encoding: :mod:`passkit.hdr`).

A target's :class:`Encoding` is part of the contract: a pass that samples a
resource gets its decode factor from ``ctx.encoding(name)``, and
``ctx.bind(program, sampler, name, unit)`` writes it to the uniform
``<sampler>_decode`` when the program declares one (the shared GLSL include
``scene.glsl`` reads the scene target through ``scene_decode(uv)``), so no
plugin guesses how a producer stored its values on a profile.
"""

from __future__ import annotations

from dataclasses import dataclass

from passkit.errors import PasskitError

__all__ = ["BACKBUFFER", "FORMATS", "SCENE_DEPTH", "Encoding", "Format", "Size", "format_info"]

BACKBUFFER = "backbuffer"

#: The interface under which a pipeline offers its scene depth (``builder.provide(SCENE_DEPTH, name)``;
#: consumers ``builder.read(SCENE_DEPTH)``): a depth format holds window depth; a colour format holds
#: positive linear view depth in metres in R (a packed G-buffer).
SCENE_DEPTH = "scene_depth"


@dataclass(frozen=True)
class Encoding:
    """How a target stores its values: linearly, ``stored = value * scale``.

    ``scale`` 1 stores values as they are (float targets); an rgba8 target holding a
    range ``R`` declares ``scale = 1 / R`` (radiance up to ``R`` then fits in [0, 1],
    additive blending still sums). Readers multiply by :attr:`decode`.
    """

    scale: float = 1.0

    def __post_init__(self) -> None:
        if not self.scale > 0.0:
            raise PasskitError(f"an encoding's scale must be > 0, got {self.scale!r}")

    @property
    def decode(self) -> float:
        """What a reader multiplies a stored value by: ``1 / scale``."""
        return 1.0 / self.scale


@dataclass(frozen=True)
class Size:
    """A size class: ``backbuffer``, ``internal``, ``fixed`` (w, h) or ``scale`` of another resource."""

    kind: str
    width: int = 0
    height: int = 0
    of: str = ""
    factor: float = 1.0

    @classmethod
    def backbuffer(cls) -> "Size":
        return cls("backbuffer")

    @classmethod
    def internal(cls) -> "Size":
        return cls("internal")

    @classmethod
    def fixed(cls, width: int, height: int) -> "Size":
        return cls("fixed", int(width), int(height))

    @classmethod
    def scale(cls, of: str, factor: float) -> "Size":
        return cls("scale", of=of, factor=float(factor))

    def __str__(self) -> str:
        if self.kind == "fixed":
            return f"fixed {self.width}x{self.height}"
        if self.kind == "scale":
            return f"{self.factor:g} x {self.of}"
        return self.kind


@dataclass(frozen=True)
class Format:
    """A render-target format: channel count, moderngl dtype, bytes per pixel, capability."""

    name: str
    components: int
    dtype: str
    bytes_per_pixel: int
    capability: str | None  # None: always available
    depth: bool = False
    stencil: bool = False


FORMATS: dict[str, Format] = {
    f.name: f
    for f in (
        Format("rgba8", 4, "f1", 4, None),
        Format("rgba16f", 4, "f2", 8, "color_half_float"),
        Format("rgba32f", 4, "f4", 16, "color_float"),
        Format("depth24", 1, "f4", 4, None, depth=True),
        Format("depth24_stencil8", 1, "f4", 4, "stencil_bits", depth=True, stencil=True),
    )
}


def format_info(name: str) -> Format:
    try:
        return FORMATS[name]
    except KeyError:
        raise PasskitError(f"unknown render-target format '{name}' (known: {', '.join(FORMATS)})") from None
