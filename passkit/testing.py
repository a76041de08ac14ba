"""passkit's pytest plugin (entry point group ``pytest11``): matrix cells as tests, and fixtures for plugin authors.

Loaded by pytest wherever passkit is installed; it imports nothing heavy
until a fixture or a matrix item runs. The contract is in ``docs/matrix.md``
("pytest").

* ``pytest --passkit-matrix MATRIX``: every cell of the matrix file is a test
  item (``<matrix>::<cell id>``), marked ``xdist_group(<profile>)`` so that
  ``pytest -n N --dist loadgroup`` keeps one profile per worker. A cell with
  its expected outcome passes, any other fails with its one-line message.
  Images and records go to ``--passkit-matrix-out`` (default
  ``.passkit/matrix-<matrix stem>`` under the rootdir); ``results.json``,
  ``junit.xml`` and ``report.html`` are written there at the end.
  ``--passkit-accept-new`` stores ``new`` cells' images as references.
* ``passkit_render(scene, *, profile=None, pipeline=None, settings=None,
  frame=None, aovs=())`` returns a :class:`passkit.core.capture.Capture`
  (``image``, ``radiance``, ``aovs``, ``refused``, ``report``); a refusal is a
  result, not an exception. ``profile=None`` takes the test's
  ``passkit_profile`` when it has one.
* ``passkit_assert_matches(result, name, tolerance=None)`` holds the result
  against ``<references>/<profile>/<name>.png``, looked up along the
  profile's ``inherits`` chain like matrix references; ``--passkit-accept-new``
  stores a missing one. References: ``--passkit-references`` or the ini
  option ``passkit_references`` (default ``tests/references``).
* ``@pytest.mark.passkit_profiles("iphone4s", "desktop")`` parametrises the
  fixture ``passkit_profile``.
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import pytest

MARKER = "passkit_profiles"


def pytest_addoption(parser):
    group = parser.getgroup("passkit", "passkit render matrix")
    group.addoption("--passkit-matrix", action="append", default=[], metavar="MATRIX", help="collect every cell of this passkit matrix file as a test (repeatable)")
    group.addoption("--passkit-matrix-out", metavar="DIR", help="folder of the matrix cells' images and results (default: .passkit/matrix-<stem> under the rootdir)")
    group.addoption("--passkit-accept-new", action="store_true", help="store the images of cells and passkit_assert_matches calls that have no reference yet")
    group.addoption("--passkit-references", metavar="DIR", help="references of passkit_assert_matches (default: the passkit_references ini option)")
    parser.addini("passkit_references", "folder of passkit_assert_matches references, relative to the rootdir", default="tests/references")


def pytest_configure(config):
    config.addinivalue_line("markers", f"{MARKER}(*profiles): run the test once per passkit device profile (fixture passkit_profile)")
    config.addinivalue_line("markers", "passkit_cell: a cell of a passkit matrix (--passkit-matrix)")
    if config.getoption("passkit_matrix"):
        config.pluginmanager.register(MatrixPlugin(config), MatrixPlugin.NAME)


def pytest_generate_tests(metafunc):
    marker = metafunc.definition.get_closest_marker(MARKER)
    if marker is None:
        return
    if not marker.args or not all(isinstance(p, str) for p in marker.args):
        raise pytest.UsageError(f"{metafunc.definition.nodeid}: @pytest.mark.{MARKER} needs profile names, e.g. {MARKER}('iphone4s', 'desktop')")
    if "passkit_profile" in metafunc.fixturenames:
        metafunc.parametrize("passkit_profile", marker.args, ids=[p.replace("/", "_") for p in marker.args])


# ----------------------------------------------------------------------------- matrix cells as items


class MatrixFile(pytest.File):
    """A matrix file given with ``--passkit-matrix``; its children are its cells."""

    def collect(self):
        from passkit.core.registry import build_registry
        from passkit.errors import PasskitError
        from passkit.matrix.cells import expand
        from passkit.matrix.spec import load_matrix

        registry = build_registry()
        try:
            self.spec = load_matrix(self.path, registry)
            cells = expand(self.spec, registry)
        except PasskitError as err:
            raise pytest.UsageError(f"--passkit-matrix: {err}") from None
        for cell in cells:
            item = MatrixCell.from_parent(self, name=cell.id, cell=cell)
            item.add_marker(pytest.mark.passkit_cell)
            item.add_marker(pytest.mark.xdist_group(cell.profile.name))
            yield item


class MatrixCellFailed(Exception):
    """A cell whose outcome is not the expected one; its text is the whole report."""


class MatrixCell(pytest.Item):
    def __init__(self, *, cell, **kwargs):
        super().__init__(**kwargs)
        self.cell = cell

    def runtest(self):
        from passkit.core.output import image
        from passkit.matrix import references
        from passkit.matrix.runner import cell_result, task_for

        plugin = self.config.pluginmanager.get_plugin(MatrixPlugin.NAME)
        spec = self.parent.spec
        out_dir = plugin.out_dir(spec)
        task, ref = task_for(self.cell, spec, 0)
        record = cell_result(self.cell, plugin.renderer().run(task), out_dir, ref)
        if record.outcome == "new" and self.config.getoption("passkit_accept_new") and record.image:
            lines = references.accept(spec.references, [references.Candidate(self.cell, out_dir / record.image)])
            record = replace(record, expected=True, message="; ".join(lines))
        path = out_dir / "cells" / f"{record.id}.json"
        path.parent.mkdir(parents=True, exist_ok=True)
        image.write_text_atomic(str(path), json.dumps(record.as_dict(), indent=1))
        self.user_properties.append(("passkit_outcome", record.outcome))
        if not record.expected:
            raise MatrixCellFailed(f"{record.id}: {record.change}" + (f": {record.message}" if record.message else ""))

    def repr_failure(self, excinfo, style=None):
        if isinstance(excinfo.value, MatrixCellFailed):
            return str(excinfo.value)
        return super().repr_failure(excinfo, style)

    def reportinfo(self):
        return self.path, None, f"passkit cell {self.name}"


class MatrixPlugin:
    """Registered when ``--passkit-matrix`` is given: collects the cells, renders them, writes the run's outputs."""

    NAME = "passkit-matrix"

    def __init__(self, config):
        self.config = config
        self.matrices = [Path(m).resolve() for m in config.getoption("passkit_matrix")]
        self.ran: dict[str, set[str]] = {}  # matrix path -> ids of the cells that ran this session
        self._renderer = None

    def out_dir(self, spec) -> Path:
        given = self.config.getoption("passkit_matrix_out")
        return Path(given) if given else Path(self.config.rootpath) / ".passkit" / f"matrix-{spec.path.stem}"

    def renderer(self):
        """One in-process cell renderer per pytest process (its GL context, stages and graphs)."""
        if self._renderer is None:
            from passkit.matrix.worker import CellRenderer

            self._renderer = CellRenderer()
        return self._renderer

    @pytest.hookimpl(tryfirst=True)  # before -k / -m / --deselect filter the items
    def pytest_collection_modifyitems(self, session, config, items):
        for path in self.matrices:
            if not path.is_file():
                raise pytest.UsageError(f"--passkit-matrix {path}: no such file")
            for item in MatrixFile.from_parent(session, path=path).collect():
                config.hook.pytest_itemcollected(item=item)
                items.append(item)

    def pytest_runtest_logreport(self, report):
        if report.when == "call" and "::" in report.nodeid:
            path, _, cell_id = report.nodeid.partition("::")
            if getattr(self.config.option, "dist", "no") == "loadgroup":
                cell_id = cell_id.rsplit("@", 1)[0]  # xdist appends "@<group>" to the node id
            resolved = str(Path(self.config.rootpath, path).resolve())
            self.ran.setdefault(resolved, set()).add(cell_id)

    def pytest_sessionfinish(self, session):
        """results.json, junit.xml and report.html of the cells that ran (on the controller, not xdist workers)."""
        if self._renderer is not None:
            self._renderer.close()
        if hasattr(self.config, "workerinput"):
            return
        from passkit.core.registry import build_registry
        from passkit.matrix.results import CellResult
        from passkit.matrix.runner import write_outputs
        from passkit.matrix.spec import load_matrix

        for path in self.matrices:
            spec = load_matrix(path, build_registry())
            out_dir = self.out_dir(spec)
            ran = self.ran.get(str(path), set())
            records = [CellResult.from_dict(json.loads(p.read_text())) for p in sorted((out_dir / "cells").rglob("*.json"))]
            records = sorted((r for r in records if r.id in ran), key=lambda r: r.index)
            if records:
                write_outputs(out_dir, spec, records, {"complete": True, "backend": "pytest", "workers": 0})


