"""Time of the whole set of Fig. 8's Pareto lines (free and free-with-preview for both
actuators, static state feedback, skyhook, skyhook with preview), with each line's point
count and checks, appended to bench/HISTORY.md. Command: ``bench/run_bench --design``."""

from __future__ import annotations

import json
import time
from pathlib import Path

from hil_tools.design.pareto import pareto_lines

HERE = Path(__file__).resolve().parent


def main() -> None:
    t0 = time.monotonic()
    data = pareto_lines()
    dt = time.monotonic() - t0
    (HERE / "pareto.json").write_text(json.dumps(data, indent=1), encoding="utf-8")
    rows = [
        f"| {name} | {len(line['points'])} | {line['seconds']:.1f} | "
        f"{'yes' if line['check']['ok'] else 'NO'} | "
        f"{len(line.get('below_free_line', [])) if 'below_free_line' in line else '-'} |"
        for name, line in data["lines"].items()
    ]
    n = sum(len(line["points"]) for line in data["lines"].values())
    text = "\n".join(
        [
            "",
            f"## Controller design (Fig. 8), {time.strftime('%Y-%m-%d %H:%M')}",
            "",
            "Command: `bench/run_bench --design` (points in bench/pareto.json)",
            "",
            f"{len(data['lines'])} Pareto lines, {n} optimal designs in all: {dt:.1f} s "
            "(goal: under 60 s)",
            "",
            "| line | points | s | monotone, non-dominated, within limits | points below "
            "the free line |",
            "|---|---|---|---|---|",
            *rows,
            "",
        ]
    )
    with open(HERE / "HISTORY.md", "a") as fh:
        fh.write(text)
    print(text)


if __name__ == "__main__":
    main()
