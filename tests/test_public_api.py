"""The plugin contract is one checked list: ``passkit.PUBLIC_MODULES`` and each module's ``__all__``.

* every public module declares ``__all__``, naming only what it defines or re-exports from the API;
* docs/plugins.md's table of public modules is that list, name for name;
* the shipped plugins, the test plugin and the distribution ``passkit plugin new`` writes import (and use
  through module attributes) nothing else: never ``passkit.core``, never a name outside a module's ``__all__``,
  never another plugin's package;
* each protocol of ``passkit.contract`` has the core class implementing it, method for method with the same
  parameters, kinds and defaults (``inspect.signature``), and the objects handed to a pass satisfy them;
* docs/plugins.md's API versions, example output and error messages follow ``hookspecs.API_VERSION``;
* a public module imported alone loads no ``passkit.core`` module.
"""

from __future__ import annotations

import ast
import dataclasses
import importlib
import inspect
import json
import re
import subprocess
import sys
import textwrap
import types
from pathlib import Path

import pytest
from pxr import Usd
from scenes import tiny_profile

import passkit
from passkit import contract, hookspecs
from passkit.cli import main
from passkit.core.registry import build_registry, check_api_version
from passkit.core.renderer import Session
from passkit.errors import PasskitError

ROOT = Path(__file__).resolve().parents[1]
PLUGINS_DOC = ROOT / "docs" / "plugins.md"
PLUGIN_SOURCES = [ROOT / "plugins", ROOT / "tests" / "testplugin" / "passkit_testplugin"]
#: module -> the names of its ``__all__``: what a plugin may import
PUBLIC = {name: tuple(importlib.import_module(name).__all__) for name in passkit.PUBLIC_MODULES}
#: each protocol of passkit.contract -> the core class that implements it
IMPLEMENTATIONS = {
    "Builder": "passkit.core.graph.compile:PassBuilder",
    "Context": "passkit.core.gpu.frame:PassContext",
    "SettingsView": "passkit.core.config.settings:Settings",
    "ProfileView": "passkit.core.config.profile:Profile",
    "Geometry": "passkit.core.gpu.geometry:SceneGeometry",
    "Shape": "passkit.core.gpu.geometry:InstancedShape",
    "Stencil": "passkit.core.gpu.stencil:Stencil",
}


# --------------------------------------------------------------------------- the import check


def _is_passkit(module: str) -> bool:
    return module == "passkit" or module.startswith("passkit.")


def _not_public(module: str) -> str:
    return f"{module} is the implementation" if module.split(".")[:2] == ["passkit", "core"] else f"{module} is not a public module"


def api_violations(source: str, filename: str, own: str = "") -> list[str]:
    """``file:line: why`` for every use of passkit outside the plugin API in a Python source.

    Checked: ``import passkit.x`` (``x`` public), ``from passkit.x import y`` (``y`` in ``passkit.x.__all__``
    or itself a public module) at any depth, attributes of the names those bind (``passkit.x.y``,
    ``module.y`` after ``from passkit import module``), and imports of a plugin package (``passkit_*``)
    other than ``own``, the plugin's own. Relative imports are the plugin's own package.
    """
    tree = ast.parse(source, filename)
    out: list[str] = []
    bound: dict[str, str] = {}  # local name -> the public module it names

    def bad(node: ast.AST, why: str) -> None:
        out.append(f"{filename}:{node.lineno}: {why}")

    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            modules = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0:
            modules = [node.module or ""]
        else:
            continue
        for module in modules:
            package = module.split(".")[0]
            if package.startswith("passkit_") and package != own:
                bad(node, f"import {module}: another plugin's package (plugins meet through the graph's resources and interfaces)")
        if isinstance(node, ast.Import):
            for alias in node.names:
                if not _is_passkit(alias.name):
                    continue
                if alias.name not in PUBLIC:
                    bad(node, f"import {alias.name}: {_not_public(alias.name)}")
                elif alias.asname:
                    bound[alias.asname] = alias.name
                else:
                    bound["passkit"] = "passkit"
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module and _is_passkit(node.module):
            for alias in node.names:
                full = f"{node.module}.{alias.name}"
                if full in PUBLIC:
                    bound[alias.asname or alias.name] = full
                elif full.split(".")[:2] == ["passkit", "core"]:
                    bad(node, f"from {node.module} import {alias.name}: {_not_public(node.module if node.module != 'passkit' else full)}")
                elif node.module not in PUBLIC:
                    bad(node, f"from {node.module} import {alias.name}: {_not_public(node.module)}")
                elif alias.name not in PUBLIC[node.module]:
                    bad(node, f"from {node.module} import {alias.name}: {alias.name} is not in {node.module}.__all__")

    def module_of(expr: ast.AST) -> str | None:
        if isinstance(expr, ast.Name):
            return bound.get(expr.id)
        if isinstance(expr, ast.Attribute):
            parent = module_of(expr.value)
            return f"{parent}.{expr.attr}" if parent and f"{parent}.{expr.attr}" in PUBLIC else None
        return None

    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute):
            module = module_of(node.value)
            if module and node.attr not in PUBLIC[module] and f"{module}.{node.attr}" not in PUBLIC:
                full = f"{module}.{node.attr}"
                why = _not_public(full) if full.startswith("passkit.core") else f"{node.attr} is not in {module}.__all__"
                bad(node, f"{ast.unparse(node)}: {why}")
    return out