# ----------------------------------------------------------------------------- fixtures for plugin authors


@pytest.fixture
def passkit_profile():
    """The device profile of a test marked ``@pytest.mark.passkit_profiles(...)`` (None otherwise)."""
    return None


@pytest.fixture
def passkit_render(passkit_profile):
    """``passkit_render(scene, *, profile=None, pipeline=None, settings=None, frame=None, aovs=())`` -> Capture.

    ``profile=None``: the test's ``passkit_profile`` (the marker's), else the stage's, else iphone4s.
    """
    from passkit.core.capture import capture

    def render(scene, *, profile=None, pipeline=None, settings=None, frame=None, aovs=()):
        return capture(str(scene), profile=profile or passkit_profile, pipeline=pipeline, settings=settings, frame=frame, aovs=tuple(aovs))

    return render


@pytest.fixture
def passkit_references(request) -> Path:
    """The folder ``passkit_assert_matches`` keeps its references in."""
    config = request.config
    given = config.getoption("passkit_references") or config.getini("passkit_references")
    return Path(config.rootpath, given)


@pytest.fixture
def passkit_assert_matches(request, passkit_references, tmp_path):
    """``passkit_assert_matches(result, name, tolerance=None)``: the result against its reference (see the module doc)."""
    accept_new = request.config.getoption("passkit_accept_new")

    def check(result, name: str, tolerance=None) -> None:
        assert_matches(result, name, tolerance, root=passkit_references, accept_new=accept_new, out_dir=tmp_path / "passkit")

    return check


