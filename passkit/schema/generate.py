"""``python -m passkit.schema.generate [--check]``: the files made from ``schema.usda``.

1. ``resources/generatedSchema.usda`` and ``resources/plugInfo.json``: OpenUSD's
   own ``usdGenSchema`` (``pxr.Usd.usdGenSchema``, shipped with usd-core; it
   needs jinja2) run on ``schema.usda`` in a separate process (it must start
   before any schema registry is built), its plugInfo placeholders filled in
   for a resource-only plugin whose files sit beside plugInfo.json.
2. The schema reference block of ``docs/attributes.md``
   (:func:`passkit.schema.reference.markdown`), in a source tree.

``--check`` writes nothing and exits 1 naming every file that differs from
what it would write (the drift test runs it).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

from passkit.schema import PLUGIN_DIR, SOURCE
from passkit.schema.reference import BEGIN, END, markdown

DOCS = SOURCE.parents[2] / "docs" / "attributes.md"
GENERATED = ("generatedSchema.usda", "plugInfo.json")
#: usdGenSchema's plugInfo template placeholders, for a codeless (resource-only) plugin.
PLACEHOLDERS = {"@PLUG_INFO_LIBRARY_PATH@": "", "@PLUG_INFO_RESOURCE_PATH@": ".", "@PLUG_INFO_ROOT@": "."}


def run_usdgenschema() -> dict[str, str]:
    """usdGenSchema's two files for :data:`SOURCE`, by name, placeholders filled."""
    env = {k: v for k, v in os.environ.items() if k != "PXR_PLUGINPATH_NAME"}  # generate from the source alone
    with tempfile.TemporaryDirectory() as out:
        proc = subprocess.run([sys.executable, "-m", "pxr.Usd.usdGenSchema", str(SOURCE), out],
                              capture_output=True, text=True, env=env, check=False)
        if proc.returncode != 0:
            raise SystemExit(f"usdGenSchema failed on {SOURCE}:\n{proc.stdout}{proc.stderr}")
        files = {name: (Path(out) / name).read_text() for name in GENERATED}
    for key, value in PLACEHOLDERS.items():
        files["plugInfo.json"] = files["plugInfo.json"].replace(key, value)
    return files


def docs_with_reference(text: str) -> str:
    """``docs/attributes.md`` text with its generated block replaced by :func:`markdown`."""
    start, end = text.find(BEGIN), text.find(END)
    if start < 0 or end < start:
        raise SystemExit(f"{DOCS}: no generated block ({BEGIN!r} ... {END!r})")
    return text[:start] + markdown() + text[end + len(END) + 1:]


def wanted() -> dict[Path, str]:
    """Every generated file and the text it should hold."""
    files = {PLUGIN_DIR / name: text for name, text in run_usdgenschema().items()}
    if DOCS.exists():
        files[DOCS] = docs_with_reference(DOCS.read_text())
    return files


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m passkit.schema.generate", description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="write nothing; exit 1 if a generated file is out of date")
    args = parser.parse_args(argv)
    stale = []
    for path, text in wanted().items():
        if path.exists() and path.read_text() == text:
            continue
        stale.append(path)
        if not args.check:
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(text)
    for path in stale:
        print(f"{'out of date' if args.check else 'wrote'}: {path}")
    return 1 if args.check and stale else 0


if __name__ == "__main__":
    sys.exit(main())