def _scan(folder: Path, own: str) -> tuple[list[str], int]:
    paths = sorted(folder.rglob("*.py"))
    base = ROOT if folder.is_relative_to(ROOT) else folder.parent
    found = [v for path in paths for v in api_violations(path.read_text(), str(path.relative_to(base)), own)]
    return found, len(paths)


def test_shipped_plugins_import_only_the_public_api():
    found, scanned = [], 0
    for folder in PLUGIN_SOURCES:
        for package in [folder] if folder.name.startswith("passkit_") else sorted(p for p in folder.iterdir() if p.is_dir()):
            violations, count = _scan(package, package.name if package.name.startswith("passkit_") else f"passkit_{package.name}")
            found += violations
            scanned += count
    assert not found, "plugins use passkit outside PUBLIC_MODULES / __all__:\n" + "\n".join(found)
    assert scanned > 15  # the scan saw the plugins


def test_the_plugin_new_template_imports_only_the_public_api(tmp_path, capsys):
    assert main(["plugin", "new", "fx", "--dir", str(tmp_path / "passkit-fx")]) == 0, capsys.readouterr().err
    found, scanned = _scan(tmp_path / "passkit-fx", "passkit_fx")
    assert not found, "the `passkit plugin new` template uses passkit outside the API:\n" + "\n".join(found)
    assert scanned >= 4  # __init__, example, twin and the test


@pytest.mark.parametrize(
    "source, why",
    [
        ("from passkit.core.graph import PassBuilder", "passkit.core.graph is the implementation"),
        ("import passkit.core.frame", "passkit.core.frame is the implementation"),
        ("from passkit import core", "passkit.core is the implementation"),
        ("from passkit.scaffold import new_plugin", "passkit.scaffold is not a public module"),
        ("import passkit.cli as cli", "passkit.cli is not a public module"),
        ("from passkit.stage import tf_message", "tf_message is not in passkit.stage.__all__"),
        ("from passkit import scene_formatt", "scene_formatt is not in passkit.__all__"),
        ("def f():\n    from passkit.lighting import _nothing\n", "_nothing is not in passkit.lighting.__all__"),
        ("import passkit\nx = passkit.core.renderer", "passkit.core is the implementation"),
        ("import passkit\nx = passkit.shadows.NOT_THERE", "NOT_THERE is not in passkit.shadows.__all__"),
        ("from passkit import surface_model\nx = surface_model.PREVIEW_X", "PREVIEW_X is not in passkit.surface_model.__all__"),
        ("import passkit.dome as d\nd.Z_POLES", "Z_POLES is not in passkit.dome.__all__"),
        ("from passkit_lpp.encoding import encode_normal", "another plugin's package"),
    ],
)
def test_the_import_check_refuses_what_is_outside_the_api(source, why):
    (found,) = api_violations(source, "plugin.py", "passkit_mine")
    assert why in found and found.startswith("plugin.py:"), found


