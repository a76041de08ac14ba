"""``passkit plugin new NAME``: the generated distribution installs with pip, is discovered through its
entry point, renders and checks its demo, and passes its own tests; bad names and occupied folders
are refused with nothing written.

The end-to-end test installs the distribution the way its README says (``pip install -e``), into a
virtual environment of its own that sees this interpreter's packages (a ``.pth`` line), so nothing
is installed into the environment running the suite (other tests, in parallel, list the installed
plugins).
"""

from __future__ import annotations

import ast
import os
import stat
import subprocess
import sys
import sysconfig
import tomllib
from pathlib import Path

import numpy as np
import pytest
from conftest import pip_install

import passkit
from passkit import scaffold
from passkit.cli import main
from passkit.core.output import image
from passkit.core.registry import build_registry

ROOT = Path(__file__).resolve().parents[1]
BASIC = ROOT / "stages" / "basic.usda"
FILES = {
    ".gitignore",
    "README.md",
    "matrix.toml",
    "pyproject.toml",
    "passkit_fx/__init__.py",
    "passkit_fx/example.py",
    "passkit_fx/twin.py",
    "passkit_fx/shaders/example.frag.glsl",
    "tests/test_fx.py",
    "tests/data/demo.usda",
}
#: Top-level modules the generated code may import: passkit's public API, its own package, what it declares.
ALLOWED_IMPORTS = {"passkit", "passkit_fx", "numpy", "pytest", "__future__", "dataclasses", "json", "subprocess", "sys", "pathlib"}  # no moderngl: GL through ctx


@pytest.fixture(scope="module")
def registry():
    return build_registry()


def _files(folder: Path) -> set[str]:
    return {p.relative_to(folder).as_posix() for p in folder.rglob("*") if p.is_file()}


def _new(capsys, *args: str) -> tuple[int, str, str]:
    code = main(["plugin", "new", *args])
    out, err = capsys.readouterr()
    return code, out, err


# --------------------------------------------------------------------------- what is written


def test_writes_a_distribution_that_imports_only_the_plugin_api(tmp_path, registry):
    dest = scaffold.new_plugin("fx", tmp_path / "passkit-fx", registry=registry)
    assert dest == tmp_path / "passkit-fx"
    assert _files(dest) == FILES
    assert stat.S_IMODE(dest.stat().st_mode) & 0o055, "the folder keeps the temporary folder's private mode"
    project = tomllib.loads((dest / "pyproject.toml").read_text())
    assert project["project"]["name"] == "passkit-fx"
    assert project["project"]["entry-points"]["passkit"] == {"fx": "passkit_fx"}
    assert any(dep.startswith("passkit") for dep in project["project"]["dependencies"])
    assert "moderngl" not in project["project"]["dependencies"]  # API 1.2: GL is reached through the pass context
    assert project["tool"]["setuptools"]["package-data"] == {"passkit_fx": ["shaders/*.glsl"]}
    for path in sorted(dest.rglob("*.py")):
        tree = ast.parse(path.read_text(), str(path))
        for node in ast.walk(tree):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else [node.module] if isinstance(node, ast.ImportFrom) else []
            for name in names:
                assert name.split(".")[0] in ALLOWED_IMPORTS, f"{path.name} imports {name}"
                assert not name.startswith("passkit.core"), f"{path.name} imports {name}"
    assert "$" not in (dest / "passkit_fx" / "__init__.py").read_text()


def test_the_package_declares_the_api_and_the_demo_pipeline(tmp_path, registry, monkeypatch):
    dest = scaffold.new_plugin("fx", tmp_path / "dist", registry=registry)
    monkeypatch.syspath_prepend(str(dest))
    try:
        import passkit_fx

        assert passkit_fx.PASSKIT_API == passkit.API_VERSION
        (example,) = passkit_fx.passkit_passes()
        (demo,) = passkit_fx.passkit_pipelines()
        assert example.name == "fx.example" and [s.key for s in example.settings] == ["fx.example.opacity"]
        assert all(s.doc for s in example.settings)
        assert demo.name == "fx.demo"
        assert demo.passes == (*registry.pipelines["lpp"].passes, "fx.example")
        assert (example.shader_dir / "example.frag.glsl").is_file()
    finally:
        for name in [m for m in sys.modules if m == "passkit_fx" or m.startswith("passkit_fx.")]:
            del sys.modules[name]


