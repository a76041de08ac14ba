"""Render-target resources as a pass declares them: size classes, formats, the shared names.

A pass creates a resource with ``builder.create(name, format, size)`` where
``size`` is a :class:`Size` (the back buffer's, the profile's internal size,
fixed pixels, or a scale of another resource) and ``format`` one of
:data:`FORMATS`. :data:`BACKBUFFER` is the profile's back buffer (the image
the frame ends in); :data:`passkit.hdr.SCENE` the linear-radiance scene
target pipelines accumulate into (its encoding: :mod:`passkit.hdr`).
"""

from __future__ import annotations

from dataclasses import dataclass

from passkit.errors import PasskitError

BACKBUFFER = "backbuffer"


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
