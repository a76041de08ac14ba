"""The fixed-function state a pass declares for its draws.

A pass states what its next draws need with ``ctx.state(...)`` (a
:class:`DrawState`, or its fields as keywords over the default); the executor
starts every pass from :data:`DEFAULT_STATE` and returns to it after the
last, so no pass resets state by hand and no pass inherits another's. Only
the fields that differ from what is set reach GL.

What is not here, and why:

* depth *writes* follow the framebuffer's declaration
  (``builder.framebuffer(..., depth_writes=False)`` attaches depth for testing only);
* face culling of meshes follows their material: ``ctx.geometry.draw`` culls the
  back faces of single-sided meshes and none of double-sided ones, then restores the
  pass's declared ``cull`` (which governs the pass's own shapes: light volumes, quads);
* stencil function, operations and masks change between draws of one batch (a bit per
  light) and stay calls on ``ctx.stencil``; ``stencil_test`` turns the test on, and the
  executor resets the rest to GL defaults when a pass that used it ends.
"""

from __future__ import annotations

from dataclasses import dataclass

from passkit.errors import PasskitError

__all__ = ["BLEND_FACTORS", "COMPARES", "CULL_MODES", "DEFAULT_STATE", "DrawState"]

#: depth compare functions, as moderngl spells them
COMPARES = ("never", "<", "<=", "==", ">", ">=", "!=", "always")
#: blend factors of ``blend = (source, destination)`` (equation: add)
BLEND_FACTORS = (
    "zero", "one", "src_color", "one_minus_src_color", "dst_color", "one_minus_dst_color",
    "src_alpha", "one_minus_src_alpha", "dst_alpha", "one_minus_dst_alpha",
)
CULL_MODES = ("back", "front")


@dataclass(frozen=True)
class DrawState:
    """Depth test, blending, culling, colour writes, stencil test and polygon offset of a pass's draws.

    ``depth_test``: a compare of :data:`COMPARES` (fragment depth against the stored
    one), or None for no test. ``blend``: ``(source, destination)`` factors of
    :data:`BLEND_FACTORS` with an add equation, ``(source, destination, source alpha,
    destination alpha)`` for alpha blended by factors of its own (since API 1.2), or None. ``cull``: ``"back"``,
    ``"front"`` or None (counter-clockwise front faces). ``color_write``: all
    channels or none. ``polygon_offset``: (factor, units) of ``glPolygonOffset``,
    (0, 0) for none.
    """

    depth_test: str | None = None
    blend: tuple[str, ...] | None = None
    cull: str | None = None
    color_write: bool = True
    stencil_test: bool = False
    polygon_offset: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        if self.depth_test is not None and self.depth_test not in COMPARES:
            raise PasskitError(f"draw state: unknown depth test {self.depth_test!r} (one of {', '.join(COMPARES)})")
        if self.blend is not None and (len(self.blend) not in (2, 4) or any(f not in BLEND_FACTORS for f in self.blend)):
            raise PasskitError(
                f"draw state: blend must be (source, destination) or (source, destination, source alpha, destination alpha) "
                f"factors of {', '.join(BLEND_FACTORS)}, got {self.blend!r}"
            )
        if self.cull is not None and self.cull not in CULL_MODES:
            raise PasskitError(f"draw state: unknown cull {self.cull!r} (back, front or None)")


#: where every pass starts: no depth test, no blending, no culling, colour writes on, no stencil test
DEFAULT_STATE = DrawState()
