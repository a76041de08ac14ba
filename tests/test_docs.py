"""The README is a README (the two commands first, at most 250 lines, reference in docs/), and user-facing text
cites the blog posts by title, never as "the seed" or "the post", nor files outside the repository."""

from __future__ import annotations

import re
from pathlib import Path

from passkit.core.registry import build_registry

ROOT = Path(__file__).resolve().parents[1]
FORBIDDEN = re.compile(r"\bthe seed\b|\bseed post\b|\bthe post's\b|\bthe post measured\b|\.\./shared|\bthe issue\b", re.I)


def test_readme_opens_with_the_two_commands_and_stays_short():
    text = (ROOT / "README.md").read_text()
    blocks = re.findall(r"```sh\n(.*?)```", text, re.S)
    assert blocks[0].strip() == "pip install -e . && passkit render stages/iphone_demo.usda -o iphone_demo.png"
    assert blocks[1].strip() == "pip install -e '.[test]' && python -m pytest -q"
    assert text.index(blocks[0]) < text.index("## What it is")
    assert text.count("\n") <= 250


def test_every_document_the_readme_links_exists():
    text = (ROOT / "README.md").read_text()
    linked = set(re.findall(r"`(docs/[\w.]+\.md)`", text))
    assert len(linked) >= 12
    assert all((ROOT / doc).is_file() for doc in linked), sorted(d for d in linked if not (ROOT / d).is_file())


def test_user_facing_text_cites_the_posts_by_title():
    texts = {str(p.relative_to(ROOT)): p.read_text() for p in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]}
    texts.update({str(p.relative_to(ROOT)): p.read_text() for p in sorted((ROOT / "passkit" / "core" / "profiles").glob("*.toml"))})
    registry = build_registry()
    for key, setting in registry.declared_settings().items():
        texts[f"setting {key}"] = setting.doc
    for name, cls in registry.passes.items():
        texts[f"pass {name}"] = (cls.description or "") + (cls.__doc__ or "")
    found = [f"{where}: {m.group(0)!r}" for where, text in texts.items() for m in FORBIDDEN.finditer(text)]
    assert not found, "\n".join(found)
