"""Time of the whole set of Fig. 8's Pareto lines (free and free-with-preview for both
actuators, static state feedback, skyhook, skyhook with preview), appended to RESULTS.md."""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

from suspension_controller.design import plot_pareto

HERE = Path(__file__).resolve().parent


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.monotonic()
        lines = plot_pareto(str(Path(tmp) / "pareto.png"), points=8)
        dt = time.monotonic() - t0
    n = sum(len(v) for v in lines.values())
    text = (
        f"\n## Controller design (Fig. 8)\n\nCommand: `bench/run_bench --design`\n\n"
        f"* {len(lines)} Pareto lines, {n} optimal designs in all: {dt:.1f} s "
        f"(goal: under 60 s)\n"
    )
    with open(HERE / "RESULTS.md", "a") as fh:
        fh.write(text)
    print(text)


if __name__ == "__main__":
    main()
