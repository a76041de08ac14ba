"""Display view of the packed G-buffer (``--aov gbuffer`` as PNG; :mod:`passkit.display`).

The ``gbuffer`` of layout ``depth`` uses the built-in ``normal`` view (RGB is
the view normal, ``n * 0.5 + 0.5`` in an 8-bit target); layout ``packed``
uses :func:`packed_gbuffer_view`. Both show the view-space normal as
``n * 0.5 + 0.5``, black where nothing was drawn, so the two layouts give the
same picture; gloss (A) and the packed linear depth (R) are in the EXR.
"""

from __future__ import annotations

from passkit.display import normal_display

from .encoding import decode_normal


def packed_gbuffer_view(pixels, info):
    """G, B: the spheremap-encoded normal, decoded; background where the linear depth R is 0 (cleared)."""
    return normal_display(decode_normal(pixels[..., 1:3]), background=pixels[..., 0] <= 0.0)