def test_the_import_check_accepts_the_api():
    source = (
        "import passkit\nimport passkit.shadows\nfrom passkit import Pass, surface_model, hookimpl\n"
        "from passkit.schema import values\nfrom passkit.vectors import cross as x\nfrom . import own\nimport passkit_mine.twin\n"
        "a = passkit.shadows.MASK, passkit.Size.internal(), surface_model.SETTINGS, values.value, passkit.model.Scene\n"
    )
    assert api_violations(source, "plugin.py", "passkit_mine") == []


# --------------------------------------------------------------------------- the list and the __all__s


def _module_statements(body: list[ast.stmt]):
    """Top-level statements, looking into if/try blocks but not into functions or classes."""
    for node in body:
        yield node
        if isinstance(node, (ast.If, ast.Try)):
            for block in ("body", "orelse", "finalbody"):
                yield from _module_statements(getattr(node, block, []))
        if isinstance(node, ast.Try):
            for handler in node.handlers:
                yield from _module_statements(handler.body)


@pytest.mark.parametrize("module", passkit.PUBLIC_MODULES)
def test_every_public_module_declares_what_it_exports(module):
    """``__all__`` exists, has no repeats, and each name is defined in the module or is a public name it imports."""
    mod = importlib.import_module(module)
    names = mod.__all__
    assert isinstance(names, list) and names and all(isinstance(n, str) for n in names), module
    assert len(set(names)) == len(names), f"{module}.__all__ repeats a name"
    defined, imported = set(), {}
    for node in _module_statements(ast.parse(Path(mod.__file__).read_text()).body):
        if isinstance(node, (ast.FunctionDef, ast.ClassDef)):
            defined.add(node.name)
        elif isinstance(node, ast.Assign):
            defined.update(n.id for t in node.targets for n in ast.walk(t) if isinstance(n, ast.Name))
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            defined.add(node.target.id)
        elif isinstance(node, ast.ImportFrom) and node.module:
            imported.update({a.asname or a.name: (node.module, a.name) for a in node.names})
    for name in names:
        assert hasattr(mod, name), f"{module}.__all__ names {name}, which it lacks"
        if name in defined:
            continue
        origin, original = imported.get(name, ("?", name))
        if origin.startswith("passkit._"):
            continue  # a private module of the package (passkit._version)
        assert origin in PUBLIC and original in PUBLIC[origin], (
            f"{module}.__all__ names {name}, neither defined there nor a public name of a public module (from {origin})"
        )


def test_every_hook_is_public():
    hooks = {name for name, value in vars(hookspecs).items() if hasattr(value, "passkit_spec")}
    assert len(hooks) >= 4 and hooks <= set(hookspecs.__all__)


def _public_modules_table() -> list[tuple[str, list[str]]]:
    """(module, names) of each row of docs/plugins.md's table of public modules."""
    text = PLUGINS_DOC.read_text()
    section = text[text.index("### What to import"):]
    section = section[: section.index("\n### ", 1)]
    rows = []
    for line in section.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")] if line.startswith("|") else []
        if len(cells) == 3 and re.fullmatch(r"`passkit[\w.]*`", cells[0]):
            rows.append((cells[0].strip("`"), re.findall(r"`([^`]+)`", cells[2])))
    return rows


def test_the_docs_list_the_public_modules_and_their_names():
    rows = _public_modules_table()
    assert [module for module, _ in rows] == list(passkit.PUBLIC_MODULES), (
        f"docs/plugins.md lists {[module for module, _ in rows]}, passkit.PUBLIC_MODULES is {list(passkit.PUBLIC_MODULES)}"
    )
    for module, names in rows:
        assert len(names) == len(set(names)), f"docs/plugins.md repeats a name of {module}"
        assert set(names) == set(PUBLIC[module]), (
            f"docs/plugins.md's names of {module} differ from its __all__: "
            f"missing {sorted(set(PUBLIC[module]) - set(names))}, extra {sorted(set(names) - set(PUBLIC[module]))}; "
            f"its names cell: {', '.join(f'`{n}`' for n in PUBLIC[module])}"
        )


