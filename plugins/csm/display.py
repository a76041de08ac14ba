"""The shadow atlas's display view (the packing itself is :mod:`passkit.packing`)."""

from __future__ import annotations

import numpy as np

from passkit.resources import format_info
from passkit.packing import unpack_depth
from passkit.display import grey


def atlas_view(pixels, info) -> np.ndarray:
    """The shadow atlas as grey: light-space depth (orthographic, so already linear), 1 (white) = no caster.

    A depth-texture atlas (or the packed storage's depth attachment) is shown as
    stored; the packed ``rgba8`` atlas is unpacked first.
    """
    d = pixels[..., 0] if format_info(info.format).depth else unpack_depth(pixels)
    return grey(d)
