"""Rewrite the reference pages' generated tables from the graph specification.

Blocks between ``<!-- spec:NAME -->`` and ``<!-- /spec:NAME -->`` in the pages ``PAGES``
(docs/reference/topics.md, docs/reference/nodes.md) are replaced by
``airspring_graph.spec.doc_sections()[NAME]``; every block is in exactly one page, and
tests/test_wiring.py checks they are current.
Usage (in the environment of env.sh): ``python tools/doc_tables.py``.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

from airspring_graph.spec import doc_sections

DOCS = Path(__file__).resolve().parents[1] / "docs" / "reference"
PAGES = (DOCS / "topics.md", DOCS / "nodes.md")


def _pattern(name: str) -> re.Pattern[str]:
    return re.compile(rf"(<!-- spec:{name} -->\n)(?:.*?\n)?(<!-- /spec:{name} -->)", re.S)


def main(argv: list[str]) -> int:
    texts = {p: p.read_text(encoding="utf-8") for p in PAGES}
    for name, body in doc_sections().items():
        where = [p for p, t in texts.items() if _pattern(name).search(t)]
        if len(where) != 1:
            print(
                f"block spec:{name} is in {len(where)} of {[str(p) for p in PAGES]}",
                file=sys.stderr,
            )
            return 1
        p = where[0]
        texts[p] = _pattern(name).sub(
            lambda m, b=body: m.group(1) + b + "\n" + m.group(2), texts[p]
        )
    for p, t in texts.items():
        p.write_text(t, encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv))