@pytest.mark.parametrize("module", [*passkit.PUBLIC_MODULES, "passkit.scaffold"])
def test_public_module_alone_loads_no_core_module(module):
    """Each public module (and ``passkit.scaffold``, which ``passkit plugin new`` loads before any render),
    imported first in a fresh interpreter, pulls in no ``passkit.core`` module: no circle."""
    code = f"import sys, json, {module}; print(json.dumps(sorted(m for m in sys.modules if m.startswith('passkit'))))"
    loaded = json.loads(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout)
    assert module in loaded
    assert not [m for m in loaded if m.startswith("passkit.core")], loaded


# --------------------------------------------------------------------------- the protocols


def _protocols() -> dict[str, type]:
    return {name: getattr(contract, name) for name in contract.__all__ if getattr(getattr(contract, name), "_is_protocol", False)}


def _members(protocol: type) -> tuple[list[str], list[str]]:
    """(methods and properties, data attributes) a protocol's own class body declares."""
    source = Path(inspect.getsourcefile(protocol)).read_text()
    (cls,) = [n for n in ast.parse(source).body if isinstance(n, ast.ClassDef) and n.name == protocol.__name__]
    methods = [n.name for n in cls.body if isinstance(n, ast.FunctionDef)]
    data = [n.target.id for n in cls.body if isinstance(n, ast.AnnAssign) and isinstance(n.target, ast.Name)]
    return methods, data


def _implementation(protocol: str) -> type:
    module, name = IMPLEMENTATIONS[protocol].split(":")
    return getattr(importlib.import_module(module), name)


def _parameters(fn) -> list[tuple[str, str, object]]:
    """(name, kind, default) of each parameter: what a caller relies on (annotations are documentation)."""
    return [(p.name, p.kind.name, p.default) for p in inspect.signature(fn).parameters.values()]


def _assigned_in_init(cls: type) -> set[str]:
    init = inspect.getattr_static(cls, "__init__")
    try:
        tree = ast.parse(textwrap.dedent(inspect.getsource(init)))
    except (OSError, TypeError):  # object.__init__, or one a decorator generated (dataclasses: their fields count)
        return set()
    return {t.attr for n in ast.walk(tree) if isinstance(n, (ast.Assign, ast.AnnAssign))
            for t in (n.targets if isinstance(n, ast.Assign) else [n.target])
            if isinstance(t, ast.Attribute) and isinstance(t.value, ast.Name) and t.value.id == "self"}


def test_every_protocol_has_its_implementation():
    assert set(_protocols()) == set(IMPLEMENTATIONS), "a protocol of passkit.contract without a core class, or the reverse"


@pytest.mark.parametrize("protocol", sorted(IMPLEMENTATIONS))
def test_the_core_implements_each_protocol_method_as_declared(protocol):
    """Every method the protocol declares exists on the core class with the same parameters, kinds and defaults;
    a property stays a property; every data attribute is a field, a class attribute or set in ``__init__``."""
    proto, impl = _protocols()[protocol], _implementation(protocol)
    methods, data = _members(proto)
    assert methods or data, protocol
    for name in methods:
        declared = inspect.getattr_static(proto, name)
        where = f"{protocol}.{name} (core: {impl.__module__}.{impl.__qualname__})"
        try:
            actual = inspect.getattr_static(impl, name)
        except AttributeError:
            pytest.fail(f"{where} is missing")
        if isinstance(declared, property):
            assert isinstance(actual, property), f"{where}: a property in the protocol, not in the core"
            continue
        assert callable(actual) and not isinstance(actual, property), f"{where}: a method in the protocol, not in the core"
        assert _parameters(actual) == _parameters(declared), (
            f"{where}: the core takes {inspect.signature(actual)}, the protocol declares {inspect.signature(declared)}"
        )
    fields = {f.name for f in dataclasses.fields(impl)} if dataclasses.is_dataclass(impl) else set()
    for name in data:
        has = name in fields or hasattr(impl, name) or name in _assigned_in_init(impl)
        assert has, f"{protocol}.{name}: {impl.__qualname__} neither declares nor sets it"


