"""``passkit matrix``: the file format, cells, FLIP comparison, references along profiles, the run and its backends."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest
from matrices import EXPECT_MRT_REFUSED, ROOT, SAMPLE_STAGES, small_stage, write_matrix

from passkit.cli import main
from passkit.core.output import image
from passkit.core.registry import build_registry
from passkit.errors import PasskitError
from passkit.matrix import compare, references
from passkit.matrix.cells import expand, parse_shard, select, shard
from passkit.matrix.spec import Tolerance, load_matrix


def outcomes(run_dir: Path) -> dict[str, str]:
    return {c["id"]: c["outcome"] for c in json.loads((run_dir / "results.json").read_text())["cells"]}


def cells_of(run_dir: Path) -> dict[str, dict]:
    return {c["id"]: c for c in json.loads((run_dir / "results.json").read_text())["cells"]}


def run(matrix: Path, out: Path, *args, workers: int = 0) -> int:
    return main(["matrix", "run", str(matrix), "--out", str(out), "--workers", str(workers), *map(str, args)])


def one_error_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("passkit: error: "), err
    return err[0]


# --------------------------------------------------------------------------- the file


@pytest.mark.parametrize(
    ("body", "named"),
    [
        ('[matrix]\nscenes = ["a.usda"]\nprofiles = ["iphone4s"]\ncolour = 1\n', "matrix.colour"),
        ('[matrix]\nscenes = ["a.usda"]\nprofiles = ["iphone4s"]\n[extra]\n', "'extra'"),
        ('[matrix]\nscenes = ["nothing/*.usda"]\nprofiles = ["iphone4s"]\n', "matrix.scenes[0]"),
        ('[matrix]\nscenes = ["a.usda"]\nprofiles = ["iphone9"]\n', "matrix.profiles[0]"),
        ('[matrix]\nscenes = ["a.usda"]\nprofiles = ["iphone4s"]\npipelines = ["lpp", "nope"]\n', "matrix.pipelines[1]"),
        ('[matrix]\nscenes = ["a.usda"]\nprofiles = ["iphone4s"]\n[variants]\nx = { "csm.enabled" = false }\n', "variants.x.csm.enabled"),
        ('[matrix]\nscenes = ["a.usda"]\nprofiles = ["iphone4s"]\n[variants]\nx = { "post.exposure" = "bright" }\n', "variants.x"),
        ('[matrix]\nscenes = ["a.usda"]\nprofiles = ["iphone4s"]\n[tolerance]\nflip_mean = 2\n', "tolerance.flip_mean"),
        ('[matrix]\nscenes = ["a.usda"]\nprofiles = ["iphone4s"]\n[[tolerance.override]]\nprofile = "ipad*"\nflip_mean = 0.1\n', "tolerance.override[0]"),
        ('[matrix]\nscenes = ["a.usda"]\nprofiles = ["iphone4s"]\n[[expect]]\nprofile = "desktop"\noutcome = "refused"\n', "expect[0]"),
        ('[matrix]\nscenes = ["a.usda"]\nprofiles = ["iphone4s"]\n[[expect]]\noutcome = "new"\n', "expect[0].outcome"),
        ('[matrix]\nscenes = ["a.usda"]\nprofiles = ["iphone4s"]\nframes = [1, "first"]\n', "matrix.frames[1]"),
        ('[matrix]\nscenes = ["a.usda", "b/a.usda"]\nprofiles = ["iphone4s"]\n', "matrix.scenes[1]"),
        ('[matrix]\nscenes = ["a.usda"]\nprofiles = ["bad.toml"]\n', "matrix.profiles[0]"),
        ('[matrix]\nprofiles = ["iphone4s"]\n', "matrix.scenes"),
        ("[matrix\n", "malformed TOML"),
    ],
)
def test_bad_matrix_file_exits_2_naming_file_and_key(tmp_path, capsys, body, named):
    (tmp_path / "bad.toml").write_text('inherits = "iphone4s"\n[settings]\n"post.bloom" = true\n')
    path = tmp_path / "m.toml"
    path.write_text(body)
    assert run(path, tmp_path / "out") == 2
    line = one_error_line(capsys)
    assert str(path) in line and named in line
    assert not (tmp_path / "out").exists()


def test_cells_ids_order_shards_and_selection(tmp_path):
    for name in ("b.usda", "a.usda"):
        (tmp_path / name).write_text("#usda 1.0\n")
    path = tmp_path / "m.toml"
    path.write_text('[matrix]\nscenes = ["*.usda"]\nprofiles = ["iphone4s", "desktop"]\npipelines = ["lpp", "forward"]\nframes = ["default", 12, 12.5]\n[variants]\ndefault = {}\nnoshadow = { "csm.enable" = false }\n')
    registry = build_registry()
    cells = expand(load_matrix(path, registry), registry, {"post.exposure": "0.5"})
    assert len(cells) == 2 * 2 * 2 * 2 * 3
    assert [c.id for c in cells[:4]] == ["a/iphone4s/lpp/default/default", "a/iphone4s/lpp/default/12", "a/iphone4s/lpp/default/12.5", "a/iphone4s/lpp/noshadow/default"]
    assert cells[3].settings == {"csm.enable": False, "post.exposure": "0.5"}  # --set after the variant
    assert [c.index for c in cells] == list(range(len(cells)))
    halves = shard(cells, *parse_shard("1/2")) + shard(cells, *parse_shard("2/2"))
    assert sorted(c.id for c in halves) == sorted(c.id for c in cells) and len(halves) == len(cells)
    assert [c.id for c in shard(cells, 2, 3)] == [c.id for c in cells[1::3]]
    assert {c.profile.name for c in select(cells, ["*/desktop/*/noshadow/*"])} == {"desktop"}
    for bad in ("0/2", "3/2", "1", "a/b"):
        with pytest.raises(PasskitError, match="--shard"):
            parse_shard(bad)
    with pytest.raises(PasskitError, match="--set: unknown setting"):
        expand(load_matrix(path, registry), registry, {"post.exposur": "1"})


# --------------------------------------------------------------------------- comparison


def test_flip_of_an_image_against_itself_is_zero():
    rng = np.random.default_rng(1)
    a = rng.random((24, 32, 3)).astype(np.float32)
    assert compare.flip_map(a, a).max() == 0.0


def test_identical_images_skip_flip(monkeypatch):
    pixels = np.full((8, 8, 3), 90, np.uint8)
    monkeypatch.setattr(compare, "flip_map", lambda *a: pytest.fail("FLIP evaluated on identical images"))
    cmp = compare.compare(pixels, pixels.copy(), Tolerance())
    assert cmp.identical and cmp.flip_mean == cmp.flip_p99 == cmp.abs_fraction == 0.0


def test_absolute_threshold_and_fraction_hand_derived():
    ref = np.full((10, 10, 3), 100, np.uint8)
    res = ref.copy()
    res[0, :, 1] += 13  # 10 pixels 13/255 = 0.051 off in one channel: beyond 0.05
    res[1, :, 2] += 12  # 10 pixels 12/255 = 0.047 off: within it
    cmp = compare.compare(res, ref, Tolerance(abs_threshold=0.05))
    assert cmp.abs_fraction == pytest.approx(0.10)
    assert "10.00% of pixels" in cmp.verdict(Tolerance(abs_threshold=0.05, abs_fraction=0.05, flip_mean=1, flip_p99=1))
    assert cmp.verdict(Tolerance(abs_threshold=0.05, abs_fraction=0.10, flip_mean=1, flip_p99=1)) == ""
    assert 0 < cmp.flip_mean <= cmp.flip_p99 <= 1


def test_flip_grows_with_the_difference():
    rng = np.random.default_rng(2)
    ref = (rng.random((32, 32, 3)) * 0.5).astype(np.float32)
    small = compare.compare(ref * 1.05, ref, Tolerance())
    large = compare.compare(ref * 1.6, ref, Tolerance())
    assert 0 < small.flip_mean < large.flip_mean
    assert compare.heatmap(large).shape == (32, 32, 3) and compare.difference(large).max() <= 1


def test_bad_comparison_input_is_an_error_not_an_exit():
    with pytest.raises(PasskitError, match="reference is 4x4"):
        compare.compare(np.zeros((4, 5, 3), np.uint8), np.zeros((4, 4, 3), np.uint8), Tolerance())
    with pytest.raises(PasskitError, match="expected an RGB image"):
        compare.compare(np.zeros((4, 4), np.uint8), np.zeros((4, 4, 3), np.uint8), Tolerance())
    with pytest.raises(PasskitError, match="NaN"):
        compare.compare(np.full((4, 4, 3), np.nan, np.float32), np.zeros((4, 4, 3), np.uint8), Tolerance())


# --------------------------------------------------------------------------- references along profiles


def _lineage_matrix(tmp_path: Path) -> list:
    """Cells of one scene under desktop, child (inherits desktop), grandchild (inherits child), big (other size)."""
    (tmp_path / "child.toml").write_text('name = "child"\ninherits = "desktop"\n[resolution]\nbackbuffer = [40, 30]\ninternal = [40, 30]\n')
    (tmp_path / "grandchild.toml").write_text('name = "grandchild"\ninherits = "child.toml"\n')
    (tmp_path / "big.toml").write_text('name = "big"\ninherits = "child.toml"\n[resolution]\nbackbuffer = [80, 60]\ninternal = [80, 60]\n')
    path = tmp_path / "m.toml"
    path.write_text('[matrix]\nscenes = ["s.usda"]\nprofiles = ["child.toml", "grandchild.toml", "big.toml"]\npipelines = ["forward"]\n')
    registry = build_registry()
    return expand(load_matrix(path, registry), registry)


def _png(path: Path, value: int, size=(40, 30)) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    image.write_display(str(path), np.full((size[1], size[0], 3), value, np.uint8), {})
    return path


def test_reference_inherits_along_same_size_ancestors(tmp_path):
    child, grandchild, big = _lineage_matrix(tmp_path)
    root = tmp_path / "references"
    assert references.candidates(grandchild) == ["grandchild", "child"]  # desktop is 480x320: skipped
    assert references.candidates(big) == ["big"]  # its ancestors render 40x30, it 80x60
    assert references.lookup(root, grandchild) == (None, None)
    ref = _png(references.reference_path(root, "child", child.key), 100)
    assert references.lookup(root, grandchild) == (ref, "child")
    own = _png(references.reference_path(root, "grandchild", child.key), 101)
    assert references.lookup(root, grandchild) == (own, "grandchild")
    stale = _png(root / "child" / "gone" / "forward" / "default" / "default.png", 1)
    assert references.unused(root, [child, grandchild, big]) == [stale]


def test_accept_stores_only_what_its_ancestor_does_not_already_hold(tmp_path):
    child, grandchild, big = _lineage_matrix(tmp_path)
    root = tmp_path / "references"
    run = tmp_path / "run"
    picked = [references.Candidate(c, _png(run / f"{c.profile.name}.png", 100, c.size)) for c in (grandchild, child, big)]
    lines = references.accept(root, picked)
    assert references.reference_path(root, "child", child.key).is_file()
    assert not references.reference_path(root, "grandchild", child.key).exists()  # agrees with child's
    assert references.reference_path(root, "big", child.key).is_file()  # no same-size ancestor
    assert any("agrees with child's reference" in ln for ln in lines)
    different = references.Candidate(grandchild, _png(run / "grandchild_dark.png", 30))
    references.accept(root, [different])
    assert references.lookup(root, grandchild)[1] == "grandchild"


def test_promote_moves_a_reference_up_when_every_descendant_agrees(tmp_path):
    child, grandchild, _ = _lineage_matrix(tmp_path)
    root = tmp_path / "references"
    own = _png(references.reference_path(root, "grandchild", child.key), 100)
    run = [references.Candidate(grandchild, _png(tmp_path / "g.png", 100)), references.Candidate(child, _png(tmp_path / "c.png", 40))]
    assert references.promote(root, run) == []  # child's image disagrees: nothing moves
    run[1] = references.Candidate(child, _png(tmp_path / "c2.png", 100))
    lines = references.promote(root, run)
    assert not own.exists() and references.lookup(root, grandchild)[1] == "child"
    assert lines and "moved grandchild's reference up to child" in lines[0]


# --------------------------------------------------------------------------- running the matrix


@pytest.fixture
def sample(tmp_path, with_testplugin, monkeypatch, testplugin_path) -> Path:
    """The sample stages (64x48) x iphone4s, iphone4, desktop, iphone4s_ios7 x lpp, testplugin.mrt_demo."""
    monkeypatch.setenv("PYTHONPATH", str(testplugin_path))  # for spawned workers
    return write_matrix(tmp_path / "m")


@pytest.mark.gl
@pytest.mark.slow
def test_sample_matrix_new_accept_pass_then_fail_on_exposure(sample, tmp_path, capsys):
    out = tmp_path / "run"
    assert run(sample, out, workers=2) == 1
    first = cells_of(out)
    assert len(first) == len(SAMPLE_STAGES) * 4 * 2
    for cid, cell in first.items():
        if cell["pipeline"] == "testplugin.mrt_demo" and cell["profile"] != "desktop":
            assert (cell["outcome"], cell["capability"], cell["expected"]) == ("refused", "max_draw_buffers", True), cid
        else:
            assert (cell["outcome"], cell["expected"]) == ("new", False), cid
            assert (out / cell["image"]).is_file() and cell["size"] == [64, 48]
    for name in ("results.json", "junit.xml", "report.html"):
        assert (out / name).is_file()

    assert main(["matrix", "accept", str(out)]) == 0
    accepted = capsys.readouterr().out
    assert "iphone4s_ios7/lpp/default/default: agrees with iphone4s's reference" in accepted
    assert not (sample.parent / "references" / "iphone4s_ios7").exists()  # inherited, not copied

    again = tmp_path / "again"
    assert run(sample, again, workers=2) == 0
    second = cells_of(again)
    assert {c["outcome"] for c in second.values()} == {"pass", "refused"}
    ios7 = [c for c in second.values() if c["profile"] == "iphone4s_ios7" and c["outcome"] == "pass"]
    assert len(ios7) == len(SAMPLE_STAGES) and {c["reference_profile"] for c in ios7} == {"iphone4s"}
    assert all(c["flip_mean"] == 0.0 for c in second.values() if c["outcome"] == "pass")

    brighter = tmp_path / "brighter"
    assert run(sample, brighter, "--set", "post.exposure=1", workers=2) == 1
    third = cells_of(brighter)
    for cid, cell in third.items():
        if cell["pipeline"] == "lpp":  # post-processed: exposure shows
            assert cell["outcome"] == "fail" and cell["flip_mean"] > 0.05, cid
            assert (brighter / cell["heatmap"]).is_file() and (brighter / cell["diff"]).is_file()
            assert "FLIP mean" in cell["message"]
        else:  # the test plugin's pipeline has no post pass: exposure does not touch it
            assert cell["outcome"] in ("pass", "refused"), cid
    summary = json.loads((brighter / "results.json").read_text())["summary"]
    lpp_cells = len(SAMPLE_STAGES) * 4  # every stage under the four profiles
    assert summary["outcomes"]["fail"] == lpp_cells and summary["unexpected"] == lpp_cells


@pytest.mark.slow
def test_agreement_record_spares_flip_on_the_same_pixels(tmp_path, monkeypatch, gl):
    """ipad2 inherits iphone4s's reference (close, not identical): accept records the agreement,
    and a later run with the same pixels passes on it without evaluating FLIP."""
    stage = ROOT / "stages" / "basic.usda"  # 480x320: at that size ipad2's 360x267 internal image is within FLIP 0.005
    path = tmp_path / "m.toml"
    path.write_text(f'[matrix]\nscenes = ["{stage}"]\nprofiles = ["iphone4s", "ipad2"]\npipelines = ["forward"]\n')
    assert run(path, tmp_path / "first") == 1
    assert main(["matrix", "accept", str(tmp_path / "first")]) == 0
    record_path = references.agreement_path(tmp_path / "references", "ipad2", "basic/forward/default/default")
    record = json.loads(record_path.read_text())
    assert record["reference_profile"] == "iphone4s" and 0 < record["flip_mean"] <= Tolerance().flip_mean
    assert not references.reference_path(tmp_path / "references", "ipad2", "basic/forward/default/default").exists()
    monkeypatch.setattr(compare, "flip_map", lambda *a: pytest.fail("FLIP evaluated although the pixels were recorded"))
    assert run(path, tmp_path / "second") == 0
    cell = cells_of(tmp_path / "second")["basic/ipad2/forward/default/default"]
    assert (cell["reference_profile"], cell["flip_mean"]) == ("iphone4s", record["flip_mean"])
    tighter = path.read_text() + f"[tolerance]\nflip_mean = {record['flip_mean'] / 2}\n"
    path.write_text(tighter)  # a stricter bound than at accept time compares afresh
    monkeypatch.undo()
    assert run(path, tmp_path / "third") == 1
    assert cells_of(tmp_path / "third")["basic/ipad2/forward/default/default"]["outcome"] == "fail"


@pytest.mark.gl
def test_refusal_that_appears_or_stops_is_a_change(tmp_path, with_testplugin):
    stage = small_stage(ROOT / "stages" / "basic.usda", tmp_path / "s")
    path = tmp_path / "m.toml"
    body = f'[matrix]\nscenes = ["{stage}"]\nprofiles = ["iphone4s", "desktop"]\npipelines = ["testplugin.mrt_demo"]\n'
    path.write_text(body)  # no expectation: iphone4s's refusal is unexpected
    assert run(path, tmp_path / "a") == 1
    changes = {c["id"]: c["change"] for c in json.loads((tmp_path / "a" / "results.json").read_text())["summary"]["changes"]}
    assert changes["basic/iphone4s/testplugin.mrt_demo/default/default"] == "refused (max_draw_buffers), expected pass"
    path.write_text(body + '[[expect]]\npipeline = "testplugin.*"\noutcome = "refused"\ncapability = "max_draw_buffers"\n')
    assert run(path, tmp_path / "b") == 1  # desktop's refusal was expected and did not happen
    cell = cells_of(tmp_path / "b")["basic/desktop/testplugin.mrt_demo/default/default"]
    assert (cell["outcome"], cell["expected"], cell["expected_outcome"]) == ("new", False, "refused (max_draw_buffers)")


@pytest.mark.gl
def test_missing_scene_and_corrupt_reference_are_error_cells(tmp_path, capsys):
    stage = small_stage(ROOT / "stages" / "basic.usda", tmp_path / "s")
    path = tmp_path / "m.toml"
    path.write_text(f'[matrix]\nscenes = ["{stage}", "s/gone.usda"]\nprofiles = ["iphone4s"]\npipelines = ["forward"]\n')
    corrupt = tmp_path / "references" / "iphone4s" / "basic" / "forward" / "default" / "default.png"
    corrupt.parent.mkdir(parents=True)
    corrupt.write_bytes(b"\x89PNG\r\n\x1a\n not really")
    assert run(path, tmp_path / "run") == 1
    cells = cells_of(tmp_path / "run")
    gone = cells["gone/iphone4s/forward/default/default"]
    assert gone["outcome"] == "error" and str(tmp_path / "s" / "gone.usda") in gone["message"]
    basic = cells["basic/iphone4s/forward/default/default"]
    assert basic["outcome"] == "error" and str(corrupt) in basic["message"] and "cannot read image" in basic["message"]
    assert basic["image"] is not None  # the render itself succeeded and is kept


@pytest.mark.gl
def test_rerun_marks_a_cell_whose_renders_differ_flaky(tmp_path, monkeypatch):
    from passkit.matrix.worker import CellRenderer

    stage = small_stage(ROOT / "stages" / "basic.usda", tmp_path / "s")
    path = tmp_path / "m.toml"
    path.write_text(f'[matrix]\nscenes = ["{stage}"]\nprofiles = ["iphone4s"]\npipelines = ["forward"]\n')
    assert run(path, tmp_path / "steady", "--rerun", 2) == 1
    assert outcomes(tmp_path / "steady") == {"basic/iphone4s/forward/default/default": "new"}
    real, calls = CellRenderer._draw, []

    def drifting(self, task):
        pixels = real(self, task)
        calls.append(1)
        if len(calls) == 3:
            pixels = pixels.copy()
            pixels[0, 0] ^= 1
        return pixels

    monkeypatch.setattr(CellRenderer, "_draw", drifting)
    assert run(path, tmp_path / "drift", "--rerun", 2) == 1
    cell = cells_of(tmp_path / "drift")["basic/iphone4s/forward/default/default"]
    assert cell["outcome"] == "flaky" and "render 3 of 3 differs from the first: 1 pixels" in cell["message"]


@pytest.mark.gl
def test_interrupted_run_keeps_its_cells_and_resume_finishes(tmp_path, monkeypatch, capsys):
    from passkit.matrix import runner
    from passkit.matrix.worker import CellRenderer

    stage = small_stage(ROOT / "stages" / "basic.usda", tmp_path / "s")
    path = tmp_path / "m.toml"
    path.write_text(f'[matrix]\nscenes = ["{stage}"]\nprofiles = ["iphone4s", "desktop"]\npipelines = ["forward", "lpp"]\n')
    out = tmp_path / "run"
    real, rendered = CellRenderer.run, []

    def stop_after_two(self, task):
        if len(rendered) == 2:
            raise KeyboardInterrupt
        rendered.append(task.id)
        return real(self, task)

    monkeypatch.setattr(CellRenderer, "run", stop_after_two)
    with pytest.raises(KeyboardInterrupt):
        runner.run(path, runner.RunOptions(out=out, workers=0))
    partial = json.loads((out / "results.json").read_text())
    assert partial["summary"]["complete"] is False and len(partial["cells"]) == 2
    monkeypatch.setattr(CellRenderer, "run", lambda self, task: (rendered.append(task.id), real(self, task))[1])
    assert main(["matrix", "run", str(path), "--resume", str(out), "--workers", "0"]) == 1  # all new
    assert len(rendered) == 4 and len(set(rendered)) == 4  # the two finished cells were not rendered again
    assert len(outcomes(out)) == 4
    assert main(["matrix", "run", str(path), "--resume", str(out), "--workers", "0", "--set", "post.exposure=1"]) == 2
    assert "--resume" in one_error_line(capsys)


# --------------------------------------------------------------------------- backends agree


@pytest.fixture
def accepted_small(tmp_path, with_testplugin, monkeypatch, testplugin_path):
    """Two sample stages x iphone4s, desktop x lpp, mrt, references accepted from a serial run."""
    monkeypatch.setenv("PYTHONPATH", str(testplugin_path))  # for spawned workers
    stages = [ROOT / "stages" / "basic.usda", ROOT / "stages" / "sh_demo.usda"]
    path = write_matrix(tmp_path / "m", stages=stages, profiles=("iphone4s", "desktop"), extra=EXPECT_MRT_REFUSED)
    first = tmp_path / "first"
    assert run(path, first) == 1
    assert main(["matrix", "accept", str(first)]) == 0
    return path


def _same_images(a: Path, b: Path) -> None:
    ca, cb = cells_of(a), cells_of(b)
    for cid, cell in ca.items():
        if cell["image"]:
            pa = image.decode_8bit((a / cell["image"]).read_bytes(), cid)
            pb = image.decode_8bit((b / cb[cid]["image"]).read_bytes(), cid)
            assert np.array_equal(pa, pb), cid


@pytest.mark.gl
@pytest.mark.slow
def test_serial_workers_and_merged_shards_agree(accepted_small, tmp_path):
    serial, pool = tmp_path / "serial", tmp_path / "pool"
    assert run(accepted_small, serial) == 0
    assert main(["matrix", "run", str(accepted_small), "--out", str(pool), "--workers", "2"]) == 0
    assert json.loads((pool / "results.json").read_text())["summary"]["workers"] == 2
    assert outcomes(pool) == outcomes(serial)
    _same_images(serial, pool)
    s1, s2, merged = tmp_path / "s1", tmp_path / "s2", tmp_path / "merged"
    assert run(accepted_small, s1, "--shard", "1/2") == 0
    assert run(accepted_small, s2, "--shard", "2/2") == 0
    assert len(outcomes(s1)) == len(outcomes(s2)) == 4
    assert main(["matrix", "report", str(s1), str(s2), "--out", str(merged)]) == 0
    assert list(outcomes(merged)) == list(outcomes(serial))  # merged back in matrix order
    assert outcomes(merged) == outcomes(serial)
    for cell in cells_of(merged).values():
        if cell["image"]:
            assert (merged / cell["image"]).is_file()


@pytest.fixture
def dask_cluster(tmp_path, cli_env):
    """A dask scheduler and two single-threaded worker processes on 127.0.0.1, started here."""
    import subprocess
    import sys
    import time

    import distributed  # the test extra installs it
    scheduler_file = tmp_path / "scheduler.json"
    procs = [subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard", "--scheduler-file", str(scheduler_file)], env=cli_env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        deadline = time.monotonic() + 300  # a bound for a hang, not a speed
        address = None
        while address is None:  # the file appears before it is whole
            assert time.monotonic() < deadline and procs[0].poll() is None, "the dask scheduler wrote no scheduler file"
            try:
                address = json.loads(scheduler_file.read_text())["address"]
            except (FileNotFoundError, json.JSONDecodeError, KeyError):
                time.sleep(0.1)
        for _ in range(2):
            procs.append(subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker", address, "--no-nanny", "--nthreads", "1", "--no-dashboard"], env=cli_env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        with distributed.Client(address, timeout=300) as client:
            client.wait_for_workers(2, timeout=300)
        yield address
    finally:
        for proc in reversed(procs):
            proc.kill()  # nothing of theirs outlives the test
        for proc in procs:
            proc.wait(timeout=30)


@pytest.mark.gl
@pytest.mark.slow
def test_dask_cluster_gives_the_serial_outcomes(accepted_small, tmp_path, dask_cluster):
    serial, remote = tmp_path / "serial", tmp_path / "remote"
    assert run(accepted_small, serial) == 0
    assert main(["matrix", "run", str(accepted_small), "--out", str(remote), "--scheduler", dask_cluster]) == 0
    summary = json.loads((remote / "results.json").read_text())["summary"]
    assert (summary["backend"], summary["workers"]) == ("dask", 2)
    assert outcomes(remote) == outcomes(serial)
    _same_images(serial, remote)


def test_scene_bundle_carries_its_dependencies(tmp_path, gl):
    """No shared file system: a scene travels with its layers and textures and renders the same from the bundle."""
    from passkit.core.capture import capture
    from passkit.matrix.distributed import _unpack, pack_scene

    scene = ROOT / "tests" / "data" / "mini_car_kit" / "assets" / "vehicles" / "formula" / "asset" / "formulaFullAsset.usda"
    inner, data = pack_scene(str(scene))
    folder = Path(_unpack(data))
    assert (folder / "textures" / "global-colors" / "red.jpg").is_file() and (folder / "materials" / "red.usda").is_file()
    here = capture(str(scene), profile="desktop", pipeline="forward")
    there = capture(str(folder / inner), profile="desktop", pipeline="forward")
    assert here.image.max() > 0.1 and np.array_equal(here.image, there.image)
    with pytest.raises(PasskitError, match="no such file"):
        pack_scene(str(tmp_path / "gone.usda"))


def test_unreachable_scheduler_is_one_line(tmp_path, capsys, monkeypatch):
    from passkit.matrix import distributed

    monkeypatch.setattr(distributed, "CONNECT_TIMEOUT", 2)
    stage = small_stage(ROOT / "stages" / "basic.usda", tmp_path / "s")
    path = tmp_path / "m.toml"
    path.write_text(f'[matrix]\nscenes = ["{stage}"]\nprofiles = ["iphone4s"]\n')
    assert main(["matrix", "run", str(path), "--out", str(tmp_path / "o"), "--scheduler", "tcp://127.0.0.1:9"]) == 2
    assert "--scheduler tcp://127.0.0.1:9: cannot connect" in one_error_line(capsys)


@pytest.mark.gl
def test_unused_references_are_listed(tmp_path, capsys):
    stage = small_stage(ROOT / "stages" / "basic.usda", tmp_path / "s")
    path = tmp_path / "m.toml"
    path.write_text(f'[matrix]\nscenes = ["{stage}"]\nprofiles = ["iphone4s"]\npipelines = ["forward"]\n')
    stale = _png(tmp_path / "references" / "iphone4s" / "old_scene" / "forward" / "default" / "default.png", 3)
    run(path, tmp_path / "run")
    assert "1 reference file no cell uses" in capsys.readouterr().err
    summary = json.loads((tmp_path / "run" / "results.json").read_text())["summary"]
    assert summary["unused_references"] == [Path(os.path.relpath(stale, tmp_path / "run")).as_posix()]


@pytest.mark.gl
@pytest.mark.slow
def test_sigterm_stops_the_run_keeping_finished_cells(tmp_path, cli_env):
    """A farm's SIGTERM: exit 143 with one line, the finished cells recorded, --resume completes the run."""
    import signal
    import subprocess
    import sys
    import time

    path = write_matrix(tmp_path / "m", profiles=("iphone4s", "desktop"), pipelines=("lpp", "forward"), extra="")
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "passkit", "matrix", "run", str(path), "--out", str(out), "--workers", "2"]
    proc = subprocess.Popen(cmd, env=cli_env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 600  # a bound for a hang: the signal goes once a cell is recorded
    while not list((out / "cells").rglob("*.json")):
        assert proc.poll() is None and time.monotonic() < deadline, "the run recorded no cell"
        time.sleep(0.05)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 143, err
    assert err.strip().splitlines()[-1].startswith("passkit: error: matrix run terminated") and "--resume" in err
    partial = json.loads((out / "results.json").read_text())
    assert partial["summary"]["complete"] is False and 1 <= len(partial["cells"]) < len(SAMPLE_STAGES) * 4
    import re

    kept = int(re.search(r"keeps the (\d+) finished cells", err).group(1))  # the line says how far it got
    assert 1 <= kept <= len(list((out / "cells").rglob("*.json")))
    done = subprocess.run([*cmd[:-4], "--resume", str(out), "--workers", "2"], env=cli_env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 1, done.stderr  # finished: every cell new
    assert len(outcomes(out)) == len(SAMPLE_STAGES) * 4 and set(outcomes(out).values()) == {"new"}
