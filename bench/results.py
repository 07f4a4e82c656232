"""Appending a bench's section to bench/RESULTS.md (and printing it)."""

from __future__ import annotations

from pathlib import Path

RESULTS = Path(__file__).resolve().parent / "RESULTS.md"


def append(lines: list[str]) -> None:
    text = "\n".join(lines) + "\n"
    with open(RESULTS, "a") as fh:
        fh.write(text)
    print(text)
