"""A matrix run's report: one self-contained ``report.html``, a JUnit ``junit.xml``, and ``results.json`` read back.

``report.html`` needs nothing but the files beside it: its CSS and JS are
inline, it loads no font, script or style from anywhere, and its images are
the cells' own files, referenced by the relative paths of the
:class:`~passkit.matrix.results.CellResult` records (URL-quoted, ``/`` kept).
Open it as ``file://`` or serve the run folder as it is.

The page: a summary line (cells per outcome, the unexpected count, each
unexpected cell's change), outcome filters that are also the colour legend,
and a grid with one row per (scene, variant, frame), grouped by scene, and
one column per (profile, pipeline), both in the order they first appear in
the cells. Every cell is one focusable button carrying ``data-cell`` (its id)
and ``data-outcome``; clicking it (or Enter) opens its detail panel: numbers,
the reference it was compared with, and the reference / result / FLIP
heatmap / difference images, scaled up by whole factors with pixelated
sampling, with an A/B flip of reference and result in the same place.

All text from the data is escaped: the grid is rendered here with
:func:`html.escape`; the panel is built in the browser with DOM calls and
``textContent`` from the cells embedded as JSON, in which ``<``, ``>``, ``&``
(and, by ``ensure_ascii``, U+2028/U+2029 and every other non-ASCII
character) are ``\\uXXXX`` escapes. The file is pure ASCII, so it reads the
same whatever encoding a browser or editor assumes.

In JUnit a cell is a test case: an unexpected outcome is a ``<failure>``
(``<error>`` for the ``error`` outcome) whose ``type`` is the outcome; an
expected outcome, an expected refusal included, passes and states itself in
``<system-out>``. A refusal is a result, never a ``<skipped>``.
"""

from __future__ import annotations

import html
import json
import math
import re
import xml.etree.ElementTree as ET
from dataclasses import MISSING, fields
from pathlib import Path
from typing import Any
from urllib.parse import quote

from passkit.core.output.image import atomic_path, write_text_atomic
from passkit.errors import PasskitError
from passkit.matrix.results import OUTCOMES, CellResult, summarize

#: The images a cell may have, in the order the detail panel offers them: (CellResult field, label).
IMAGES = (("reference", "reference"), ("image", "result"), ("heatmap", "FLIP heatmap"), ("diff", "difference"))
#: Error messages longer than this are shortened in the grid (the whole text is the tooltip).
SHORT_MESSAGE = 48
#: More unexpected cells than this and the changes list starts folded.
CHANGES_OPEN = 20
#: Summary keys the summary line shows by name; any other scalar is listed as ``key value``.
_SUMMARY_KEYS = {"cells", "outcomes", "unexpected", "changes", "render_ms"}
_XML_INVALID = re.compile("[\x00-\x08\x0b\x0c\x0e-\x1f\ufffe\uffff]")


def _extras(summary: dict[str, Any]) -> dict[str, Any]:
    """The summary's scalar entries beyond the counts (wall time, workers...): shown as they are."""
    return {k: v for k, v in summary.items() if k not in _SUMMARY_KEYS and isinstance(v, (str, int, float, bool))}


def _e(text: Any) -> str:
    return html.escape(str(text), quote=True)


def _url(path: str) -> str:
    """A relative path as a URL: every reserved character quoted except ``/``."""
    return quote(path, safe="/", errors="surrogateescape")


def _ms(ms: float | None) -> str:
    if ms is None:
        return ""
    return f"{ms:.1f} ms" if ms < 100 else f"{ms:.0f} ms"


def _short(message: str) -> str:
    """The first line of ``message``, at most :data:`SHORT_MESSAGE` characters; an ellipsis marks a cut."""
    line = message.splitlines()[0] if message else ""
    if len(line) > SHORT_MESSAGE:
        line = line[: SHORT_MESSAGE - 1].rstrip()
    return line if line == message else line + "\u2026"


def _grid(cells: list[CellResult]):
    """(scenes -> their (variant, frame) rows, (profile, pipeline) columns, cell by (scene, row, column))."""
    scenes: dict[str, dict[tuple[str, str], None]] = {}
    columns: dict[tuple[str, str], None] = {}
    at: dict[tuple, CellResult] = {}
    for cell in cells:
        key = (cell.scene, (cell.variant, cell.frame), (cell.profile, cell.pipeline))
        if key in at:
            raise PasskitError(f"matrix report: two cells share the id '{cell.id}'")
        at[key] = cell
        scenes.setdefault(cell.scene, {})[key[1]] = None
        columns[key[2]] = None
    return {s: list(rows) for s, rows in scenes.items()}, list(columns), at


