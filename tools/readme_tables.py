"""Rewrite the README's generated tables from the graph specification.

Blocks between ``<!-- spec:NAME -->`` and ``<!-- /spec:NAME -->`` are replaced by
``airspring_graph.spec.readme_sections()[NAME]``; tests/test_wiring.py checks they are current.
Usage (in the environment of env.sh): ``python tools/readme_tables.py [README.md]``.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

from airspring_graph.spec import readme_sections


def main(argv: list[str]) -> int:
    path = Path(argv[1]) if len(argv) > 1 else Path(__file__).resolve().parents[1] / "README.md"
    text = path.read_text(encoding="utf-8")
    for name, body in readme_sections().items():
        pattern = re.compile(rf"(<!-- spec:{name} -->\n)(?:.*?\n)?(<!-- /spec:{name} -->)", re.S)
        if not pattern.search(text):
            print(f"{path}: no block spec:{name}", file=sys.stderr)
            return 1
        text = pattern.sub(lambda m, b=body: m.group(1) + b + "\n" + m.group(2), text)
    path.write_text(text, encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv))