def test_default_folder_is_passkit_name_in_the_current_folder(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    code, out, err = _new(capsys, "glow")
    assert (code, err) == (0, "")
    assert _files(tmp_path / "passkit-glow") == {f.replace("fx", "glow") for f in FILES}
    assert f"wrote {tmp_path / 'passkit-glow'}" in out
    assert os.listdir(tmp_path) == ["passkit-glow"]  # no temporary folder left


def test_an_empty_folder_is_filled(tmp_path, capsys):
    (tmp_path / "here").mkdir()
    code, _, err = _new(capsys, "fx", "--dir", str(tmp_path / "here"))
    assert (code, err) == (0, "")
    assert _files(tmp_path / "here") == FILES


# --------------------------------------------------------------------------- refusals: one line, exit 2, nothing written


@pytest.mark.parametrize("name", ["Glow", "1fx", "my-fx", "my.fx", "my__fx", "fx_", "_fx", "", "fx/x", "glöw"])
def test_bad_names_are_refused(tmp_path, capsys, name):
    code, out, err = _new(capsys, name, "--dir", str(tmp_path / "out"))
    assert code == 2 and out == ""
    assert err.startswith(f"passkit: error: plugin new: {name!r} is not a plugin name") and err.count("\n") == 1
    assert os.listdir(tmp_path) == []


@pytest.mark.parametrize(("name", "why"), [("lpp", "an installed plugin is named 'lpp'"), ("scene", "installed plugins declare 'scene.cull_back_faces'")])
def test_names_in_use_are_refused(tmp_path, capsys, name, why):
    code, _, err = _new(capsys, name, "--dir", str(tmp_path / "out"))
    assert code == 2
    assert err.startswith(f"passkit: error: plugin new: the name '{name}' is taken (") and why in err and err.count("\n") == 1
    assert os.listdir(tmp_path) == []


def test_an_occupied_folder_is_refused_and_left_as_it_was(tmp_path, capsys):
    dest = tmp_path / "mine"
    dest.mkdir()
    (dest / "notes.txt").write_text("keep me")
    code, _, err = _new(capsys, "fx", "--dir", str(dest))
    assert code == 2
    assert err == f"passkit: error: plugin new: {dest} exists and is not empty; name a new or empty folder with --dir\n"
    assert _files(dest) == {"notes.txt"} and (dest / "notes.txt").read_text() == "keep me"
    assert os.listdir(tmp_path) == ["mine"]


def test_a_file_or_a_missing_parent_is_refused(tmp_path, capsys):
    (tmp_path / "file").write_text("")
    assert _new(capsys, "fx", "--dir", str(tmp_path / "file"))[2] == f"passkit: error: plugin new: {tmp_path / 'file'} exists and is not a folder\n"
    assert _new(capsys, "fx", "--dir", str(tmp_path / "no" / "dist"))[2] == f"passkit: error: plugin new: folder {tmp_path / 'no'} does not exist\n"
    assert os.listdir(tmp_path) == ["file"]


def test_a_failure_while_writing_leaves_nothing(tmp_path, registry, monkeypatch):
    def half_then_fail(values, out):
        (out / "pyproject.toml").write_text("partial")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(scaffold, "render_templates", half_then_fail)
    with pytest.raises(OSError):
        scaffold.new_plugin("fx", tmp_path / "dist", registry=registry)
    assert os.listdir(tmp_path) == []


# --------------------------------------------------------------------------- end to end: pip install -e, render, check, its tests


def _venv_seeing_this_interpreter(folder: Path) -> Path:
    """A virtual environment without pip whose ``sys.path`` ends with this interpreter's site folders."""
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(folder)], check=True, timeout=120)
    python = folder / "bin" / "python"
    child_site = subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"], capture_output=True, text=True, check=True).stdout.strip()
    ours = dict.fromkeys(sysconfig.get_paths()[k] for k in ("purelib", "platlib"))
    # addsitedir (not a bare path line) so this interpreter's own .pth files, passkit's editable install among them, apply too
    Path(child_site, "passkit_parent.pth").write_text("".join(f"import site; site.addsitedir({p!r})\n" for p in ours))
    return python