# --------------------------------------------------------------------------- HTML


def _cell_html(cell: CellResult) -> str:
    classes = f"cell o-{cell.outcome}" + ("" if cell.expected else " unexpected")
    head = f'<span class="word">{_e(cell.outcome)}</span>'
    if cell.expected and cell.outcome != "pass":
        head += '<span class="exp">expected</span>'
    parts = [] if cell.expected else ['<span class="badge">unexpected</span>']
    parts.append(f'<span class="head">{head}</span>')
    if cell.image:
        parts.append(f'<img class="thumb" src="{_e(_url(cell.image))}" alt="" loading="lazy">')
    if cell.capability:
        parts.append(f'<span class="cap" title="{_e(cell.capability)}">{_e(cell.capability)}</span>')
    if cell.outcome == "error" and cell.message:
        parts.append(f'<span class="msg" title="{_e(cell.message)}">{_e(_short(cell.message))}</span>')
    numbers = [x for x in (_ms(cell.ms), "" if cell.flip_mean is None else f"FLIP {cell.flip_mean:.3g}") if x]
    if numbers:
        parts.append('<span class="num">' + " ".join(f"<span>{_e(x)}</span>" for x in numbers) + "</span>")
    if cell.reference_profile and cell.reference_profile != cell.profile:
        parts.append(f'<span class="ref">ref: {_e(cell.reference_profile)}</span>')
    return f'<button type="button" class="{_e(classes)}" data-cell="{_e(cell.id)}" data-outcome="{_e(cell.outcome)}" title="{_e(cell.id)}">{"".join(parts)}</button>'


def _column_heads(columns: list[tuple[str, str]]) -> str:
    """Two header rows: each profile over its run of adjacent columns, then each column's pipeline."""
    runs: list[list] = []
    for profile, _ in columns:
        if runs and runs[-1][0] == profile:
            runs[-1][1] += 1
        else:
            runs.append([profile, 1])
    top = "".join(f'<th class="prof" colspan="{n}" scope="colgroup">{_e(p)}</th>' for p, n in runs)
    bottom = "".join(f'<th class="pipe" scope="col">{_e(pipe)}</th>' for _, pipe in columns)
    return (f'<thead><tr><th class="corner" rowspan="2">variant<br>frame</th>{top}</tr>'
            f"<tr>{bottom}</tr></thead>")


def _grid_html(cells: list[CellResult]) -> str:
    scenes, columns, at = _grid(cells)
    body = []
    for scene, rows in scenes.items():
        path = next(c.scene_path for c in cells if c.scene == scene)
        trs = [f'<tr class="scene"><th colspan="{len(columns) + 1}" scope="rowgroup" title="{_e(path)}"><span>{_e(scene)}</span></th></tr>']
        for variant, frame in rows:
            tds = "".join(
                f"<td>{_cell_html(at[(scene, (variant, frame), col)])}</td>" if (scene, (variant, frame), col) in at else '<td class="none"><div title="not in the matrix">\u2013</div></td>'
                for col in columns
            )
            trs.append(f'<tr class="row"><th class="rowhead" scope="row"><span class="var">{_e(variant)}</span>'
                       f'<span class="frame">frame {_e(frame)}</span></th>{tds}</tr>')
        body.append(f"<tbody>{''.join(trs)}</tbody>")
    return f'<table class="grid">{_column_heads(columns)}{"".join(body)}</table>'


