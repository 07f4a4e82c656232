"""Small pieces (issue 37): no function over 60 lines and no module over 600, in the toolkit's
code (hil_tools, ros_ws, bench, tools, the docs' extensions, the examples).

The pieces still over are listed below with their size today: a listed piece may shrink but
not grow, a new piece over the limit fails, and a listed piece back within it must leave the
list (so the list only shrinks). Splitting them is issue 37's unfinished part."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MAX_FUNCTION, MAX_MODULE = 60, 600
#: piece -> its size (lines) when the rule came: the debt, to be paid down
OVER: dict[str, int] = {
    "bench/graph_bench.py:main": 202,
    "bench/graph_bench.py:run": 82,
    "bench/realtime_bench.py:_section": 67,
    "bench/realtime_bench.py:issue22_goals": 75,
    "bench/soak_bench.py:main": 70,
    "hil_tools/campaign/faults.py": 622,
    "hil_tools/campaign/sweep.py:run_task": 62,
    "hil_tools/cli/ros2.py": 975,
    "hil_tools/run/live.py:serve": 64,
    "ros_ws/src/hil_runtime/hil_runtime/sim_clock.py": 977,
    "ros_ws/src/hil_runtime/hil_runtime/sim_clock.py:SimClockNode.__init__": 66,
    "ros_ws/src/hil_runtime/hil_runtime/sim_clock.py:SimClockNode._write_timing": 74,
    "ros_ws/src/hil_runtime/hil_runtime/bagwriter.py:close_chunk": 63,
    "ros_ws/src/test_rig_bridge/test_rig_bridge/rig_link.py": 812,
}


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