def test_the_signature_check_sees_a_difference():
    """The comparison is not vacuous: a keyword-only parameter made positional, or a dropped default, differs."""

    class Loose:
        def create(self, name, format, size, view="color", encoding=None): ...

        def consume(self, name, *, optional=True): ...

    assert _parameters(Loose.create) != _parameters(contract.Builder.create)
    assert _parameters(Loose.consume) != _parameters(contract.Builder.consume)
    assert _parameters(_implementation("Builder").create) == _parameters(contract.Builder.create)


def _section(title: str) -> str:
    text = PLUGINS_DOC.read_text()
    section = text[text.index(title):]
    return section[: section.index("\n### ", 1)]


def _call_parameters(args: str) -> list[str]:
    """``"a, b=[1, 2], *, c=None, **d"`` -> ``["a", "b", "c", "d"]``."""
    parts = [a.strip() for a in re.split(r",(?![^\[(]*[\])])", args) if a.strip() not in ("", "*")]
    return [a.split("=")[0].strip().lstrip("*") for a in parts]


def _documented_calls(title: str) -> tuple[dict[str, list[str]], set[str]]:
    """(call -> parameter names, names mentioned) of a docs/plugins.md section: the calls its table spells out in
    its first column (`name(a, b=1)`, `ctx.name(...)`), and every `name(` / `ctx.name` of the table or the prose
    around it (where members kept for older plugins are listed)."""
    section = _section(title)
    calls, mentioned = {}, set()
    for line in section.splitlines():
        if line.startswith("| `"):
            for m in re.finditer(r"`(ctx\.)?(\w+)\(([^`]*)\)`", line.strip("|").split(" | ")[0]):
                calls[m[2]] = _call_parameters(m[3])
    mentioned.update(re.findall(r"`ctx\.(\w+)\b(?!\.)", section))
    mentioned.update(re.findall(r"^\| `(\w+)\(", section, re.M))
    return calls, mentioned | set(calls)


@pytest.mark.parametrize("title, protocol", [("### The builder", "Builder"), ("### The context", "Context")])
def test_the_docs_tables_list_every_call_with_its_parameters(title, protocol):
    """docs/plugins.md's builder and context sections name each protocol method and attribute; the calls their
    tables spell out take the protocol's parameters in order; nothing they name is missing from the protocol."""
    proto = _protocols()[protocol]
    methods, data = _members(proto)
    calls, mentioned = _documented_calls(title)
    members = {*methods, *data}
    assert members <= mentioned | {"pass_name"}, f"{title}: undocumented {sorted(members - mentioned - {'pass_name'})}"
    assert set(calls) <= members, f"{title}: documents {sorted(set(calls) - members)}, which {protocol} lacks"
    for name, documented in calls.items():
        params = list(inspect.signature(getattr(proto, name)).parameters)[1:]
        assert documented == params, f"{title}: {name}({', '.join(documented)}) documented, {protocol}.{name} takes {params}"


@pytest.mark.parametrize("member, protocol", [("ctx.geometry", "Geometry"), ("ctx.stencil", "Stencil")])
def test_the_context_table_describes_the_geometry_and_the_stencil(member, protocol):
    """The context section names each method and attribute of ``ctx.geometry`` / ``ctx.stencil`` (in their row,
    or as ``ctx.geometry.name(...)`` in the prose), and where it spells out a call's parameters they are the
    protocol's."""
    section = _section("### The context")
    (row,) = [line for line in section.splitlines() if line.startswith(f"| `{member}` |")]
    proto = _protocols()[protocol]
    methods, data = _members(proto)
    for name in [*methods, *data]:
        assert re.search(rf"`{name}[`(]", row) or f"`{member}.{name}" in section, f"docs/plugins.md's context section lacks {member}.{name}"
    for name, args in re.findall(r"`(?:ctx\.\w+\.)?(\w+)\(([^`]*)\)`", row + "\n" + "\n".join(re.findall(rf"`{re.escape(member)}\.\w+\([^`]*\)`", section))):
        if name in methods and args and args != "...":
            params = list(inspect.signature(getattr(proto, name)).parameters)[1:]
            assert _call_parameters(args) == params, f"{member}.{name}({args}): {protocol} takes {params}"


