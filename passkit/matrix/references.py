"""Reference images: a browsable folder per profile, looked up along the profiles' ``inherits`` chain.

Layout: ``<references>/<profile>/<scene>/<pipeline>/<variant>/<frame>.png``.
A cell's reference is its own profile's file, else the nearest ancestor's
(along ``inherits``) whose back buffer for that scene has the same size as
the cell's; the cell records which profile supplied it. So a user profile
that inherits ``iphone4s`` and changes a setting that does not show is
tested against ``iphone4s``'s images without a copy of them, and needs its
own file only where it differs.

:func:`accept` stores a run's images as references; :func:`promote` moves
a reference up to the ancestor when every descendant's image agrees with it.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import OpenImageIO as oiio

from passkit.core.output import image
from passkit.core.config.profile import Profile
from passkit.errors import PasskitError
from passkit.matrix import compare
from passkit.matrix.cells import Cell
from passkit.matrix.spec import Tolerance

SUFFIX = ".png"
AGREES = ".agrees.json"


def reference_path(root: Path, profile: str, key: str) -> Path:
    """Where profile ``profile`` keeps the reference of cell key ``scene/pipeline/variant/frame``."""
    return root / profile / f"{key}{SUFFIX}"


def chain(profile: Profile, size: tuple[int, int], sizes: dict[str, tuple[int, int]]) -> list[str]:
    """The profiles whose reference may serve an image of ``size`` rendered under ``profile``, nearest
    first: its own, then each ancestor whose back buffer (``sizes``, by profile name) is the same size."""
    return [p.name for p in profile.lineage() if sizes[p.name] == size]


def candidates(cell: Cell) -> list[str]:
    return chain(cell.profile, cell.size, cell.sizes)


def find(root: Path, key: str, profiles: list[str]) -> tuple[Path | None, str | None]:
    """(the first of ``profiles`` that has a reference for ``key``, that profile), or (None, None)."""
    for name in profiles:
        path = reference_path(root, name, key)
        if path.is_file():
            return path, name
    return None, None


def lookup(root: Path, cell: Cell) -> tuple[Path | None, str | None]:
    """(reference file, the profile that supplied it) of ``cell``, or (None, None) when there is none."""
    return find(root, cell.key, candidates(cell))


def agreement_path(root: Path, profile: str, key: str) -> Path:
    """Where ``accept`` records that ``profile``'s image of ``key`` agrees with an inherited reference."""
    return root / profile / f"{key}{AGREES}"


def unused(root: Path, cells: Iterable[Cell]) -> list[Path]:
    """Reference files and agreement records under ``root`` that no cell of ``cells`` uses (safe to delete)."""
    if not root.is_dir():
        return []
    cells = list(cells)
    used = {lookup(root, c)[0] for c in cells} | {agreement_path(root, c.profile.name, c.key) for c in cells}
    found = [*root.rglob(f"*{SUFFIX}"), *root.rglob(f"*{AGREES}")]
    return sorted(p for p in found if p not in used)


def pixel_digest(pixels: np.ndarray) -> str:
    """SHA-256 of an 8-bit image's shape and pixels (file metadata and encoding play no part)."""
    return hashlib.sha256(repr(pixels.shape).encode() + np.ascontiguousarray(pixels).tobytes()).hexdigest()


def file_digest(path: Path) -> str:
    """SHA-256 of a file's bytes: a reference rewritten in any way makes its agreement records stale."""
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _pixels(path: Path) -> np.ndarray:
    return image.decode_8bit(path.read_bytes(), str(path))


def _agreement(a: Path, b: Path, tol: Tolerance) -> compare.Comparison | None:
    """The comparison of image ``a`` with reference ``b`` when it is within ``tol``, else None."""
    pa, pb = _pixels(a), _pixels(b)
    if pa.shape != pb.shape:
        return None
    cmp = compare.compare(pa, pb, tol, what=str(a))
    return None if cmp.verdict(tol) else cmp


def _agree(a: Path, b: Path, tol: Tolerance) -> bool:
    return _agreement(a, b, tol) is not None


def record_agreement(root: Path, cell: Cell, image_path: Path, reference: Path, supplier: str, cmp: compare.Comparison) -> Path:
    """Write the agreement record of ``cell``: which image agreed with which reference, and by how much.

    A later run whose image has the same pixels, against the same reference
    file, reuses these numbers instead of evaluating FLIP again
    (the comparison of identical inputs is identical); any other image is
    compared afresh.
    """
    path = agreement_path(root, cell.profile.name, cell.key)
    path.parent.mkdir(parents=True, exist_ok=True)
    record = {
        "reference_profile": supplier,
        "reference_sha256": file_digest(reference),
        "image_sha256": pixel_digest(_pixels(image_path)),
        "flip_mean": cmp.flip_mean,
        "flip_p99": cmp.flip_p99,
        "abs_threshold": cell.tolerance.abs_threshold,
        "abs_fraction": cmp.abs_fraction,
    }
    image.write_text_atomic(str(path), json.dumps(record, indent=1) + "\n")
    return path


