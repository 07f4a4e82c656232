"""Small pieces (issue 37): no function over 60 lines and no module over 600, in the toolkit's
code (hil_tools, ros_ws, bench, tools, the docs' extensions, the examples).

Every piece is within its limit; a piece over it fails. (The pieces over when the rule came
were listed with their size and split one by one; the list, ``OVER``, is empty and stays so.)"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MAX_FUNCTION, MAX_MODULE = 60, 600
#: piece -> its size (lines): pieces allowed over the limit (none since the debt was paid)
OVER: dict[str, int] = {}


def _sources() -> list[Path]:
    globs = ("hil_tools/**/*.py", "bench/*.py", "tools/*.py", "docs/_ext/*.py", "examples/**/*.py")
    out = {p for g in globs for p in ROOT.glob(g)}
    out |= {
        p for p in ROOT.glob("ros_ws/src/*/*/**/*.py") if not {"install", "build"} & set(p.parts)
    }
    return sorted(out)


def sizes(path: Path) -> dict[str, int]:
    """The module's and each function's length in lines, by name (``MODULE``,
    ``MODULE:QUALNAME``), over its limit."""
    text = path.read_text(encoding="utf-8")
    rel = str(path.relative_to(ROOT))
    out = {rel: text.count("\n")} if text.count("\n") > MAX_MODULE else {}

    def walk(node: ast.AST, prefix: str) -> None:
        for child in ast.iter_child_nodes(node):
            name = getattr(child, "name", "")
            if isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef):
                n = (child.end_lineno or child.lineno) - child.lineno + 1
                if n > MAX_FUNCTION:
                    out[f"{rel}:{prefix}{name}"] = n
            walk(child, f"{prefix}{name}." if name else prefix)

    walk(ast.parse(text), "")
    return out


def test_no_piece_grows_past_its_limit() -> None:
    found = {k: v for p in _sources() for k, v in sizes(p).items()}
    new = {k: v for k, v in found.items() if k not in OVER}
    grown = {k: (OVER[k], v) for k, v in found.items() if k in OVER and v > OVER[k]}
    fixed = sorted(set(OVER) - set(found))
    assert not new, f"over {MAX_FUNCTION} lines a function / {MAX_MODULE} a module: {new}"
    assert not grown, f"grown (listed size, now): {grown}"
    assert not fixed, f"within the limit now, take them off OVER: {fixed}"


def test_the_rule_measures_functions_and_modules() -> None:
    body = "\n".join(f"        x = {i}" for i in range(70))
    f = ROOT / "tests" / "_sizes_probe.py"
    try:
        f.write_text(f"class A:\n    def long(self):\n{body}\n" + "\n" * 600, encoding="utf-8")
        got = sizes(f)
    finally:
        f.unlink()
    assert got == {"tests/_sizes_probe.py": 672, "tests/_sizes_probe.py:A.long": 71}