def assert_matches(result, name: str, tolerance=None, *, root: Path, accept_new: bool = False, out_dir: Path) -> None:
    """Compare ``result`` (a Capture) with reference ``name``; AssertionError naming the images when it differs."""
    from passkit.core.output import image
    from passkit.matrix import compare, references
    from passkit.matrix.spec import Tolerance

    tol = tolerance if isinstance(tolerance, Tolerance) else Tolerance(**(tolerance or {}))
    if result.refused:
        raise AssertionError(f"{name}: profile {result.profile.name} refused the pipeline ({result.refused}), nothing to compare: {result.message}")
    pixels = image.to_8bit(result.image)
    ref, supplier = references.find(root, name, references.chain(result.profile, result.size, result.sizes))
    meta = {"passkit:profile": result.profile.name, "passkit:pipeline": result.pipeline, "passkit:reference": name}
    if ref is None:
        target = references.reference_path(root, result.profile.name, name)
        if accept_new:
            target.parent.mkdir(parents=True, exist_ok=True)
            image.write_display(str(target), pixels, meta)
            return
        raise AssertionError(f"{name}: no reference for profile {result.profile.name} (nor a same-size ancestor) under {root}; run pytest with --passkit-accept-new to store {target}")
    cmp = compare.compare(pixels, image.decode_8bit(ref.read_bytes(), str(ref)), tol, what=name)
    verdict = cmp.verdict(tol)
    if verdict:
        base = out_dir / result.profile.name / name
        base.parent.mkdir(parents=True, exist_ok=True)
        image.write_display(f"{base}.png", pixels, meta)
        image.write_display(f"{base}.flip.png", compare.heatmap(cmp), meta)
        image.write_display(f"{base}.diff.png", compare.difference(cmp), meta)
        raise AssertionError(f"{name} ({result.profile.name}) differs from {supplier}'s reference {ref}: {verdict}; result {base}.png, FLIP heatmap {base}.flip.png")
