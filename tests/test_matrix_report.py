"""The matrix report (passkit.matrix.report): report.html in a real headless Chromium, junit.xml, results.json.

The browser is Debian's ``chromium`` driven by playwright (``.ci/run`` installs
it; playwright's own browser download is never used). One browser per module;
every test opens the report as ``file://`` in a fresh context and checks that
the page raised no script error. A screenshot of the page with the failing
cell's panel open is kept under the test's tmp_path, and copied into the
folder ``$PASSKIT_ARTIFACTS`` names, when it is set (``keep_artifact``; it and the
``browser`` fixture are in conftest.py, shared with the viewer's test).
"""

from __future__ import annotations

import json
import re
import shutil
import xml.etree.ElementTree as ET
from pathlib import Path
from urllib.parse import quote

import numpy as np
import pytest

from conftest import keep_artifact
from marking import renders

from passkit.core.output.image import write_display
from passkit.errors import PasskitError
from passkit.matrix.report import load_results, render_html, write_junit, write_report
from passkit.matrix.results import CellResult, summarize

SCRIPT_SCENE = "<script>alert(1)</script>"
NASTY = "shader 'lpp.light' failed: a & b \"quoted\" <tag> \x1b[1m and a long tail of compiler log"
FAIL_DIR = "cells/basic/sp ace#\u00e9%"  # a folder name the URLs must quote
SIZE = (24, 16)


def _cell(scene: str, profile: str, pipeline: str, variant: str, frame: str, outcome: str, **kw) -> CellResult:
    kw.setdefault("expected", outcome == kw.get("expected_outcome", "pass"))
    return CellResult(id=f"{scene}/{profile}/{pipeline}/{variant}/{frame}", scene=scene, scene_path=f"stages/{scene}.usda",
                      profile=profile, pipeline=pipeline, variant=variant, frame=frame, outcome=outcome, **kw)


def _cells() -> list[CellResult]:
    ref = "references/basic/iphone4s/lpp/default/default.png"
    return [
        _cell("basic", "iphone4s", "lpp", "default", "default", "pass", ms=12.3, reference=ref, reference_profile="iphone4s",
              image="cells/basic/pass.png", flip_mean=0.001, flip_p99=0.01, abs_fraction=0.0, size=list(SIZE)),
        _cell("basic", "iphone4s", "forward", "default", "default", "fail", ms=15.0, message="FLIP mean 0.08 > 0.02",
              reference=f"{FAIL_DIR}/reference.png", reference_profile="iphone4s", image=f"{FAIL_DIR}/result.png",
              heatmap=f"{FAIL_DIR}/heatmap.png", diff=f"{FAIL_DIR}/diff.png", flip_mean=0.08, flip_p99=0.6, abs_fraction=0.04,
              size=list(SIZE), settings={"csm.cascades": 2}),
        _cell("basic", "ipad2", "lpp", "default", "default", "pass", ms=20.0, reference=ref, reference_profile="iphone4s",
              image="cells/basic/pass.png", flip_mean=0.002, flip_p99=0.02, abs_fraction=0.0),
        _cell("basic", "desktop", "lpp", "default", "default", "new", ms=9.0, image="cells/basic/never-written.png",
              message="no reference"),
        _cell("basic", "iphone4s", "lpp", "shadows=off", "12", "flaky", ms=11.0, message="2 of 3 renders differ"),
        _cell("basic", "ipad2", "lpp", "shadows=off", "12", "refused", expected_outcome="refused", capability="max_draw_buffers",
              message="pass 'lpp.gbuffer': needs capability 'max_draw_buffers' (3 targets), which profile 'ipad2' does not have"),
        _cell("basic", "desktop", "lpp", "shadows=off", "12", "error", ms=3.0, message=NASTY),
        _cell(SCRIPT_SCENE, "iphone4s", "lpp", "default", "default", "refused", capability="float_textures",
              message="pass 'post.bloom': needs capability 'float_textures'"),
        _cell(SCRIPT_SCENE, "desktop", "lpp", "default", "default", "pass", ms=7.5, flip_mean=0.0, flip_p99=0.0, abs_fraction=0.0),
    ]


def _png(run_dir: Path, rel: str, rgb: np.ndarray) -> None:
    (run_dir / rel).parent.mkdir(parents=True, exist_ok=True)
    write_display(str(run_dir / rel), rgb, {})