def known_agreement(root: Path, cell: Cell, reference: Path | None) -> dict | None:
    """The agreement record of ``cell`` if it was made against the file ``reference`` as it is now."""
    path = agreement_path(root, cell.profile.name, cell.key)
    if reference is None or not path.is_file():
        return None
    try:
        record = json.loads(path.read_text())
        if record["reference_sha256"] != file_digest(reference):
            return None
        return {k: record[k] for k in ("image_sha256", "flip_mean", "flip_p99", "abs_threshold", "abs_fraction")}
    except (OSError, ValueError, KeyError, TypeError, PasskitError):
        return None  # a stale or damaged record only costs a fresh comparison


def _store(src: Path, dst: Path) -> None:
    """A run's image as a reference: the same pixels and metadata, PNG-compressed at the default level."""
    dst.parent.mkdir(parents=True, exist_ok=True)
    buf = oiio.ImageBuf(str(src))
    spec = buf.spec()
    meta = {a.name: str(a.value) for a in spec.extra_attribs if a.name.startswith("passkit:")}
    image.write_display(str(dst), _pixels(src)[..., :3], meta)


def _remove(path: Path, root: Path) -> None:
    """Delete ``path`` and the folders it leaves empty, up to (not including) ``root``."""
    path.unlink()
    _remove_empty(path.parent, root)


@dataclass
class Candidate:
    """A run's cell and its image file, as accept and promote see it."""

    cell: Cell
    image: Path


def accept(root: Path, picked: list[Candidate]) -> list[str]:
    """Store ``picked`` images as references; one line per cell saying what was done.

    Ancestors first: an image that agrees (within the cell's tolerance) with
    the reference its cell would inherit is not stored again; any other image
    becomes the cell's own profile's reference (replacing a stale one).
    """
    lines = []
    for cand in sorted(picked, key=lambda c: (len(c.cell.profile.lineage()), c.cell.id)):
        cell = cand.cell
        own = reference_path(root, cell.profile.name, cell.key)
        if not own.is_file():
            inherited, supplier = lookup(root, cell)
            cmp = _agreement(cand.image, inherited, cell.tolerance) if inherited is not None else None
            if cmp is not None:
                if not cmp.identical:  # identical pixels cost no FLIP evaluation: nothing to remember
                    record_agreement(root, cell, cand.image, inherited, supplier, cmp)
                lines.append(f"{cell.id}: agrees with {supplier}'s reference {inherited}; nothing stored")
                continue
        _store(cand.image, own)
        stale = agreement_path(root, cell.profile.name, cell.key)
        if stale.is_file():
            stale.unlink()
        lines.append(f"{cell.id}: stored {own}")
    return lines


def promote(root: Path, run: list[Candidate]) -> list[str]:
    """Move references up the ``inherits`` chain where every descendant's image in ``run`` agrees.

    For a profile's own reference R of a cell key, with P the nearest
    same-size ancestor: when the run's image of every cell of that key whose
    profile descends from P (through same-size profiles, P included) agrees
    with R, R moves to P (or, when P already has a reference that agrees, R
    is deleted as redundant), and the descendants' own references that agree
    are deleted. Repeats until nothing moves, so a reference can climb
    several levels. Profiles that are not in the run are not consulted.
    """
    lines: list[str] = []
    by_key: dict[str, list[Candidate]] = {}
    for cand in run:
        by_key.setdefault(cand.cell.key, []).append(cand)
    moved = True
    while moved:
        moved = False
        for key, group in sorted(by_key.items()):
            for line in _promote_key(root, key, group):
                lines.append(line)
                moved = True
    return lines


def _promote_key(root: Path, key: str, group: list[Candidate]) -> list[str]:
    owners = {}
    for cand in group:
        for name in candidates(cand.cell):
            if reference_path(root, name, key).is_file():
                owners.setdefault(name, cand.cell)
    for name, cell in owners.items():
        chain = candidates(cell)
        chain = chain[chain.index(name):]
        if len(chain) < 2:
            continue
        parent = chain[1]
        source = reference_path(root, name, key)
        below = [c for c in group if parent in candidates(c.cell)]
        tol = cell.tolerance
        if not below or not all(_agree(c.image, source, tol) for c in below):
            continue
        target = reference_path(root, parent, key)
        if target.is_file() and not _agree(target, source, tol):
            continue
        lines = []
        if target.is_file():
            lines.append(f"{key}: {name}'s reference agrees with {parent}'s; deleted {source}")
            _remove(source, root)
        else:
            target.parent.mkdir(parents=True, exist_ok=True)
            source.replace(target)
            _remove_empty(source.parent, root)
            lines.append(f"{key}: moved {name}'s reference up to {parent}: {target}")
        for c in below:
            own = reference_path(root, c.cell.profile.name, key)
            if c.cell.profile.name != parent and own.is_file() and _agree(own, target, tol):
                _remove(own, root)
                lines.append(f"{key}: {c.cell.profile.name}'s reference agrees with {parent}'s; deleted {own}")
            if c.cell.profile.name != parent and not own.is_file():
                cmp = _agreement(c.image, target, tol)
                if cmp is not None and not cmp.identical:
                    record_agreement(root, c.cell, c.image, target, parent, cmp)
        return lines  # one move per pass: the owners changed
    return []


def _remove_empty(folder: Path, root: Path) -> None:
    while folder != root and folder.is_dir() and not any(folder.iterdir()):
        folder.rmdir()
        folder = folder.parent


def check_root(root: Path) -> None:
    if root.exists() and not root.is_dir():
        raise PasskitError(f"{root}: the references folder is a file")