def test_the_hooks_table_lists_every_hook():
    text = PLUGINS_DOC.read_text()
    section = text[text.index("### Hooks"):]
    section = section[: section.index("\n### ", 1)]
    documented = re.findall(r"^\| `(\w+)\(\)` \|", section, re.M)
    hooks = [name for name, value in vars(hookspecs).items() if hasattr(value, "passkit_spec")]
    assert sorted(documented) == sorted(hooks)


def test_the_core_objects_handed_to_a_pass_satisfy_the_protocols(tmp_path, gl):
    """A pass records what setup and execute are handed; each object satisfies its protocol at run time."""
    seen = {}

    class Probe(passkit.Pass):
        name = "probe.grey"
        description = "records its builder, settings, profile and context"

        def setup(self, builder, settings, profile):
            seen.update(builder=builder, settings=settings, profile=profile)
            builder.create("probe", "rgba8", passkit.Size.internal(), encoding=passkit.Encoding(0.5))
            builder.framebuffer("out", color=["probe"])
            builder.side_effect()

        def execute(self, ctx, scene):
            seen.update(ctx=ctx, encoding=ctx.encoding("probe"))
            ctx.framebuffer("out").use()

    registry = build_registry()
    registry.passes[Probe.name] = Probe
    registry.pipelines["probe"] = passkit.Pipeline("probe", ("probe.grey",))
    stage = Usd.Stage.CreateNew(str(tmp_path / "empty.usda"))
    stage.GetRootLayer().Save()
    session = Session(str(tmp_path / "empty.usda"), str(tiny_profile(tmp_path)), "probe", registry=registry)
    try:
        graph = session.compile()
        session.prepare(graph)
        session.draw(graph, session.scene_at(session.default_time()))
    finally:
        session.close()
    assert isinstance(seen["builder"], contract.Builder)
    assert isinstance(seen["settings"], contract.SettingsView)
    assert isinstance(seen["profile"], contract.ProfileView)
    assert isinstance(seen["ctx"], contract.Context)
    assert isinstance(seen["ctx"].geometry, contract.Geometry) and isinstance(seen["ctx"].stencil, contract.Stencil)
    assert seen["encoding"] == passkit.Encoding(0.5)  # create(..., encoding=) reached the context
    assert not isinstance(object(), contract.Builder)  # the check is not vacuous


# --------------------------------------------------------------------------- the documented version


def test_the_docs_show_the_current_api_version(capsys):
    """Declarations, the ``passkit plugins`` example and the refusal messages in docs/plugins.md are the real ones."""
    text = PLUGINS_DOC.read_text()
    version = hookspecs.API_VERSION
    declared = re.findall(r'PASSKIT_API = "([^"]*)"', text)
    assert len(declared) >= 3 and set(declared) == {version}, declared
    assert re.findall(r'today `"([^"]*)"`', text) == [version]
    assert re.findall(r"lists vignette, API (\S+)", text) == [version]

    assert main(["plugins"]) == 0
    listed = capsys.readouterr().out.splitlines()
    (example,) = re.findall(r"```\n\$ passkit plugins\n(.*?)```", text, re.S)
    shown = [line for line in example.splitlines() if line.strip() != "..."]
    assert len(shown) >= 3 and shown[-1] == listed[-1] == f"passkit plugin API {version}"
    assert set(shown) <= set(listed), f"docs/plugins.md shows {shown}, passkit plugins prints {listed}"

    major, minor = (int(n) for n in version.split("."))
    for name, value in (("future", f"{major}.{minor + 1}"), ("floaty", 1.0)):
        plugin = types.SimpleNamespace(PASSKIT_API=value)
        with pytest.raises(PasskitError) as err:
            check_api_version(plugin, name, f"passkit_{name}, distribution passkit-{name}")
        assert f"passkit: error: {err.value}\n" in text, f"docs/plugins.md lacks the refusal of {name}: {err.value}"
