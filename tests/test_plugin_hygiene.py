"""Plugin hygiene: misspelt hooks and plugin API versions refused at discovery, shared settings listed once, help that tells the truth.

Plugins here are hand-made installed distributions (a ``.dist-info`` with a
``passkit`` entry point plus a module) in a temporary folder on
``PYTHONPATH``, discovered exactly as a pip-installed plugin is, or objects
registered on a plugin manager in this process.
"""

from __future__ import annotations

import importlib
import json
import os
import subprocess
import sys
import textwrap
import types
from pathlib import Path

import pytest

import passkit
from passkit import PasskitError, hookspecs
from passkit.cli import main
from passkit.core.registry import API_ATTRIBUTE, api_compatible, build_registry, discover, parse_api_version, plugin_manager

from conftest import make_stage

TIMEOUT_S = 300  # a bound for a hung child, not a speed: a loaded 2-core machine took a CLI call past 30 s
MAJOR, MINOR = parse_api_version(passkit.API_VERSION)
HOOKS = sorted(n for n in dir(hookspecs) if n.startswith("passkit_"))

MISSPELT = """\
import passkit

PASSKIT_API = passkit.API_VERSION


@passkit.hookimpl
def passkit_passses():
    return []
"""


def add_dist(site: Path, entry: str, module: str, source: str, dist: str | None = None) -> Path:
    """Install (by hand) distribution ``dist`` whose ``passkit`` entry point ``entry`` names module ``module``."""
    dist = dist or f"passkit-{entry}"
    info = site / f"{dist.replace('-', '_')}-0.1.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {dist}\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(f"[passkit]\n{entry} = {module}\n")
    (site / f"{module}.py").write_text(textwrap.dedent(source))
    return site


@pytest.fixture
def site(tmp_path) -> Path:
    path = tmp_path / "site"
    path.mkdir()
    return path


@pytest.fixture
def on_path(site, monkeypatch) -> Path:
    """``site`` importable in this process (for :func:`discover`)."""
    monkeypatch.syspath_prepend(str(site))
    importlib.invalidate_caches()
    return site


def passkit_cli(site: Path, *args, cwd: Path | None = None) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PASSKIT_DEBUG")}
    env["PYTHONPATH"] = str(site)
    return subprocess.run(
        [sys.executable, "-m", "passkit", *map(str, args)], capture_output=True, text=True, timeout=TIMEOUT_S, env=env, cwd=cwd or site
    )


def one_error_line(proc: subprocess.CompletedProcess, *needles: str) -> str:
    """Exit 2, no traceback, nothing on stdout, exactly one ``passkit: error:`` line holding ``needles``."""
    assert proc.returncode == 2, (proc.returncode, proc.stdout, proc.stderr)
    assert "Traceback" not in proc.stderr
    assert proc.stdout == ""
    lines = proc.stderr.splitlines()
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("passkit: error: "), lines[0]
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])
    return lines[0]


def _pm_with(name: str, hooks: dict[str, object], **attributes):
    """A plugin manager holding one in-process plugin ``name``: hook name -> ``hookimpl`` options (or None)."""
    pm = plugin_manager()
    namespace = dict(attributes)
    for hook, opts in hooks.items():

        def impl():
            return []

        impl.__name__ = hook
        namespace[hook] = passkit.hookimpl(**(opts or {}))(impl)
    pm.register(types.SimpleNamespace(**namespace), name=name)
    return pm


# --------------------------------------------------------------------------- hook names


def test_misspelt_hook_is_refused_naming_hook_plugin_and_closest_hook():
    with pytest.raises(PasskitError) as info:
        build_registry(_pm_with("typo", {"passkit_passses": None}), {})
    assert str(info.value) == "plugin 'typo' implements unknown hook 'passkit_passses' (did you mean 'passkit_passes'?)"


def test_every_misspelt_hook_of_the_plugin_is_named_with_its_own_suggestion():
    pm = _pm_with("typos", {"passkit_pipeline": None, "passkit_stage_modifier": None, "passkit_passes": None})
    with pytest.raises(PasskitError) as info:
        build_registry(pm, {})
    msg = str(info.value)
    assert "unknown hooks 'passkit_pipeline' (did you mean 'passkit_pipelines'?)" in msg
    assert "'passkit_stage_modifier' (did you mean 'passkit_stage_modifiers'?)" in msg
    assert "'passkit_passes'" not in msg  # the real hook is not an unknown one