def _images(run_dir: Path) -> None:
    """A gradient reference, the result with a red square, their FLIP-like heatmap and difference."""
    w, h = SIZE
    x = np.linspace(0.0, 1.0, w)[None, :, None]
    y = np.linspace(0.0, 1.0, h)[:, None, None]
    reference = np.concatenate([np.broadcast_to(x, (h, w, 1)), np.broadcast_to(y, (h, w, 1)), np.full((h, w, 1), 0.4)], axis=2)
    result = reference.copy()
    result[4:10, 8:16] = (1.0, 0.1, 0.1)
    diff = np.abs(result - reference)
    heat = np.zeros_like(reference)
    heat[..., 0] = diff.max(axis=2)
    heat[..., 2] = 0.3
    for rel, rgb in (("reference", reference), ("result", result), ("heatmap", heat), ("diff", diff)):
        _png(run_dir, f"{FAIL_DIR}/{rel}.png", rgb)
    _png(run_dir, "references/basic/iphone4s/lpp/default/default.png", reference)
    _png(run_dir, "cells/basic/pass.png", reference)


@pytest.fixture(scope="module")
@renders
def run(tmp_path_factory):
    """(run folder with report.html and junit.xml, cells, summary)."""
    run_dir = tmp_path_factory.mktemp("matrix-run")
    _images(run_dir)
    cells = _cells()
    summary = summarize(cells, wall_s=1.5, workers=2)
    write_report(run_dir, cells, summary, title="matrix <smoke> & more")
    write_junit(run_dir / "junit.xml", cells, summary, name="matrix.smoke")
    return run_dir, cells, summary


class Page:
    """The report opened in a fresh browser context, recording requests, dialogs and script errors."""

    def __init__(self, browser, report: Path):
        self.context = browser.new_context(viewport={"width": 1280, "height": 760})
        self.page = self.context.new_page()
        self.requests: list[str] = []
        self.dialogs: list[str] = []
        self.errors: list[str] = []
        self.page.on("request", lambda r: self.requests.append(r.url))
        self.page.on("dialog", lambda d: (self.dialogs.append(d.message), d.dismiss()))
        self.page.on("pageerror", lambda e: self.errors.append(str(e)))
        self.page.goto(report.as_uri())

    def cell(self, cell_id: str):
        return self.page.locator(f'[data-cell="{cell_id}"]')

    def stack_images(self) -> list[dict]:
        """Every image of the detail panel once loaded or failed: src, natural width, shown."""
        self.page.wait_for_function("[...document.querySelectorAll('#d-stack img')].every(i => i.complete)")
        return self.page.eval_on_selector_all("#d-stack img", "imgs => imgs.map(i => ({src: i.getAttribute('src'), "
                                              "view: i.dataset.view, width: i.naturalWidth, shown: !i.hidden, "
                                              "css: i.getBoundingClientRect().width, rendering: getComputedStyle(i).imageRendering}))")

    def shown_view(self) -> str:
        return self.page.eval_on_selector_all("#d-stack > *", "nodes => nodes.filter(n => !n.hidden).map(n => n.dataset.view).join()")

    def close(self) -> None:
        self.context.close()
        assert self.errors == [], self.errors
        assert [url for url in self.requests if not url.startswith("file://")] == []


@pytest.fixture
def report(browser, run):
    page = Page(browser, run[0] / "report.html")
    yield page
    page.close()


def _id(cells, outcome: str) -> str:
    return next(c.id for c in cells if c.outcome == outcome)


# --------------------------------------------------------------------------- in the browser


def test_every_cell_is_one_element_with_its_outcome(report, run):
    _, cells, _ = run
    found = report.page.eval_on_selector_all("[data-cell]", "els => els.map(e => [e.dataset.cell, e.dataset.outcome, e.textContent])")
    assert len(found) == len(cells)
    assert {cid: outcome for cid, outcome, _ in found} == {c.id: c.outcome for c in cells}
    text = {cid: t for cid, _, t in found}
    for c in cells:
        assert c.outcome in text[c.id]  # the outcome in words, not only a colour
        assert ("unexpected" in text[c.id]) == (not c.expected)
    assert "max_draw_buffers" in text[_id(cells, "refused")] and "12.3 ms" in text[cells[0].id]
    assert "ref: iphone4s" in text[cells[2].id] and "ref:" not in text[cells[0].id]  # only where it differs from the profile
    error = report.cell(_id(cells, "error")).locator(".msg")
    assert error.get_attribute("title") == NASTY and error.inner_text().endswith("\u2026")
    # the grid: rows in first-appearance order, a dash where the matrix has no cell
    assert report.page.locator("tr.scene th").all_inner_texts() == ["basic", SCRIPT_SCENE]
    assert report.page.locator("th.pipe").all_inner_texts() == ["lpp", "forward", "lpp", "lpp"]
    assert report.page.locator("td.none").count() == 4 * 3 - len(cells)


