"""Soak: render an animated stage continuously; RSS, live GL objects and frame time every 100 frames.

    python benchmarks/soak.py --frames 10000          # the long run (about 7 minutes here)
    python benchmarks/soak.py --frames 500 --every 50 # a short look

The seed scene (two walkers with foot IK, 34 lights, shadows) under iphone4s, its 48 time
codes cycled, through one session's per-frame loop (stage modifiers, scene sync, draw,
back-buffer read-back), as ``passkit render --frames`` runs it without the files. Every
``--every`` frames: the resident set size (``/proc/self/statm``: current, not peak), the GL
objects the device holds, and the median frame ms of the last block. Written to
``benchmarks/results/soak.csv``, a plot ``soak.png`` (matplotlib, needed by this benchmark
only) and ``soak.{json,md}`` with each quantity's least-squares slope per 100 frames after
the first block (the warm-up): the targets are an RSS slope under 1 KB and 0 objects per
100 frames, and no drift of the frame time. Nothing is asserted.
"""

from __future__ import annotations

import argparse
import csv
import logging
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np
from pxr import Usd

sys.path.insert(0, str(Path(__file__).resolve().parent))
from report import ROOT, write_results  # noqa: E402

SEED = ROOT / "stages" / "iphone_demo.usda"
RESULTS = ROOT / "benchmarks" / "results"
CYCLE = 48


def rss_kb() -> float:
    """The current resident set size in KiB (Linux ``/proc/self/statm``)."""
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 1024


def soak(frames: int, every: int, profile: str = "iphone4s") -> list[dict]:
    from passkit import BACKBUFFER
    from passkit.core.renderer import Session

    logging.getLogger("passkit").setLevel(logging.ERROR)
    session = Session(str(SEED), profile)
    graph = session.compile()
    session.prepare(graph)
    rows, block = [], []
    try:
        for i in range(frames):
            start = time.perf_counter()
            scene = session.scene_at(Usd.TimeCode(1 + i % CYCLE))
            session.draw(graph, scene)
            session.read_later(BACKBUFFER).pixels8()
            block.append((time.perf_counter() - start) * 1e3)
            if (i + 1) % every == 0:
                rows.append({
                    "frame": i + 1,
                    "rss_kb": rss_kb(),
                    "gl_objects": sum(session._device.live_objects().values()),
                    "frame_ms": statistics.median(block),
                })
                block = []
    finally:
        session.close()
    return rows


def slope_per_100(rows: list[dict], key: str) -> float:
    """Least-squares slope of ``key`` per 100 frames, the first block (warm-up) left out."""
    kept = rows[1:] if len(rows) > 2 else rows
    x = np.array([r["frame"] for r in kept], float)
    y = np.array([r[key] for r in kept], float)
    return float(np.polyfit(x, y, 1)[0] * 100) if len(kept) >= 2 else 0.0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=10000)
    parser.add_argument("--every", type=int, default=100)
    args = parser.parse_args()
    rows = soak(args.frames, args.every)
    RESULTS.mkdir(parents=True, exist_ok=True)
    with open(RESULTS / "soak.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 1, figsize=(7, 7), sharex=True)
    for ax, key, label in zip(axes, ("rss_kb", "gl_objects", "frame_ms"), ("RSS (KiB)", "live GL objects", f"frame ms (median of {args.every})")):
        ax.plot([r["frame"] for r in rows], [r[key] for r in rows])
        ax.set_ylabel(label)
    axes[-1].set_xlabel("frame")
    fig.suptitle(f"soak: {SEED.name}, iphone4s, {args.frames} frames")
    fig.tight_layout()
    fig.savefig(RESULTS / "soak.png", dpi=80)
    results = {
        "frames": args.frames,
        "every": args.every,
        "slopes_per_100_frames": {key: slope_per_100(rows, key) for key in ("rss_kb", "gl_objects", "frame_ms")},
        "first": rows[0],
        "last": rows[-1],
    }

    def markdown(r: dict) -> str:
        s = r["slopes_per_100_frames"]
        return (
            f"# Soak: {r['frames']} frames of {SEED.name} (iphone4s)\n\n"
            "| quantity | first block | last block | slope per 100 frames (after warm-up) | target |\n|---|---:|---:|---:|---|\n"
            f"| RSS KiB | {r['first']['rss_kb']:.0f} | {r['last']['rss_kb']:.0f} | {s['rss_kb']:.2f} | < 1 KB |\n"
            f"| live GL objects | {r['first']['gl_objects']} | {r['last']['gl_objects']} | {s['gl_objects']:.3f} | 0 |\n"
            f"| frame ms | {r['first']['frame_ms']:.2f} | {r['last']['frame_ms']:.2f} | {s['frame_ms']:.4f} | no drift |\n"
        )

    write_results(RESULTS, "soak", results, markdown)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