def test_unknown_hook_with_no_close_name_lists_the_real_hooks():
    with pytest.raises(PasskitError) as info:
        build_registry(_pm_with("odd", {"frobnicate": None}), {})
    msg = str(info.value)
    assert "unknown hook 'frobnicate'" in msg and "did you mean" not in msg
    assert msg.endswith(f"the passkit hooks are {', '.join(HOOKS)}")


def test_optional_hook_implementation_is_accepted():
    # pluggy's way of implementing a hook of a newer passkit on purpose
    reg = build_registry(_pm_with("forward_looking", {"passkit_future_hook": {"optionalhook": True}}), {})
    assert reg.passes == {}


def test_installed_plugin_with_a_misspelt_hook_is_named_with_its_distribution(on_path):
    add_dist(on_path, "typo", "passkit_typo_plugin_xyz", MISSPELT, dist="typo-dist")
    with pytest.raises(PasskitError) as info:
        discover()
    assert str(info.value) == (
        "plugin 'typo' (passkit_typo_plugin_xyz, distribution typo-dist) implements unknown hook "
        "'passkit_passses' (did you mean 'passkit_passes'?)"
    )


def _matrix(folder: Path, stage: Path) -> Path:
    path = folder / "matrix.toml"
    path.write_text(f'[matrix]\nname = "m"\nscenes = ["{stage.name}"]\nprofiles = ["iphone4s"]\npipelines = ["forward"]\nreferences = "refs"\n')
    return path


@pytest.mark.parametrize("command", ["plugins", "passes", "profiles", "render", "check", "graph", "bench", "matrix"])
def test_every_command_refuses_a_misspelt_hook_in_one_line(site, tmp_path, command):
    add_dist(site, "typo", "passkit_typo_plugin_xyz", MISSPELT)
    stage = make_stage(tmp_path)
    args = {
        "render": ["render", stage, "-o", tmp_path / "out.png"],
        "check": ["check", stage],
        "graph": ["graph", stage],
        "bench": ["bench", stage, "--frames", "1"],
        "matrix": ["matrix", "run", _matrix(tmp_path, stage), "--workers", "0", "--out", tmp_path / "run"],
    }.get(command, [command])
    proc = passkit_cli(site, *args, cwd=tmp_path)
    one_error_line(proc, "plugin 'typo'", "passkit_typo_plugin_xyz, distribution passkit-typo", "'passkit_passses'", "did you mean 'passkit_passes'?")
    assert not (tmp_path / "out.png").exists() and not (tmp_path / "run").exists()


def test_hook_implementation_with_arguments_is_one_line(site):
    add_dist(site, "argy", "passkit_argy_plugin_xyz", "import passkit\n\n@passkit.hookimpl\ndef passkit_passes(registry):\n    return []\n")
    one_error_line(passkit_cli(site, "plugins"), "plugin 'argy' (passkit_argy_plugin_xyz, distribution passkit-argy)", "passkit_passes(registry)")


# --------------------------------------------------------------------------- API versions


@pytest.mark.parametrize(
    "declared, provided, compatible",
    [
        ("1.0", "1.0", True),
        ("1.0", "1.3", True),  # written for an older minor: everything it uses is still there
        ("1.3", "1.3", True),
        ("1.9", "1.10", True),  # numbers, not strings
        ("1.10", "1.9", False),
        ("1.4", "1.3", False),  # needs something this passkit does not have yet
        ("2.0", "1.3", False),
        ("0.9", "1.3", False),  # a major change since
    ],
)
def test_api_compatibility_rule(declared, provided, compatible):
    assert api_compatible(declared, provided) is compatible


@pytest.mark.parametrize("text", ["1", "1.0.0", "v1.0", " 1.0", "1.x", "", 1.0, 1])
def test_malformed_api_version_is_rejected(text):
    with pytest.raises(ValueError, match="expected a 'MAJOR.MINOR' string"):
        parse_api_version(text)


def test_passkit_declares_its_api_version():
    assert passkit.API_VERSION == hookspecs.API_VERSION
    assert "API_VERSION" in passkit.__all__
    assert API_ATTRIBUTE == "PASSKIT_API"
    assert api_compatible(passkit.API_VERSION)


def test_builtin_and_test_plugins_declare_the_api_version(with_testplugin):
    pm, found = discover()
    assert {"csm", "footik", "forward", "lpp", "post", "shlight", "testplugin"} <= set(found)
    for name in found:
        assert getattr(pm.get_plugin(name), API_ATTRIBUTE, None) == passkit.API_VERSION, name


