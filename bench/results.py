"""A bench's narrative section: appended to bench/HISTORY.md (the dated record) and printed;
then bench/RESULTS.md is generated anew from the JSON (tools/bench_results.py)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
HISTORY = HERE / "HISTORY.md"


def append(lines: list[str]) -> None:
    text = "\n".join(lines) + "\n"
    with open(HISTORY, "a") as fh:
        fh.write(text)
    print(text)
    regenerate()


def regenerate() -> None:
    """bench/RESULTS.md from the bench JSON as it is now."""
    tool = HERE.parent / "tools" / "bench_results.py"
    subprocess.run([sys.executable, str(tool)], check=True)