def test_no_script_injection(report, run):
    page = report.page
    assert report.dialogs == []
    assert page.evaluate("document.scripts.length") == 3  # the cells' JSON, the views' JSON, the page script
    assert page.get_by_text(SCRIPT_SCENE, exact=True).first.is_visible()
    assert page.title() == "matrix <smoke> & more"
    page.locator(f'[data-cell="{_id(run[1], "error")}"]').click()
    assert page.locator("#d-fields dd", has_text="failed: a & b").inner_text().startswith("shader 'lpp.light' failed: a & b \"quoted\" <tag>")
    page.locator("button.goto", has_text=SCRIPT_SCENE).click()  # the changes list opens the refused cell
    assert page.locator("#d-id").inner_text() == f"{SCRIPT_SCENE}/iphone4s/lpp/default/default"
    assert report.dialogs == []


def test_failing_cell_panel_shows_its_images_and_flips(report, run):
    run_dir, cells, _ = run
    page = report.page
    assert page.locator("#detail").is_hidden()
    report.cell(_id(cells, "fail")).click()
    assert page.locator("#detail").is_visible()
    assert page.locator("#d-id").inner_text() == _id(cells, "fail")
    fields = dict(zip(page.locator("#d-fields dt").all_inner_texts(), page.locator("#d-fields dd").all_inner_texts()))
    assert fields["FLIP mean"] == "0.08000" and fields["FLIP p99"] == "0.6000" and fields["abs fraction"] == "0.04000"
    assert fields["reference"] == f"{FAIL_DIR}/reference.png" and fields["reference profile"] == "iphone4s"
    images = report.stack_images()
    assert [i["view"] for i in images] == ["reference", "image", "heatmap", "diff"]
    assert all(i["width"] == SIZE[0] for i in images)  # every image loaded, through the quoted URL
    assert images[0]["src"] == quote(f"{FAIL_DIR}/reference.png")
    shown = [i for i in images if i["shown"]]
    assert len(shown) == 1 and shown[0]["view"] == "image"
    assert shown[0]["rendering"] == "pixelated" and shown[0]["css"] % SIZE[0] == 0 and shown[0]["css"] > SIZE[0]
    page.keyboard.press("t")
    assert report.shown_view() == "reference" and page.locator("#d-caption").inner_text().lower() == "reference"
    page.locator("#d-flip").click()
    assert report.shown_view() == "image"
    page.keyboard.press("3")
    assert report.shown_view() == "heatmap"
    page.get_by_role("button", name="difference").click()
    assert report.shown_view() == "diff"
    page.keyboard.press("Escape")
    assert page.locator("#detail").is_hidden()
    report.cell(cells[0].id).focus()
    page.keyboard.press("Enter")  # cells are buttons: the keyboard opens them too
    assert page.locator("#d-id").inner_text() == cells[0].id
    assert report.shown_view() == "diff" or "diff" not in [i["view"] for i in report.stack_images()]


def test_absent_or_missing_images_are_not_shown(report, run):
    _, cells, _ = run
    page = report.page
    report.cell(_id(cells, "new")).click()  # its result path names a file that does not exist
    page.wait_for_selector("#d-stack .missing")
    assert page.locator("#d-stack img").count() == 0
    assert "cannot load result" in page.locator("#d-stack .missing").inner_text()
    assert page.locator("#d-views button").evaluate_all("bs => bs.map(b => b.dataset.view)") == ["image"]
    assert page.locator("#d-flip").is_hidden()  # no reference to flip with
    assert report.cell(_id(cells, "new")).locator("img.thumb").is_hidden()
    report.cell(_id(cells, "refused")).click()
    assert page.locator("#d-stack > *").count() == 0 and page.locator("#d-caption").inner_text().lower() == "no images"