INCOMPATIBLE = [f"{MAJOR + 1}.0", f"{MAJOR}.{MINOR + 1}", *([f"{MAJOR - 1}.9"] if MAJOR else [])]


@pytest.mark.parametrize("declared", INCOMPATIBLE)
def test_incompatible_plugin_is_refused_in_one_line(site, declared):
    add_dist(site, "future", "passkit_future_plugin_xyz", f'import passkit\n\nPASSKIT_API = "{declared}"\n\n@passkit.hookimpl\ndef passkit_passes():\n    return []\n')
    one_error_line(
        passkit_cli(site, "passes"),
        "plugin 'future' (passkit_future_plugin_xyz, distribution passkit-future)",
        f"written for passkit plugin API {declared}",
        f"this passkit provides API {passkit.API_VERSION}",
    )


def test_api_version_is_checked_before_the_hooks(site):
    # a plugin for another major version may implement hooks this passkit does not know
    add_dist(site, "next", "passkit_next_plugin_xyz", f'import passkit\n\nPASSKIT_API = "{MAJOR + 1}.0"\n\n@passkit.hookimpl\ndef passkit_render_hooks(ctx):\n    return []\n')
    line = one_error_line(passkit_cli(site, "plugins"), f"written for passkit plugin API {MAJOR + 1}.0")
    assert "unknown hook" not in line and "passkit_render_hooks" not in line


def test_malformed_declaration_is_refused_in_one_line(site):
    add_dist(site, "floaty", "passkit_floaty_plugin_xyz", "import passkit\n\nPASSKIT_API = 1.0\n")
    one_error_line(passkit_cli(site, "plugins"), "plugin 'floaty'", "PASSKIT_API", "got 1.0")


def test_compatible_and_undeclared_plugins_are_accepted(site):
    older_minor = f"{MAJOR}.0"
    pass_source = """\
        import passkit

        {api}

        class P(passkit.Pass):
            name = "{name}.pass"
            description = "a pass of {name}"

        @passkit.hookimpl
        def passkit_passes():
            return [P]
        """
    add_dist(site, "current", "passkit_current_plugin_xyz", pass_source.format(api=f'PASSKIT_API = "{passkit.API_VERSION}"', name="current"))
    add_dist(site, "older", "passkit_older_plugin_xyz", pass_source.format(api=f'PASSKIT_API = "{older_minor}"', name="older"))
    add_dist(site, "silent", "passkit_silent_plugin_xyz", pass_source.format(api="", name="silent"))
    proc = passkit_cli(site, "plugins")
    assert proc.returncode == 0 and proc.stderr == "", proc.stderr
    rows = {line.split()[0]: line for line in proc.stdout.splitlines()}
    assert rows["current"].endswith(f"API {passkit.API_VERSION}")
    assert rows["older"].endswith(f"API {older_minor}")
    assert rows["silent"].endswith("API undeclared")
    assert proc.stdout.splitlines()[-1] == f"passkit plugin API {passkit.API_VERSION}"
    data = json.loads(passkit_cli(site, "passes", "--json").stdout)  # their passes are registered
    assert {"current.pass", "older.pass", "silent.pass"} <= {row["name"] for row in data["passes"]}


def test_in_process_plugin_declaring_an_incompatible_api_is_refused():
    pm = _pm_with("inproc", {"passkit_passes": None}, PASSKIT_API=f"{MAJOR + 1}.0")
    with pytest.raises(PasskitError, match=rf"plugin 'inproc' is written for passkit plugin API {MAJOR + 1}\.0; "):
        build_registry(pm, {})


# --------------------------------------------------------------------------- passkit passes


SHARING = """\
import passkit
from passkit import Setting

PASSKIT_API = passkit.API_VERSION
COMMON = (Setting("sharer.common", 1, "shared by a and b", kind=int), Setting("sharer.common2", "x", "also shared by a and b"))
BC = Setting("sharer.bc", 0.5, "shared by b and c", kind=float)


class A(passkit.Pass):
    name = "sharer.a"
    settings = COMMON


class B(passkit.Pass):
    name = "sharer.b"
    settings = (*COMMON, BC)


class C(passkit.Pass):
    name = "sharer.c"
    settings = (BC, Setting("sharer.own", True, "only c's", kind=bool))


@passkit.hookimpl
def passkit_passes():
    return [C, B, A]
"""