def _run(python: Path, *args: str, cwd: Path) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PYTEST_", "PASSKIT_DEBUG"))}
    return subprocess.run([str(python), *args], capture_output=True, text=True, timeout=300, cwd=cwd, env=env)


@pytest.mark.gl
@pytest.mark.slow
def test_generated_distribution_installs_renders_checks_and_passes_its_tests(tmp_path, capsys):
    code, _, err = _new(capsys, "fx", "--dir", str(tmp_path / "passkit-fx"))
    assert code == 0, err
    dist = tmp_path / "passkit-fx"
    python = _venv_seeing_this_interpreter(tmp_path / "venv")
    pip_install(["-e", str(dist)], "the generated passkit-fx", python=python)

    plugins = _run(python, "-m", "passkit", "plugins", cwd=tmp_path)
    assert plugins.returncode == 0, plugins.stderr
    assert any(line.split()[:4] == ["fx", "passkit_fx", "(passkit-fx)", "API"] for line in plugins.stdout.splitlines()), plugins.stdout

    for pipeline in ("lpp", "fx.demo"):
        out = _run(python, "-m", "passkit", "render", str(BASIC), "--pipeline", pipeline, "-o", f"{pipeline}.png", cwd=tmp_path)
        assert out.returncode == 0 and out.stdout.strip().endswith(f"{pipeline}.png"), out.stderr
    base, demo = (image.decode_8bit((tmp_path / f"{p}.png").read_bytes(), p)[..., :3] / 255.0 for p in ("lpp", "fx.demo"))
    assert np.abs(demo - base).max(axis=-1).mean() > 0.1  # the false colour is in the picture
    sky = base.max(axis=-1) == 0.0  # black behind the floor in lpp: the bottom of the ramp (blue) at opacity 0.5
    assert sky.mean() > 0.1
    np.testing.assert_allclose(demo[sky], np.broadcast_to([0.0, 0.0, 0.5], demo[sky].shape), atol=1.5 / 255)

    check = _run(python, "-m", "passkit", "check", str(BASIC), "--pipeline", "fx.demo", cwd=tmp_path)
    assert check.returncode == 0, check.stderr
    assert check.stdout.startswith("ok: pipeline 'fx.demo' under profile 'iphone4s' (glsl_es_100)"), check.stdout

    tests = _run(python, "-m", "pytest", "-q", "-p", "no:cacheprovider", str(dist / "tests"), cwd=tmp_path)
    assert tests.returncode == 0, tests.stdout + tests.stderr
    assert tests.stdout.strip().splitlines()[-1].startswith("10 passed"), tests.stdout

    # its matrix file: new cells, accepted, then every cell passes
    first = _run(python, "-m", "passkit", "matrix", "run", str(dist / "matrix.toml"), "--out", "run1", "--workers", "0", cwd=tmp_path)
    assert first.returncode == 1 and "6 cells: 6 new" in first.stdout, first.stdout + first.stderr
    accept = _run(python, "-m", "passkit", "matrix", "accept", "run1", cwd=tmp_path)
    assert accept.returncode == 0, accept.stderr
    again = _run(python, "-m", "passkit", "matrix", "run", str(dist / "matrix.toml"), "--out", "run2", "--workers", "0", cwd=tmp_path)
    assert again.returncode == 0 and "6 cells: 6 pass" in again.stdout, again.stdout + again.stderr
