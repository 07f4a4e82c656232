"""The README is the front page (under 200 lines) and every link in it and in the pages points
at a file that exists; scripts/docs (run by scripts/test) builds the site itself."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = sorted((ROOT / "docs").rglob("*.md"))
LINK = re.compile(r"\]\(([^)#\s]+)(?:#[^)]*)?\)")


def test_the_readme_is_a_front_page() -> None:
    lines = (ROOT / "README.md").read_text(encoding="utf-8").splitlines()
    assert len(lines) < 200, len(lines)
    text = "\n".join(lines)
    assert text.index("scripts/demo") < text.index("## What you get")  # the two commands first
    assert "scripts/docs" in text


@pytest.mark.parametrize("page", [ROOT / "README.md", *PAGES], ids=lambda p: p.name)
def test_every_relative_link_points_at_a_file(page: Path) -> None:
    text = page.read_text(encoding="utf-8")
    missing = [
        target
        for target in LINK.findall(text)
        if "://" not in target and not (page.parent / target).exists()
    ]
    assert missing == [], f"{page.relative_to(ROOT)}: {missing}"


def test_every_page_is_in_the_site() -> None:
    """Each page under docs/ is named in a toctree of index.md (Sphinx warns otherwise, and
    scripts/docs fails on warnings; this says which page at once)."""
    index = (ROOT / "docs" / "index.md").read_text(encoding="utf-8")
    named = set(re.findall(r"^([a-z_/]+)$", index, re.M))
    pages = {p.relative_to(ROOT / "docs").with_suffix("").as_posix() for p in PAGES}
    assert pages - {"index"} == named