def test_passes_lists_a_shared_setting_once_with_the_passes_declaring_it(site):
    add_dist(site, "sharer", "passkit_sharer_plugin_xyz", SHARING)
    proc = passkit_cli(site, "passes")
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    for key in ("sharer.common", "sharer.common2", "sharer.bc", "sharer.own"):
        assert sum(line.startswith(f"    {key} = ") for line in lines) == 1, key

    def block(header: str) -> list[str]:
        start = lines.index(header)
        end = next((i for i in range(start + 1, len(lines)) if not lines[i].startswith("    ")), len(lines))
        return lines[start + 1 : end]

    def pass_block(name: str) -> list[str]:
        return block(next(line for line in lines if line.startswith(f"{name} ")))

    assert pass_block("sharer.a") == ["    + 2 settings shared with sharer.b (listed below)"]
    assert pass_block("sharer.b") == ["    + 2 settings shared with sharer.a (listed below)", "    + 1 setting shared with sharer.c (listed below)"]
    assert pass_block("sharer.c") == ["    sharer.own = True: only c's", "    + 1 setting shared with sharer.b (listed below)"]
    assert block("settings shared by sharer.a, sharer.b:") == ["    sharer.common = 1: shared by a and b", "    sharer.common2 = 'x': also shared by a and b"]
    assert block("settings shared by sharer.b, sharer.c:") == ["    sharer.bc = 0.5: shared by b and c"]

    data = json.loads(passkit_cli(site, "passes", "--json").stdout)
    assert data["settings"]["sharer.common"] == {"default": 1, "doc": "shared by a and b", "declared_by": ["sharer.a", "sharer.b"]}
    assert data["settings"]["sharer.bc"]["declared_by"] == ["sharer.b", "sharer.c"]
    assert data["settings"]["sharer.own"]["declared_by"] == ["sharer.c"]
    rows = {row["name"]: row for row in data["passes"]}
    assert rows["sharer.b"]["settings"] == ["sharer.common", "sharer.common2", "sharer.bc"]
    assert rows["sharer.b"]["kind"] == "pass" and rows["sharer.b"]["plugin"] == "sharer"


def test_passes_lists_every_declared_setting_exactly_once(capsys):
    assert main(["passes", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert main(["passes"]) == 0
    lines = capsys.readouterr().out.splitlines()
    declared = build_registry().declared_settings()
    assert set(data["settings"]) == set(declared)  # the stage modifiers' settings too
    assert {"footik.enable", "shlight.mode", "scene.default_light"} <= set(declared)
    for key in declared:
        assert sum(line.startswith(f"    {key} = ") for line in lines) == 1, key
    assert {"modifier"} == {row["kind"] for row in data["passes"] if row["name"] in ("footik", "shlight")}


# --------------------------------------------------------------------------- help that agrees with the code


def _help(*command: str, capsys) -> str:
    with pytest.raises(SystemExit) as info:
        main([*command, "--help"])
    assert info.value.code == 0
    return " ".join(capsys.readouterr().out.split())


@pytest.mark.parametrize("command", ["render", "check", "graph", "bench"])
def test_pipeline_help_names_the_real_default(command, capsys):
    text = _help(command, capsys=capsys)
    assert "--pipeline PIPELINE pipeline name (default: the render settings' passkit:pipeline, else the profile's pipeline" in text
    assert "else iphone4s" in text  # --profile


def test_default_pipeline_is_the_profile_s_as_the_help_says(tmp_path, capsys):
    stage = make_stage(tmp_path)
    own = make_stage(tmp_path, "own.usda", extra_settings_lines=('string passkit:pipeline = "forward"',))
    profile = tmp_path / "fwd.toml"
    profile.write_text('name = "fwd"\ninherits = "iphone4s"\npipeline = "forward"\n')
    shown = {}
    for key, args in {"builtin": [stage], "profile": [stage, "--profile", profile], "stage": [own]}.items():
        assert main(["graph", *map(str, args), "--json"]) == 0
        shown[key] = json.loads(capsys.readouterr().out)["pipeline"]
    assert shown == {"builtin": "lpp", "profile": "forward", "stage": "forward"}


def test_render_help_names_the_default_output_folder(tmp_path, capsys):
    assert "default: <stage stem>.png in the current folder" in _help("render", capsys=capsys)
