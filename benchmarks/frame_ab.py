"""Compare variants of one static frame in one run: revisions and settings, interleaved.

    python benchmarks/frame_ab.py stages/iphone_demo.usda --variant before@HEAD~3 --variant after
    python benchmarks/frame_ab.py stages/iphone_demo.usda --variant a --variant b:post.bloom=off

A variant is ``LABEL[@REVISION][:KEY=VALUE,...]``: the code of ``REVISION`` (``git
archive`` of it into a temporary folder; the working tree without one) with those
settings. Each variant runs in its own child process, a persistent one, and the
parent asks them in turn for a block of frames, ``--rounds`` times (the order
reversed every other round), so slow drift of the machine (the 20-40% between
runs on this one) falls on every variant alike. Run a variant against itself
(``--variant a --variant b``) to see the noise floor of the comparison.

Per block: per-pass milliseconds with ``finish`` timing, then unsynchronised frames
(median frame ms, per-pass issuing CPU), then frames with every draw call stubbed out
(what the frame costs in Python and GL state calls alone). The table gives per-variant medians over all blocks and every
figure's ratio to the first variant. Nothing is asserted; the result goes to
``benchmarks/results/frame_ab.{json,md}`` with ``--save``.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from report import ROOT, write_results  # noqa: E402

RESULTS = ROOT / "benchmarks" / "results"

# module name -> folder in a source tree (pyproject's package-dir)
PACKAGES = {"passkit": "passkit", **{f"passkit_{p}": f"plugins/{p}" for p in ("csm", "forward", "lpp", "post", "shlight", "footik", "physics")}}

#: the start of a variant's child script: the revision's passkit is the one imported; argv: scene, profile, overrides (JSON), tree
CHILD_PREAMBLE = r"""
import json, logging, statistics, sys, time
import passkit
assert passkit.__file__.startswith(sys.argv[4]), (passkit.__file__, sys.argv[4])
logging.getLogger("passkit").setLevel(logging.ERROR)
from passkit.core.renderer import Session
scene, profile, overrides = sys.argv[1], sys.argv[2], json.loads(sys.argv[3])


def prepared(warmup):  # (session, graph, frame): the scene at its default time, compiled, allocated, drawn warmup times
    session = Session(scene, profile, None, None, overrides, None)
    graph = session.compile()
    session.prepare(graph)
    frame = session.scene_at(session.default_time())
    for _ in range(warmup):
        session.draw(graph, frame)
    return session, graph, frame
"""

_CHILD = CHILD_PREAMBLE + r"""
session, graph, frame = prepared(5)
print("ready", flush=True)
for line in sys.stdin:
    n = int(line)
    passes = {}
    for _ in range(n):
        for name, ms in session.draw(graph, frame, timing="finish").passes.items():
            passes.setdefault(name, []).append(ms)
    frames, cpu = [], {}
    start = time.process_time()  # every thread, as passkit bench's work_ms
    for _ in range(n):
        rep = session.draw(graph, frame)
        frames.append(rep.frame_ms)
        for name, ms in getattr(rep, "passes_cpu", {}).items():
            cpu.setdefault(name, []).append(ms)
    work = (time.process_time() - start) * 1000.0 / n
    from passkit.core.bench import _draws_stubbed
    with _draws_stubbed():
        python = [session.draw(graph, frame).cpu_ms for _ in range(n)]
    print(json.dumps({"passes": {k: statistics.median(v) for k, v in passes.items()}, "cpu": {k: statistics.median(v) for k, v in cpu.items()}, "frame_ms": statistics.median(frames), "work_ms": work, "python_ms": statistics.median(python)}), flush=True)