def _summary_html(cells: list[CellResult], summary: dict[str, Any]) -> str:
    outcomes = summary.get("outcomes", {})
    parts = [f'<b>{_e(summary.get("cells", len(cells)))} cells</b>']
    parts += [f'<span class="count o-{_e(o)}{"" if n else " zero"}">{_e(n)} {_e(o)}</span>' for o, n in outcomes.items()]
    unexpected = summary.get("unexpected", 0)
    parts.append(f'<b class="{"bad" if unexpected else "good"}">{_e(unexpected)} unexpected</b>')
    if "render_ms" in summary:
        parts.append(f"render {summary['render_ms'] / 1000:.2f} s")
    parts += [f"{_e(k)} {_e(f'{v:.3g}' if isinstance(v, float) else v)}" for k, v in _extras(summary).items()]
    line = '<p class="summary">' + " \u00b7 ".join(parts) + "</p>"
    changes = summary.get("changes", [])
    if not changes:
        return line
    items = "".join(
        f'<li><button type="button" class="goto" data-open="{_e(ch["id"])}">{_e(ch["id"])}</button> '
        f'<span class="change">{_e(ch.get("change") or "")}</span>'
        + (f' <span class="why">{_e(_short(ch["message"]))}</span>' if ch.get("message") else "")
        + "</li>"
        for ch in changes
    )
    fold = " open" if len(changes) <= CHANGES_OPEN else ""
    return f'{line}<details class="changes"{fold}><summary>changes ({len(changes)})</summary><ol>{items}</ol></details>'


def _filters_html(cells: list[CellResult]) -> str:
    present = [o for o in OUTCOMES if any(c.outcome == o for c in cells)]
    present += sorted({c.outcome for c in cells} - set(OUTCOMES))
    boxes = "".join(
        f'<label class="o-{_e(o)}"><input type="checkbox" data-filter="{_e(o)}" checked>'
        f'<span class="swatch"></span>{_e(o)} <span class="n">{sum(c.outcome == o for c in cells)}</span></label>'
        for o in present
    )
    return (f'<div class="bar" role="group" aria-label="filters">{boxes}'
            '<label><input type="checkbox" id="only-unexpected">only unexpected</label>'
            '<label><input type="checkbox" id="thumbs" checked>thumbnails</label>'
            '<span class="keys">click a cell (or Enter): details &#183; n / p: next, previous cell</span></div>')


def _finite(value: Any) -> Any:
    """``value`` with every non-finite float as its name (``"nan"``): JSON has no NaN."""
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(v) for v in value]
    return value


def _cells_json(cells: list[CellResult]) -> str:
    """The cells for the detail panel, safe inside ``<script>``: no ``<``, ``>``, ``&`` or non-ASCII character."""
    data = [{**_finite(c.as_dict()), "change": c.change, "urls": {k: _url(getattr(c, k)) for k, _ in IMAGES if getattr(c, k)}} for c in cells]
    text = json.dumps(data, ensure_ascii=True, separators=(",", ":"))  # ensure_ascii escapes U+2028/U+2029 too
    return text.replace("<", "\\u003c").replace(">", "\\u003e").replace("&", "\\u0026")


def render_html(cells: list[CellResult], summary: dict[str, Any], *, title: str) -> str:
    """The report page as pure-ASCII text (non-ASCII as character references); see the module docstring."""
    views = json.dumps([[k, label] for k, label in IMAGES])
    page = f"""<!doctype html>
<html lang="en"><head><meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>{_e(title)}</title>
<style>{_CSS}</style></head>
<body>
<header><h1>{_e(title)}</h1>{_summary_html(cells, summary)}{_filters_html(cells)}</header>
<main>{_grid_html(cells)}</main>
<aside id="detail" hidden aria-label="cell detail">
<div class="dhead"><h2 id="d-id"></h2><button type="button" id="d-close" title="close (Esc)">close</button></div>
<p id="d-status"></p>
<div class="tools" role="toolbar" aria-label="image"><span id="d-views"></span><button type="button" id="d-flip" title="flip reference / result (t or space)">A/B flip</button>
<span class="zoom">zoom <button type="button" data-zoom="0">fit</button><button type="button" data-zoom="1">1&#215;</button><button type="button" data-zoom="2">2&#215;</button><button type="button" data-zoom="4">4&#215;</button><button type="button" data-zoom="8">8&#215;</button></span></div>
<p id="d-caption"></p>
<div id="d-stack"></div>
<dl id="d-fields"></dl>
<p class="keys">t / space: A/B flip &#183; 1-4: reference, result, heatmap, diff &#183; + / - / 0: zoom, fit &#183; n / p: next, previous cell &#183; Esc: close</p>
</aside>
<script type="application/json" id="cells">{_cells_json(cells)}</script>
<script type="application/json" id="views">{views}</script>
<script>{_JS}</script>
</body></html>
"""
    return page.encode("ascii", "xmlcharrefreplace").decode("ascii")