def test_outcome_filters_hide_cells(report, run):
    _, cells, _ = run
    page = report.page
    boxes = page.locator("input[data-filter]")
    assert sorted(boxes.evaluate_all("bs => bs.map(b => b.dataset.filter)")) == sorted({c.outcome for c in cells})
    page.locator('input[data-filter="pass"]').uncheck()
    for c in cells:
        assert report.cell(c.id).is_hidden() == (c.outcome == "pass"), c.id
        assert report.cell(c.id).get_attribute("data-outcome") == c.outcome
    page.locator('input[data-filter="pass"]').check()
    assert all(report.cell(c.id).is_visible() for c in cells)
    page.locator("#only-unexpected").check()
    unexpected = [c.id for c in cells if not c.expected]
    assert [c.id for c in cells if report.cell(c.id).is_visible()] == unexpected
    page.keyboard.press("n")  # n / p step through the cells still shown, in page order
    assert page.locator("#d-id").inner_text() == unexpected[0]
    page.keyboard.press("n")
    assert page.locator("#d-id").inner_text() == unexpected[1]
    page.keyboard.press("p")
    page.keyboard.press("p")
    assert page.locator("#d-id").inner_text() == unexpected[-1]


def test_a_link_to_a_cell_opens_it(report, run):
    _, cells, _ = run
    page = report.page
    cell_id = _id(cells, "error")
    page.goto("about:blank")
    page.goto(f"{(run[0] / 'report.html').as_uri()}#{quote(cell_id, safe='')}")  # a fresh load
    assert page.locator("#detail").is_visible() and page.locator("#d-id").inner_text() == cell_id
    page.evaluate(f"location.hash = {json.dumps(quote(_id(cells, 'flaky'), safe=''))}")  # the same page, a new link
    page.wait_for_function(f"document.getElementById('d-id').textContent === {json.dumps(_id(cells, 'flaky'))}")
    page.locator("#d-close").click()
    assert page.locator("#detail").is_hidden() and page.evaluate("location.hash") == ""


def test_requests_stay_on_file_and_screenshot(report, run, tmp_path):
    _, cells, _ = run
    page = report.page
    report.cell(_id(cells, "fail")).click()
    report.stack_images()
    page.wait_for_load_state("networkidle")
    assert any(url.endswith(quote("/diff.png")) for url in report.requests)  # the recorder saw the images load
    assert [url for url in report.requests if not url.startswith("file://")] == []
    shot = tmp_path / "matrix_report.png"
    page.screenshot(path=str(shot), full_page=True)
    assert shot.stat().st_size > 0
    keep_artifact(shot)


# --------------------------------------------------------------------------- without a browser


def test_html_escapes_every_name_and_loads_nothing_from_outside(run):
    run_dir, cells, summary = run
    text = (run_dir / "report.html").read_text(encoding="ascii")  # pure ASCII
    assert "<script>alert" not in text and "alert(1)" in text
    assert "&lt;script&gt;alert(1)&lt;/script&gt;" in text
    assert "a &amp; b &quot;quoted&quot; &lt;tag&gt;" in text
    data = re.search(r'<script type="application/json" id="cells">(.*?)</script>', text, re.S).group(1)
    assert not set(data) & set("<>&")
    assert "\\u003cscript\\u003e" in data
    parsed = json.loads(data)
    assert [c["id"] for c in parsed] == [c.id for c in cells] and parsed[6]["message"] == NASTY
    assert re.findall(r"https?:|//[a-z]|@import|url\(", text, re.I) == []
    assert set(re.findall(r'\b(?:src|href)="([^"]*)"', text)) == {quote(c.image) for c in cells if c.image}  # the thumbnails
    # U+2028 / U+2029 end a line in older JS parsers: they never appear raw
    odd = render_html([_cell("s\u2028x", "p", "q", "v", "f", "pass")], summarize([]), title="t")
    assert "\u2028" not in odd and "\\u2028" in odd
    assert sorted(p.name for p in run_dir.iterdir() if p.is_file()) == ["junit.xml", "report.html"]  # no temporary left


