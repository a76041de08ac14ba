"""``passkit plugin new NAME``: write a ready third-party plugin distribution from templates.

The templates are package data, ``passkit/templates/plugin/``: each ``*.tmpl``
file is a :class:`string.Template` (``$name``, ``${package}``, ...; ``$$`` is a
literal dollar), its path too, with ``.tmpl`` dropped and a leading ``dot-``
turned into ``.`` (package data globs skip dot files). What they make, and
where an author goes from there: ``docs/plugin_new.md``.

The distribution is written into a temporary folder beside its destination
and renamed into place at the end, so a failure leaves nothing behind; a
destination that exists and is not an empty folder is refused, as is a name
that is not a lowercase identifier or that an installed plugin already uses.
"""

from __future__ import annotations

import importlib.util
import json
import os
import re
import shutil
import string
import tempfile
from pathlib import Path

from passkit.errors import PasskitError

TEMPLATES = Path(__file__).resolve().parent / "templates" / "plugin"
#: A plugin name: the entry-point name, the ``passkit_<name>`` package and the ``<name>.`` prefix of
#: its passes, pipelines and settings. Lowercase so that all three agree on every file system.
NAME_RULE = re.compile(r"[a-z][a-z0-9]*(_[a-z0-9]+)*")
#: The pipeline whose passes the generated demo runs before the example pass.
BASE_PIPELINE = "lpp"


def check_name(name: str) -> None:
    """Refuse a name that is not a lowercase identifier (``[a-z][a-z0-9_]*``, no ``__``, no trailing ``_``)."""
    if not NAME_RULE.fullmatch(name):
        raise PasskitError(
            f"plugin new: {name!r} is not a plugin name: use a lowercase Python identifier such as 'glow' or 'my_fx' "
            "(letters, digits and single underscores, starting with a letter)"
        )


def _check_free(name: str, registry) -> None:
    """Refuse a name an installed plugin uses: its entry point, its package, or its passes' prefix."""
    package = f"passkit_{name}"
    owned = {*registry.passes, *registry.pipelines, *registry.modifiers, *registry.declared_settings()}
    prefixed = sorted(k for k in owned if k.split(".", 1)[0] == name)
    reasons = [
        *([f"an installed plugin is named '{name}'"] if name in registry.plugins else []),
        *([f"module {package} is importable"] if importlib.util.find_spec(package) is not None else []),
        *([f"installed plugins declare '{prefixed[0]}'"] if prefixed else []),
    ]
    if reasons:
        raise PasskitError(f"plugin new: the name '{name}' is taken ({'; '.join(reasons)}); choose another")


def _destination(name: str, folder: str | Path | None) -> Path:
    dest = Path(folder) if folder is not None else Path(f"passkit-{name}")
    dest = dest.absolute()
    if dest.exists() and not dest.is_dir():
        raise PasskitError(f"plugin new: {dest} exists and is not a folder")
    if dest.is_dir() and any(dest.iterdir()):
        raise PasskitError(f"plugin new: {dest} exists and is not empty; name a new or empty folder with --dir")
    if not dest.parent.is_dir():
        raise PasskitError(f"plugin new: folder {dest.parent} does not exist")
    return dest


def _python_tuple(items: tuple[str, ...], indent: str = "    ") -> str:
    """A tuple literal, one item a line (the generated code lists the base pipeline's passes)."""
    return "(\n" + "".join(f"{indent}{json.dumps(item)},\n" for item in items) + ")"


def template_values(name: str, registry) -> dict[str, str]:
    """The substitutions of the templates for plugin ``name``, from this passkit and its installed plugins."""
    import passkit

    version = passkit.__version__.split("+")[0]
    major_minor = ".".join(version.split(".")[:2])
    return {
        "name": name,
        "package": f"passkit_{name}",
        "dist": f"passkit-{name}",
        "api_version": passkit.API_VERSION,
        "passkit_version": version,
        "passkit_requirement": f"passkit>={major_minor}" if major_minor != "0.0" else "passkit",
        "base_pipeline": BASE_PIPELINE,
        "base_passes": _python_tuple(registry.pipeline(BASE_PIPELINE).passes),
    }


def render_templates(values: dict[str, str], out: Path) -> list[Path]:
    """Write every template under ``out`` with ``values`` substituted; the files written, relative to ``out``."""
    written = []
    for src in sorted(TEMPLATES.rglob("*.tmpl")):
        rel = string.Template(src.relative_to(TEMPLATES).as_posix()).substitute(values).removesuffix(".tmpl")
        parts = [("." + p[4:]) if p.startswith("dot-") else p for p in rel.split("/")]
        target = out.joinpath(*parts)
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_text(string.Template(src.read_text()).substitute(values))
        written.append(target.relative_to(out))
    return written


def new_plugin(name: str, folder: str | Path | None = None, registry=None) -> Path:
    """Write the distribution ``passkit-<name>`` into ``folder`` (default ``./passkit-<name>``); its path.

    ``registry``: the installed plugins (default: discovered), for the base
    pipeline's passes and the names already taken. :class:`PasskitError` for
    a bad or taken name or a destination that is not a new or empty folder;
    then nothing is written.
    """
    check_name(name)
    dest = _destination(name, folder)
    if registry is None:
        from passkit.core.registry import build_registry

        registry = build_registry()
    _check_free(name, registry)
    values = template_values(name, registry)
    work = Path(tempfile.mkdtemp(prefix=f".{dest.name}.", dir=dest.parent))
    try:
        render_templates(values, work)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(work, 0o777 & ~umask)  # mkdtemp's folder is private; the distribution is not
        try:
            os.rename(work, dest)  # atomic; replaces an empty folder, refuses one that filled up meanwhile
        except OSError as err:
            raise PasskitError(f"plugin new: cannot move the distribution into {dest}: {err.strerror}") from None
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return dest