def write_report(run_dir: Path, cells: list[CellResult], summary: dict[str, Any], *, title: str) -> Path:
    """Write ``run_dir/report.html`` atomically and return its path.

    The cells' image paths are used as given, relative to ``run_dir`` (the
    caller rebases them when the report goes elsewhere than the results).
    """
    path = Path(run_dir) / "report.html"
    write_text_atomic(str(path), render_html(cells, summary, title=title))
    return path


# --------------------------------------------------------------------------- JUnit


def _xml_text(text: str) -> str:
    """``text`` without the control characters XML 1.0 cannot hold (shader logs carry some)."""
    return _XML_INVALID.sub("\ufffd", text)


def _seconds(ms: float | None) -> str:
    return f"{(ms or 0.0) / 1000:.3f}"


def _outcome_line(cell: CellResult) -> str:
    """``refused: max_draw_buffers (expected)``, ``fail (expected pass)``."""
    got = f"{cell.outcome}: {cell.capability}" if cell.capability else cell.outcome
    return f"{got} (expected)" if cell.expected else f"{got} (expected {cell.expected_outcome})"


def _details(cell: CellResult) -> str:
    lines = [_outcome_line(cell)]
    if cell.message:
        lines.append(cell.message)
    if cell.flip_mean is not None:
        lines.append(f"FLIP mean {cell.flip_mean:.6g}, p99 {cell.flip_p99:.6g}, abs fraction {cell.abs_fraction:.6g}"
                     if cell.flip_p99 is not None and cell.abs_fraction is not None else f"FLIP mean {cell.flip_mean:.6g}")
    if cell.reference:
        lines.append(f"reference: {cell.reference}" + (f" (profile {cell.reference_profile})" if cell.reference_profile else ""))
    lines += [f"{label}: {getattr(cell, key)}" for key, label in IMAGES[1:] if getattr(cell, key)]
    return "\n".join(lines)


def write_junit(path: Path, cells: list[CellResult], summary: dict[str, Any], *, name: str) -> Path:
    """Write the JUnit XML of a run to ``path`` atomically and return it.

    Test case: ``classname="<scene>.<profile>"``, ``name=<cell id>``,
    ``time`` in seconds; suite ``time`` is the summary's ``render_ms``, and its
    other scalar entries (wall time, workers...) become ``<properties>``.
    """
    failures = sum(not c.expected and c.outcome != "error" for c in cells)
    errors = sum(not c.expected and c.outcome == "error" for c in cells)
    suite = ET.Element("testsuite", name=_xml_text(name), tests=str(len(cells)), failures=str(failures), errors=str(errors),
                       skipped="0", time=_seconds(summary.get("render_ms", sum(c.ms or 0.0 for c in cells))))
    extras = _extras(summary)
    if extras:
        props = ET.SubElement(suite, "properties")
        for key, value in extras.items():
            ET.SubElement(props, "property", name=_xml_text(str(key)), value=_xml_text(str(value)))
    for cell in cells:
        case = ET.SubElement(suite, "testcase", classname=_xml_text(f"{cell.scene}.{cell.profile}"), name=_xml_text(cell.id), time=_seconds(cell.ms))
        if cell.expected:
            ET.SubElement(case, "system-out").text = _xml_text(_details(cell))
            continue
        first = cell.message.splitlines()[0] if cell.message else ""
        problem = ET.SubElement(case, "error" if cell.outcome == "error" else "failure",
                                message=_xml_text(cell.change + (f": {first}" if first else "")), type=cell.outcome)
        problem.text = _xml_text(_details(cell))
    ET.indent(suite)
    path = Path(path)
    with atomic_path(str(path)) as tmp:
        ET.ElementTree(suite).write(tmp, encoding="utf-8", xml_declaration=True)
    return path


# --------------------------------------------------------------------------- results.json

_REQUIRED = [f.name for f in fields(CellResult) if f.default is MISSING and f.default_factory is MISSING]