def test_junit_counts_failures_and_never_skips(run):
    run_dir, cells, _ = run
    suite = ET.parse(run_dir / "junit.xml").getroot()
    assert suite.tag == "testsuite" and suite.get("name") == "matrix.smoke"
    assert (suite.get("tests"), suite.get("failures"), suite.get("errors"), suite.get("skipped")) == ("9", "4", "1", "0")
    assert list(suite.iter("skipped")) == []
    assert {p.get("name"): p.get("value") for p in suite.iter("property")} == {"wall_s": "1.5", "workers": "2"}
    cases = {case.get("name"): case for case in suite.iter("testcase")}
    assert list(cases) == [c.id for c in cells]
    for c in cells:
        case = cases[c.id]
        assert case.get("classname") == f"{c.scene}.{c.profile}"
        assert float(case.get("time")) == pytest.approx((c.ms or 0) / 1000, abs=1e-3)
        problems = [child for child in case if child.tag in ("failure", "error")]
        if c.expected:
            assert problems == [] and case.find("system-out").text.startswith(f"{c.outcome}")
        else:
            assert [(p.tag, p.get("type")) for p in problems] == [("error" if c.outcome == "error" else "failure", c.outcome)]
            assert problems[0].get("message").startswith(c.change)
    refused = cases[_id(cells, "refused")].find("system-out").text
    assert refused.splitlines()[0] == "refused: max_draw_buffers (expected)"
    error = cases[_id(cells, "error")].find("error")
    assert "\x1b" not in error.text and "a & b \"quoted\" <tag>" in error.text  # XML cannot hold ESC: replaced


def test_load_results_reads_back_and_names_a_bad_file(run, tmp_path):
    _, cells, summary = run
    (tmp_path / "results.json").write_text(json.dumps({"matrix": "m.toml", "references": "refs", "cells": [c.as_dict() for c in cells], "summary": summary}))
    got, got_summary, meta = load_results(tmp_path)
    assert got == cells and got_summary == summary and meta == {"matrix": "m.toml", "references": "refs"}
    for content, words in [(None, "no results file"), ("{not json", "not valid JSON"), ('{"cells": 3}', "no 'cells' list"),
                           ('{"cells": [{"id": "a/b"}]}', "cell 0 (a/b) lacks 'scene'")]:
        bad = tmp_path / "bad"
        shutil.rmtree(bad, ignore_errors=True)
        bad.mkdir()
        if content is not None:
            (bad / "results.json").write_text(content)
        with pytest.raises(PasskitError) as err:
            load_results(bad)
        assert str(bad / "results.json") in str(err.value) and words in str(err.value) and "\n" not in str(err.value)


def test_two_cells_with_one_id_are_refused(tmp_path):
    twice = [_cell("s", "p", "q", "v", "f", "pass"), _cell("s", "p", "q", "v", "f", "fail")]
    with pytest.raises(PasskitError, match="two cells share the id 's/p/q/v/f'"):
        write_report(tmp_path, twice, summarize(twice), title="t")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.gl
def test_report_of_a_real_run(browser, tmp_path, with_testplugin):
    """A rendered matrix (new, pass, refused and fail cells) as the report shows it: every cell, its outcome, a fail's images."""
    from matrices import ROOT as REPO, write_matrix

    from passkit.cli import main

    matrix = write_matrix(tmp_path / "m", stages=[REPO / "stages" / "basic.usda", REPO / "stages" / "sh_demo.usda"], profiles=("iphone4s", "desktop"))
    assert main(["matrix", "run", str(matrix), "--out", str(tmp_path / "first"), "--workers", "0", "--only", "basic/*"]) == 1
    assert main(["matrix", "accept", str(tmp_path / "first")]) == 0
    run_dir = tmp_path / "run"
    assert main(["matrix", "run", str(matrix), "--out", str(run_dir), "--workers", "0", "--set", "post.exposure=1"]) == 1
    results = {c["id"]: c["outcome"] for c in json.loads((run_dir / "results.json").read_text())["cells"]}
    assert set(results.values()) == {"new", "pass", "refused", "fail"}
    page = Page(browser, run_dir / "report.html")
    try:
        shown = page.page.eval_on_selector_all("[data-cell]", "els => els.map(e => [e.dataset.cell, e.dataset.outcome])")
        assert dict(shown) == results and len(shown) == len(results)
        failing = next(cid for cid, outcome in results.items() if outcome == "fail")
        page.cell(failing).click()
        images = page.stack_images()
        assert {i["view"] for i in images} == {"reference", "image", "heatmap", "diff"}
        assert all(i["width"] == 64 for i in images)
    finally:
        page.close()
