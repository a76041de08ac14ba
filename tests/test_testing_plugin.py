"""The ``passkit.testing`` pytest plugin, run as a plugin author and a CI would: pytest subprocesses in a fresh folder."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from matrices import ROOT, USER_PROFILE, small_stage, write_matrix

pytestmark = [pytest.mark.gl, pytest.mark.slow]

TIMEOUT_S = 300


def run_pytest(folder: Path, env: dict, *args) -> tuple[int, str]:
    """(exit code, output) of ``python -m pytest ARGS`` in ``folder`` (no cache folder left behind)."""
    proc = subprocess.run([sys.executable, "-m", "pytest", "-p", "no:cacheprovider", *map(str, args)], cwd=folder, env=env, capture_output=True, text=True, timeout=TIMEOUT_S)
    return proc.returncode, proc.stdout + proc.stderr


@pytest.fixture
def project(tmp_path, cli_env):
    """A plugin author's test folder: one small stage, a user profile, references in ``refs``; ``pytest(*args)`` runs there."""
    stage = small_stage(ROOT / "stages" / "basic.usda", tmp_path / "stages")
    (tmp_path / "iphone4s_ios7.toml").write_text(USER_PROFILE)
    (tmp_path / "pytest.ini").write_text("[pytest]\npasskit_references = refs\n")
    (tmp_path / "test_author.py").write_text(textwrap.dedent(f'''
        import pytest

        STAGE = {str(stage)!r}

        @pytest.mark.passkit_profiles("iphone4s", "desktop")
        def test_mrt_is_refused_on_the_phone(passkit_render, passkit_profile):
            result = passkit_render(STAGE, pipeline="testplugin.mrt_demo")
            if passkit_profile == "iphone4s":
                assert result.refused == "max_draw_buffers" and result.image is None
            else:
                assert result.refused is None and result.image.shape == (48, 64, 3)

        @pytest.mark.passkit_profiles("iphone4s", "iphone4s_ios7.toml")
        def test_forward_matches(passkit_render, passkit_assert_matches):
            result = passkit_render(STAGE, pipeline="forward", aovs=["shadow_mask"])
            assert result.radiance is not None and result.radiance.shape[2] == 3
            assert result.aovs["shadow_mask"].shape[:2] == result.radiance.shape[:2]
            passkit_assert_matches(result, "basic/forward")
        '''))

    return tmp_path, lambda *args: run_pytest(tmp_path, cli_env, "-q", *args)


def test_fixtures_refusal_as_result_marker_and_references(project):
    folder, pytest_ = project
    code, out = pytest_("test_author.py")
    assert code == 1, out
    assert "2 failed, 2 passed" in out and "--passkit-accept-new" in out
    assert "test_mrt_is_refused_on_the_phone[iphone4s]" not in out.split("short test summary")[-1]  # the refusal passed
    code, out = pytest_("test_author.py", "--passkit-accept-new")
    assert code == 0, out
    assert (folder / "refs" / "iphone4s" / "basic" / "forward.png").is_file()
    assert not (folder / "refs" / "iphone4s_ios7").exists()  # it agrees with the reference it inherits
    code, out = pytest_("test_author.py", "-vv")
    assert code == 0 and "test_forward_matches[iphone4s_ios7.toml] PASSED" in out, out


@pytest.fixture
def matrix_project(tmp_path, cli_env):
    path = write_matrix(tmp_path, stages=[ROOT / "stages" / "basic.usda", ROOT / "stages" / "sh_demo.usda"], profiles=("iphone4s", "desktop"))
    (tmp_path / "pytest.ini").write_text("[pytest]\n")

    return tmp_path, lambda *args: run_pytest(tmp_path, cli_env, "--passkit-matrix", path, *args)


def test_matrix_cells_are_items_accept_new_and_xdist(matrix_project):
    folder, pytest_ = matrix_project
    code, out = pytest_("-q")
    assert code == 1, out
    assert "6 failed, 2 passed" in out  # 6 new cells fail, the two expected refusals pass
    assert "basic/iphone4s/lpp/default/default: new, expected pass" in out
    code, out = pytest_("-q", "--passkit-accept-new")
    assert code == 0 and "8 passed" in out, out
    assert (folder / "references" / "desktop" / "sh_demo" / "testplugin.mrt_demo" / "default" / "default.png").is_file()
    code, out = pytest_("-q", "-n", "2", "--dist", "loadgroup")
    assert code == 0 and "8 passed" in out, out
    results = json.loads((folder / ".passkit" / "matrix-matrix" / "results.json").read_text())
    assert len(results["cells"]) == 8 and {c["outcome"] for c in results["cells"]} == {"pass", "refused"}
    code, out = pytest_("-q", "-k", "desktop and lpp")
    assert code == 0 and "2 passed" in out, out  # -k selects cells by id
