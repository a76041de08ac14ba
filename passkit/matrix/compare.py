"""Comparing a cell's display image with its reference: NVIDIA FLIP plus a per-pixel absolute bound.

Both images are the 8-bit display images (what ``passkit render`` writes to
a PNG), compared as values in [0, 1]. :func:`compare` computes

* the LDR-FLIP error map (``flip-evaluator``, 67 pixels per degree, the
  tool's default viewing condition), its mean and 99th percentile;
* the fraction of pixels whose largest channel difference exceeds the
  tolerance's ``abs_threshold``.

Byte-identical images are not handed to FLIP: their error map is zero by
definition (FLIP of an image against itself is 0 everywhere; the tests
check it), and identical renders are what a deterministic driver gives, so
a passing matrix pays for no FLIP evaluation. ``flip-evaluator``'s
``evaluate`` calls ``sys.exit`` on arguments it rejects, so the inputs are
validated here first (shape, dtype, range) and a bad one is a
:class:`~passkit.errors.PasskitError`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import OpenImageIO as oiio

from passkit.errors import PasskitError
from passkit.matrix.spec import Tolerance

#: Pixels per degree of the FLIP viewing condition (flip-evaluator's default: 0.7 m from a 0.7 m wide 3840-pixel display).
PPD = 67.0
#: The absolute-difference image is |result - reference| times this, clipped to 1.
DIFF_GAIN = 4.0


@dataclass
class Comparison:
    """The numbers a tolerance is held against, and the maps the report shows."""

    flip_mean: float
    flip_p99: float
    abs_fraction: float
    identical: bool
    flip_map: np.ndarray | None  # (H, W) FLIP error in [0, 1]; None for numbers from an agreement record
    abs_diff: np.ndarray | None  # (H, W, 3) |result - reference| in [0, 1]

    def verdict(self, tol: Tolerance) -> str:
        """Empty when within ``tol``; else which bounds it exceeds, one line."""
        over = []
        if self.flip_mean > tol.flip_mean:
            over.append(f"FLIP mean {self.flip_mean:.4f} > {tol.flip_mean:g}")
        if self.flip_p99 > tol.flip_p99:
            over.append(f"FLIP p99 {self.flip_p99:.4f} > {tol.flip_p99:g}")
        if self.abs_fraction > tol.abs_fraction:
            over.append(f"{100 * self.abs_fraction:.2f}% of pixels differ by more than {tol.abs_threshold:g} (allowed {100 * tol.abs_fraction:g}%)")
        return "; ".join(over)


def _unit_rgb(pixels: np.ndarray, what: str) -> np.ndarray:
    """(H, W, 3) float32 in [0, 1] from 8-bit or float pixels with 3 or 4 channels."""
    a = np.asarray(pixels)
    if a.ndim != 3 or a.shape[2] < 3 or a.shape[0] < 1 or a.shape[1] < 1:
        raise PasskitError(f"{what}: expected an RGB image, got an array of shape {a.shape}")
    a = a[..., :3]
    if a.dtype == np.uint8:
        return a.astype(np.float32) / 255.0
    a = a.astype(np.float32)
    if not np.isfinite(a).all():
        raise PasskitError(f"{what}: the image has NaN or infinite pixels")
    return np.clip(a, 0.0, 1.0)


def flip_map(reference: np.ndarray, result: np.ndarray) -> np.ndarray:
    """LDR-FLIP error map (H, W) of two (H, W, 3) float32 images in [0, 1]."""
    import flip_evaluator

    error, _, _ = flip_evaluator.evaluate(
        np.ascontiguousarray(reference, np.float32), np.ascontiguousarray(result, np.float32), "LDR",
        inputsRGB=True, applyMagma=False, computeMeanError=False, parameters={"ppd": PPD},
    )
    return np.asarray(error, np.float32).reshape(reference.shape[:2])


def compare(result: np.ndarray, reference: np.ndarray, tol: Tolerance, *, what: str = "image") -> Comparison:
    """Hold ``result`` against ``reference`` (same size; 8-bit or [0, 1] floats)."""
    a, b = _unit_rgb(reference, f"{what}: reference"), _unit_rgb(result, what)
    if a.shape != b.shape:
        raise PasskitError(f"{what}: {b.shape[1]}x{b.shape[0]}, its reference is {a.shape[1]}x{a.shape[0]}")
    diff = np.abs(b - a)
    if not diff.any():
        zero = np.zeros(a.shape[:2], np.float32)
        return Comparison(0.0, 0.0, 0.0, True, zero, diff)
    error = flip_map(a, b)
    beyond = diff.max(axis=2) > tol.abs_threshold + 1e-6  # 8-bit steps land exactly on k/255
    return Comparison(
        flip_mean=float(error.mean()),
        flip_p99=float(np.percentile(error, 99)),
        abs_fraction=float(beyond.mean()),
        identical=False,
        flip_map=error,
        abs_diff=diff,
    )


def heatmap(cmp: Comparison) -> np.ndarray:
    """The FLIP error map through the magma colour map (OpenImageIO's), (H, W, 3) display values."""
    h, w = cmp.flip_map.shape
    src = oiio.ImageBuf(oiio.ImageSpec(w, h, 1, oiio.FLOAT))
    src.set_pixels(oiio.ROI(), np.ascontiguousarray(cmp.flip_map[..., None], np.float32))
    mapped = oiio.ImageBufAlgo.color_map(src, 0, "magma")
    return mapped.get_pixels(oiio.FLOAT).reshape(h, w, 3)


def difference(cmp: Comparison) -> np.ndarray:
    """|result - reference| amplified by :data:`DIFF_GAIN`, (H, W, 3) in [0, 1]."""
    return np.clip(cmp.abs_diff * DIFF_GAIN, 0.0, 1.0)