def load_results(run_dir: Path) -> tuple[list[CellResult], dict[str, Any], dict[str, Any]]:
    """``(cells, summary, meta)`` of ``run_dir/results.json``; ``meta`` is every other top-level entry.

    A missing or malformed file is one :class:`PasskitError` line naming it.
    A file without ``summary`` gets :func:`~passkit.matrix.results.summarize` of its cells.
    """
    path = Path(run_dir) / "results.json"
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise PasskitError(f"{path}: no results file (a 'passkit matrix run' writes it)") from None
    except json.JSONDecodeError as err:
        raise PasskitError(f"{path}: not valid JSON: {err}") from None
    except (OSError, UnicodeDecodeError) as err:
        raise PasskitError(f"{path}: cannot read results: {err}") from None
    if not isinstance(data, dict) or not isinstance(data.get("cells"), list):
        raise PasskitError(f"{path}: not a matrix results file (no 'cells' list)")
    for i, cell in enumerate(data["cells"]):
        if not isinstance(cell, dict):
            raise PasskitError(f"{path}: cell {i} is not an object")
        lacking = [k for k in _REQUIRED if k not in cell]
        if lacking:
            raise PasskitError(f"{path}: cell {i} ({cell.get('id', 'no id')}) lacks {', '.join(repr(k) for k in lacking)}")
    cells = [CellResult.from_dict(c) for c in data["cells"]]
    summary = data.get("summary")
    if summary is None:
        summary = summarize(cells)
    elif not isinstance(summary, dict):
        raise PasskitError(f"{path}: 'summary' is not an object")
    return cells, summary, {k: v for k, v in data.items() if k not in ("cells", "summary")}


# --------------------------------------------------------------------------- page style and script