"""


def parse_variant(text: str) -> tuple[str, str | None, dict[str, str]]:
    head, _, sets = text.partition(":")
    label, _, rev = head.partition("@")
    overrides = dict(item.split("=", 1) for item in sets.split(",") if item)
    return label, rev or None, overrides


def source_tree(rev: str | None, scratch: Path) -> Path:
    """A folder whose children are the importable packages of ``rev`` (symlinks)."""
    root = ROOT
    if rev is not None:
        root = scratch / f"src-{rev.replace('/', '_').replace('~', '_')}"
        if root.exists():  # another variant of the same revision (other settings): one tree serves both
            return source_tree_links(root, scratch)
        root.mkdir()
        archive = subprocess.run(["git", "-C", str(ROOT), "archive", rev, "passkit", "plugins"], check=True, capture_output=True).stdout
        tar = scratch / "rev.tar"
        tar.write_bytes(archive)
        with tarfile.open(tar) as t:
            t.extractall(root, filter="data")
    return source_tree_links(root, scratch)


def source_tree_links(root: Path, scratch: Path) -> Path:
    """A fresh folder of symlinks to the importable packages under ``root``."""
    links = scratch / f"path-{len(list(scratch.iterdir()))}"
    links.mkdir()
    for module, folder in PACKAGES.items():
        (links / module).symlink_to(root / folder)
    return links


def variant_parser(description: str, rounds: int) -> argparse.ArgumentParser:
    """The options every variant comparison takes: the scene, the profile, the variants, rounds, --save."""
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("scene")
    parser.add_argument("--profile", default="iphone4s")
    parser.add_argument("--variant", action="append", required=True, help="LABEL[@REVISION][:KEY=VALUE,...]")
    parser.add_argument("--rounds", type=int, default=rounds)
    parser.add_argument("--save", action="store_true")
    return parser


def main() -> int:
    parser = variant_parser(__doc__.splitlines()[0], rounds=8)
    parser.add_argument("--frames", type=int, default=10, help="frames per block")
    args = parser.parse_args()
    variants = [parse_variant(v) for v in args.variant]
    results: dict[str, list[dict]] = {label: [] for label, _, _ in variants}
    with tempfile.TemporaryDirectory() as tmp:
        children = []
        for label, rev, overrides in variants:
            path = source_tree(rev, Path(tmp))
            env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(path), os.environ.get("PYTHONPATH", "")])}
            # run from the scratch folder: with -c the working directory comes first on sys.path, and a
            # source checkout there would shadow the revision's packages
            child = subprocess.Popen(
                [sys.executable, "-c", _CHILD, str(Path(args.scene).resolve()), args.profile, json.dumps(overrides), str(path)],
                stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env=env, cwd=tmp,
            )
            if child.stdout.readline().strip() != "ready":
                raise SystemExit(f"variant {label}: the child did not start")
            children.append((label, child))
        for round_ in range(args.rounds):
            for label, child in children if round_ % 2 == 0 else children[::-1]:  # ABBA: no variant always runs first
                child.stdin.write(f"{args.frames}\n")
                child.stdin.flush()
                results[label].append(json.loads(child.stdout.readline()))
        for _, child in children:
            child.stdin.close()
            child.wait()
    summary = {}
    for label, blocks in results.items():
        names = list(blocks[0]["passes"])
        summary[label] = {
            "frame_ms": statistics.median(b["frame_ms"] for b in blocks),
            "work_ms": statistics.median(b["work_ms"] for b in blocks),
            "python_ms": statistics.median(b["python_ms"] for b in blocks),
            "passes_ms": {n: statistics.median(b["passes"].get(n, 0.0) for b in blocks) for n in names},
            "passes_cpu_ms": {n: statistics.median(b["cpu"].get(n, 0.0) for b in blocks) for n in names},
        }
    base = summary[variants[0][0]]
    names = list(base["passes_ms"])
    for s in summary.values():
        names += [n for n in s["passes_ms"] if n not in names]
    head = "| | " + " | ".join(f"{label} ms | ratio" for label in summary) + " | " + " | ".join(f"{label} CPU ms" for label in summary) + " |"
    lines = [
        f"# Static frame variants: {Path(args.scene).name}, {args.profile}",
        "",
        f"{args.rounds} interleaved rounds of {args.frames} frames per variant; medians over rounds; ratio to {variants[0][0]}.",
        "Per pass: wall ms with finish timing; CPU: the issuing thread's time in unsynchronised frames (Python, driver front end, llvmpipe's vertex shading and binning).",
        "CPU work: the process's CPU time over the unsynchronised frames, every thread (llvmpipe's rasteriser threads too), per frame: the frame's work, which other load on the machine moves far less than wall time.",
        "",
        head,
        "|---|" + "---|---|" * len(summary) + "---|" * len(summary),
    ]

    def row(title, get, cpu=None):
        cells = []
        for s in summary.values():
            value, ref = get(s), get(base)
            cells.append(f"{value:.2f} | {value / ref:.2f}" if ref else f"{value:.2f} | -")
        cpus = [f"{cpu(s):.2f}" if cpu else "" for s in summary.values()]
        lines.append(f"| {title} | " + " | ".join(cells) + " | " + " | ".join(cpus) + " |")

    row("frame (unsynchronised)", lambda s: s["frame_ms"], lambda s: sum(s["passes_cpu_ms"].values()))
    row("CPU work, all threads", lambda s: s["work_ms"])
    row("sum of passes (finish)", lambda s: sum(s["passes_ms"].values()))
    row("Python and state calls (draws stubbed)", lambda s: s["python_ms"])
    for name in names:
        row(name, lambda s, name=name: s["passes_ms"].get(name, 0.0), lambda s, name=name: s["passes_cpu_ms"].get(name, 0.0))
    emit(args.save, "frame_ab", {"scene": args.scene, "profile": args.profile, "variants": args.variant, "summary": summary, "blocks": results}, lines)
    return 0


def emit(save: bool, name: str, data: dict, lines: list[str]) -> None:
    """The table ``lines``: printed, or with ``save`` written with ``data`` to ``benchmarks/results/<name>.{json,md}``."""
    text = "\n".join(lines) + "\n"
    if save:
        write_results(RESULTS, name, data, lambda _: text)
    else:
        print(text)


if __name__ == "__main__":
    raise SystemExit(main())
