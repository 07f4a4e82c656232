"""A bench's narrative section: appended to bench/HISTORY.md (the dated record) and printed;
then bench/RESULTS.md is generated anew from the JSON (tools/bench_results.py)."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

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


def write_json(out: Path, fields: dict[str, Any]) -> None:
    """A bench's JSON file: the sitting's date and command line, then ``fields``."""
    res = {
        "date": time.strftime("%Y-%m-%d %H:%M", time.gmtime()),
        "argv": " ".join(sys.argv[1:]),
        **fields,
    }
    out.write_text(json.dumps(res, indent=1) + "\n", encoding="utf-8")
    print(f"wrote {out}")