# Okabe & Ito's colour-blind-safe palette (fail vermillion, error reddish purple, flaky yellow,
# new sky blue, pass bluish green) and a neutral grey for refused; every cell also says its outcome.
_CSS = """
:root{--bg:#1c1d20;--fg:#e4e4e4;--muted:#9a9ea6;--line:#3a3d44;--panel:#25272c;--focus:#6cb4ff;--c:#888;
color-scheme:dark;font:12px/1.3 system-ui,-apple-system,"Segoe UI",Roboto,sans-serif}
body{margin:0;background:var(--bg);color:var(--fg)}
[hidden]{display:none!important}
.o-fail{--c:#D55E00}.o-error{--c:#CC79A7}.o-flaky{--c:#F0E442}.o-new{--c:#56B4E9}.o-refused{--c:#9a9a9a}.o-pass{--c:#009E73}
header{padding:8px 12px;border-bottom:1px solid var(--line);background:var(--panel)}
h1{font-size:15px;margin:0 0 4px}
.summary{margin:2px 0}.count{color:var(--c);font-weight:600}.count.zero{color:var(--muted);font-weight:400}
.bad{color:#ff8a5c}.good{color:#3fcf9f}
.changes{margin:4px 0}.changes summary{cursor:pointer;color:var(--muted)}.changes ol{margin:2px 0;padding-left:22px;max-height:9em;overflow:auto}
.changes li{font-family:ui-monospace,Menlo,Consolas,monospace;font-size:11px}.why{color:var(--muted)}
.goto{font:inherit;background:none;border:0;padding:0;color:var(--focus);cursor:pointer;text-decoration:underline}
.bar{display:flex;flex-wrap:wrap;gap:4px 14px;align-items:center;margin-top:6px}
.bar label{display:inline-flex;align-items:center;gap:4px;cursor:pointer;user-select:none}
.swatch{width:12px;height:12px;background:var(--c);border-radius:2px;display:inline-block}
.n{color:var(--muted)}.keys{color:var(--muted);font-size:11px}
main{padding:8px 12px}
table.grid{border-collapse:separate;border-spacing:0}
.grid thead th{position:sticky;background:var(--bg);z-index:2;height:16px;line-height:16px;padding:2px 4px}
.grid thead tr:first-child th{top:0}.grid thead tr:nth-child(2) th{top:22px}
.grid th{font-weight:600;text-align:left;white-space:nowrap;padding:1px 4px}
.prof{border-bottom:2px solid var(--line);text-align:center!important}.pipe{color:var(--muted);font-weight:400!important;text-align:center!important}
.corner{color:var(--muted);font-weight:400!important;vertical-align:bottom;left:0;z-index:3!important}
tr.scene span{position:sticky;left:4px}
tr.scene th{font-size:12.5px;padding-top:8px;border-bottom:1px solid var(--line);overflow-wrap:anywhere;white-space:normal}
.rowhead{position:sticky;left:0;z-index:1;background:var(--bg);vertical-align:top;max-width:16em;font-family:ui-monospace,Menlo,Consolas,monospace;font-weight:400!important;font-size:11px}
.rowhead span{display:block;white-space:normal;overflow-wrap:anywhere}.frame{color:var(--muted)}
td{padding:1.5px;vertical-align:top}
td.none div{box-sizing:border-box;width:96px;height:40px;border:1px dashed var(--line);border-radius:3px;color:var(--muted);
font-size:10px;display:flex;align-items:center;justify-content:center}
.cell{all:unset;box-sizing:border-box;display:flex;flex-direction:column;gap:1px;width:96px;min-height:40px;padding:2px 4px 3px;
cursor:pointer;background:color-mix(in srgb,var(--c) 20%,var(--bg));border:2px solid transparent;border-left:5px solid var(--c);border-radius:3px;font-size:11px}
.cell:hover{background:color-mix(in srgb,var(--c) 32%,var(--bg))}
.cell:focus-visible{outline:2px solid var(--focus);outline-offset:1px}
.cell.selected{box-shadow:0 0 0 2px var(--focus)}
.cell.unexpected{border-color:#f4f4f4;border-left-color:var(--c)}
.head{display:flex;flex-wrap:wrap;column-gap:4px;align-items:baseline}
.word{font-weight:700;text-transform:uppercase;letter-spacing:.03em;color:color-mix(in srgb,var(--c) 70%,white)}
.badge{margin:-2px -4px 1px;padding:0 4px;background:#f4f4f4;color:#111;font-size:9px;font-weight:700;letter-spacing:.08em;text-transform:uppercase}
.exp{color:var(--muted);font-size:10px}
.thumb{display:block;height:36px;max-width:100%;object-fit:contain;object-position:left;margin:1px 0}
body.nothumbs .thumb{display:none}
.cap,.msg,.ref{white-space:nowrap;overflow:hidden;text-overflow:ellipsis;font-family:ui-monospace,Menlo,Consolas,monospace;font-size:10px}
.msg{color:color-mix(in srgb,var(--c) 55%,white)}.num{color:var(--muted);font-size:10px;display:flex;flex-wrap:wrap;column-gap:6px}.num span{white-space:nowrap}.ref{color:#e6c86e}
body.detail-open>header,body.detail-open>main{margin-right:min(46vw,760px)}
#detail{position:fixed;top:0;right:0;bottom:0;width:min(46vw,760px);overflow:auto;background:var(--panel);border-left:1px solid var(--line);
padding:8px 12px;box-sizing:border-box;box-shadow:-6px 0 16px #0008;z-index:3}
.dhead{display:flex;gap:8px;align-items:start;justify-content:space-between}
#d-id{font:600 12.5px ui-monospace,Menlo,Consolas,monospace;margin:0;overflow-wrap:anywhere}
#d-status{margin:4px 0;font-weight:600}#d-status .word{margin-right:6px}
#detail dl{display:grid;grid-template-columns:max-content 1fr;gap:1px 10px;margin:6px 0}
#detail dt{color:var(--muted)}#detail dd{margin:0;font-family:ui-monospace,Menlo,Consolas,monospace;font-size:11px;white-space:pre-wrap;overflow-wrap:anywhere}
#detail button{font:inherit;color:var(--fg);background:#33363d;border:1px solid var(--line);border-radius:3px;padding:2px 7px;cursor:pointer}
#detail button[aria-pressed=true]{background:#4a5568;border-color:var(--focus)}
#detail kbd{font:10px ui-monospace,Menlo,Consolas,monospace;color:var(--muted);margin-left:4px}
.tools{display:flex;flex-wrap:wrap;gap:4px;align-items:center;margin:6px 0}.tools span{display:inline-flex;gap:3px;align-items:center}
.zoom{margin-left:auto;color:var(--muted)}
#d-caption{margin:4px 0;font-weight:700;text-transform:uppercase;letter-spacing:.05em}
#d-stack{display:grid;justify-content:start;overflow:auto;max-height:72vh;background:repeating-conic-gradient(#2c2e33 0 25%,#34363c 0 50%) 0 0/16px 16px;padding:4px}
#d-stack>*{grid-area:1/1}
#d-stack img{image-rendering:pixelated;display:block}
.missing{color:#ff8a5c;font-family:ui-monospace,Menlo,Consolas,monospace;padding:8px}
"""

