"""The fixed fuzz corpus (benchmarks/fuzz.py): 60 seeded mutations of the sample stages and test assets, at the
USD and the byte level, each rendered or refused cleanly: no traceback, no hang, no partial file, no vague refusal,
no modified input."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
import fuzz  # noqa: E402

CASES, SEED = 60, 7
#: (seed, index) of every case a longer run found failing, each fixed at its cause: non-UTF-8 Tf errors and
#: OpenUSD read errors of damaged files, singular and infinite cameras, non-finite material inputs, primvars,
#: normals and DomeLight frames, infinite falloff exponents, an unknown pipeline named without its source.
#: Not here: seed 11 case 191, a byte-flipped .usdc that segfaults usd-core itself (docs/reliability.md).
FOUND = [(1, i) for i in (33, 39, 138, 589, 678, 763, 1601, 1620, 1849, 1890, 1947, 1966)] + [
    (11, i) for i in (25, 41, 53, 61, 202, 209, 221, 271, 340, 378)
] + [(7, i) for i in (4, 34, 46, 51)]


@pytest.mark.slow
def test_fixed_corpus_renders_or_refuses_every_case(tmp_path, gl):
    results = fuzz.run(CASES, SEED, keep=tmp_path / "cases")
    failures = "\n".join(f"case {f['index']} ({f['kind']} of {f['seed_file']}, {f['target']}): {f['status']}: {f['detail']}" for f in results["failures"])
    assert not results["failures"], failures
    totals = {status: sum(counts.get(status, 0) for counts in results["by_kind"].values()) for status in ("rendered", "refused")}
    assert totals["rendered"] + totals["refused"] == CASES
    assert totals["rendered"] >= 20 and totals["refused"] >= 5  # the corpus exercises both outcomes
    assert len(results["by_kind"]) >= 9  # most mutation kinds appear
    # the harness sees what it claims to: the case files were written and left where asked
    assert len(list((tmp_path / "cases").glob("case_*"))) == CASES


@pytest.mark.slow
def test_every_case_a_longer_run_found_now_renders_or_refuses(tmp_path, gl):
    results = fuzz.run_pairs(FOUND, keep=tmp_path / "found")
    assert not results["failures"], "\n".join(f"{f['seed_file']} {f['kind']} case {f['index']}: {f['status']}: {f['detail']}" for f in results["failures"])
    assert sum(sum(c.values()) for c in results["by_kind"].values()) == len(FOUND)


def test_a_mutation_is_deterministic(tmp_path):
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    a, b = fuzz.make_case(3, SEED, tmp_path / "a"), fuzz.make_case(3, SEED, tmp_path / "b")
    assert (a.kind, a.target) == (b.kind, b.target)
    assert Path(a.path).read_bytes() == Path(b.path).read_bytes()


def test_the_harness_catches_a_crash(tmp_path, monkeypatch, gl):
    """A case whose render raises (here: a patched extraction) is a failure, not a pass."""
    profile = tmp_path / "p.toml"
    profile.write_text(fuzz.PROFILE)
    case = fuzz.make_case(0, SEED, tmp_path)
    import passkit.core.renderer as renderer

    def boom(*args, **kwargs):
        raise ZeroDivisionError("planted")

    monkeypatch.setattr(renderer.Session, "scene_at", boom)
    outcome = fuzz.run_case(case, str(profile), tmp_path / "out")
    assert outcome.status == "crash" and "planted" in outcome.detail