_JS = r"""
(() => {
"use strict";
const cells = new Map(JSON.parse(document.getElementById("cells").textContent).map(c => [c.id, c]));
const VIEWS = JSON.parse(document.getElementById("views").textContent);
const LABEL = Object.fromEntries(VIEWS);
const $ = id => document.getElementById(id);
const panel = $("detail"), stack = $("d-stack");
let current = null, view = "image", zoom = 0, applied = 1;

function el(tag, text, cls) {
  const node = document.createElement(tag);
  if (text !== undefined) node.textContent = text;
  if (cls) node.className = cls;
  return node;
}
function num(v) {
  return typeof v === "number" && !Number.isInteger(v) ? v.toPrecision(4) : String(v);
}
function field(dl, name, value) {
  if (value === null || value === undefined || value === "") return;
  dl.append(el("dt", name), el("dd", typeof value === "object" ? JSON.stringify(value) : num(value)));
}
function available(c) { return VIEWS.map(v => v[0]).filter(k => k in c.urls); }

function open(id) {
  const c = cells.get(id);
  if (!c) return;
  const button = document.querySelector(`[data-cell="${CSS.escape(id)}"]`);
  document.querySelectorAll(".cell.selected").forEach(b => b.classList.remove("selected"));
  if (button) button.classList.add("selected");
  current = c;
  $("d-id").textContent = c.id;
  const status = $("d-status");
  status.replaceChildren(el("span", c.outcome, "word o-" + c.outcome),
    el("span", c.expected ? "expected" : "unexpected: " + c.change));
  const dl = $("d-fields");
  dl.replaceChildren();
  field(dl, "outcome", c.outcome);
  field(dl, "expected outcome", c.expected_outcome);
  field(dl, "capability", c.capability);
  field(dl, "message", c.message);
  field(dl, "FLIP mean", c.flip_mean);
  field(dl, "FLIP p99", c.flip_p99);
  field(dl, "abs fraction", c.abs_fraction);
  field(dl, "render ms", c.ms);
  field(dl, "reference", c.reference);
  field(dl, "reference profile", c.reference_profile);
  field(dl, "result", c.image);
  field(dl, "size", c.size ? c.size.join(" x ") : null);
  field(dl, "settings", c.settings && Object.keys(c.settings).length ? c.settings : null);
  field(dl, "scene file", c.scene_path);
  const views = $("d-views");
  views.replaceChildren();
  stack.replaceChildren();
  available(c).forEach(key => {
    const b = el("button");
    b.append(el("span", LABEL[key]), el("kbd", String(VIEWS.findIndex(v => v[0] === key) + 1)));
    b.type = "button";
    b.dataset.view = key;
    b.addEventListener("click", () => show(key));
    views.append(b);
    const img = new Image();
    img.alt = LABEL[key];
    img.dataset.view = key;
    img.addEventListener("load", scale);
    img.addEventListener("error", () => {
      const note = el("p", `cannot load ${LABEL[key]}: ${c[key]}`, "missing");
      note.dataset.view = key;
      note.hidden = img.hidden;
      img.replaceWith(note);
    });
    img.src = c.urls[key];
    stack.append(img);
  });
  $("d-flip").hidden = !("reference" in c.urls && "image" in c.urls);
  const keys = available(c);
  show(keys.includes(view) ? view : keys.includes("image") ? "image" : keys[0]);
  panel.hidden = false;
  document.body.classList.add("detail-open");
  try { history.replaceState(null, "", "#" + encodeURIComponent(id)); } catch (e) { /* some file:// setups refuse */ }
}

function show(key) {
  if (!current || !key) { $("d-caption").textContent = current ? "no images" : ""; return; }
  view = key;
  for (const node of stack.children) node.hidden = node.dataset.view !== key;
  for (const b of $("d-views").children) b.setAttribute("aria-pressed", String(b.dataset.view === key));
  $("d-caption").textContent = LABEL[key];
}
function flip() {
  if (current && "reference" in current.urls && "image" in current.urls) show(view === "reference" ? "image" : "reference");
}
function scale() {
  const imgs = [...stack.querySelectorAll("img")].filter(i => i.naturalWidth > 0);
  const widest = Math.max(1, ...imgs.map(i => i.naturalWidth));
  const tallest = Math.max(1, ...imgs.map(i => i.naturalHeight));
  const fit = Math.max(1, Math.min(Math.floor((stack.clientWidth - 8) / widest), Math.floor((0.72 * innerHeight - 8) / tallest)));
  applied = zoom || fit;
  for (const img of imgs) {
    img.style.width = img.naturalWidth * applied + "px";
    img.style.height = img.naturalHeight * applied + "px";
  }
  for (const b of document.querySelectorAll("[data-zoom]")) b.setAttribute("aria-pressed", String(Number(b.dataset.zoom) === zoom));
}
function setZoom(z) { zoom = Math.max(0, Math.min(32, z)); scale(); }
function close() {
  panel.hidden = true;
  document.body.classList.remove("detail-open");
  const button = current && document.querySelector(`[data-cell="${CSS.escape(current.id)}"]`);
  current = null;
  document.querySelectorAll(".cell.selected").forEach(b => b.classList.remove("selected"));
  try { history.replaceState(null, "", location.pathname + location.search); } catch (e) { /* as above */ }
  if (button) button.focus();
}
function step(by) {
  const visible = [...document.querySelectorAll("[data-cell]:not([hidden])")];
  if (!visible.length) return;
  const at = current ? visible.findIndex(b => b.dataset.cell === current.id) : -1;
  const next = at < 0 ? visible[by > 0 ? 0 : visible.length - 1] : visible[(at + by + visible.length) % visible.length];
  open(next.dataset.cell);
  next.focus();
}
function filter() {
  const shown = new Set([...document.querySelectorAll("input[data-filter]")].filter(i => i.checked).map(i => i.dataset.filter));
  const onlyUnexpected = $("only-unexpected").checked;
  for (const b of document.querySelectorAll("[data-cell]"))
    b.hidden = !shown.has(b.dataset.outcome) || (onlyUnexpected && !b.classList.contains("unexpected"));
  for (const tr of document.querySelectorAll("tr.row")) tr.hidden = !tr.querySelector("[data-cell]:not([hidden])");
  for (const tb of document.querySelectorAll("table.grid tbody")) tb.hidden = !tb.querySelector("tr.row:not([hidden])");
}

document.querySelectorAll("[data-cell]").forEach(b => b.addEventListener("click", () => open(b.dataset.cell)));
document.querySelectorAll("[data-open]").forEach(b => b.addEventListener("click", () => open(b.dataset.open)));
document.querySelectorAll("[data-zoom]").forEach(b => b.addEventListener("click", () => setZoom(Number(b.dataset.zoom))));
document.querySelectorAll(".bar input[data-filter], #only-unexpected").forEach(i => i.addEventListener("change", filter));
$("thumbs").addEventListener("change", e => document.body.classList.toggle("nothumbs", !e.target.checked));
$("d-flip").addEventListener("click", flip);
$("d-close").addEventListener("click", close);
window.addEventListener("resize", scale);
for (const img of document.querySelectorAll("img.thumb")) {
  const hide = () => { img.hidden = true; };
  if (img.complete && img.naturalWidth === 0) hide();
  img.addEventListener("error", hide);
}
document.addEventListener("keydown", e => {
  if (e.altKey || e.ctrlKey || e.metaKey) return;
  const onControl = e.target instanceof HTMLButtonElement || e.target instanceof HTMLInputElement;
  if (e.key === "Escape" && current) { close(); return; }
  if (e.key === "n" || e.key === "p") { step(e.key === "n" ? 1 : -1); return; }
  if (!current) return;
  if (e.key === "t" || (e.key === " " && !onControl)) { e.preventDefault(); flip(); }
  else if (/^[1-4]$/.test(e.key)) { const key = VIEWS[Number(e.key) - 1][0]; if (key in current.urls) show(key); }
  else if (e.key === "+" || e.key === "=") setZoom(applied * 2);
  else if (e.key === "-") setZoom(Math.max(1, Math.floor(applied / 2)));
  else if (e.key === "0") setZoom(0);
});
function fromHash() { if (location.hash.length > 1) open(decodeURIComponent(location.hash.slice(1))); }
window.addEventListener("hashchange", fromHash);
fromHash();
})();
"""
