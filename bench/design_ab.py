"""A/B of the Pareto lines at the test grid (tests/test_pareto.py's 6/14 points), one line of
JSON per run: its CPU time, each line's seconds, whether every check holds. Alternate runs
of the installed package with runs where an older one comes first on the import path: unpack
``git archive OLD ros_ws/src/suspension_controller/suspension_controller`` into /tmp/old and
prepend /tmp/old/ros_ws/src/suspension_controller to PYTHONPATH for those runs.
"""

from __future__ import annotations

import json
import time


def main() -> None:
    t = time.process_time()
    import hil_tools.design.synthesis as design
    from hil_tools.design.pareto import pareto_lines

    data = pareto_lines(initial_points=6, max_points=14)
    print(
        json.dumps(
            {
                "src": design.__file__,
                "cpu_s": round(time.process_time() - t, 2),
                "lines": {k: v["seconds"] for k, v in data["lines"].items()},
                "ok": all(v["check"]["ok"] for v in data["lines"].values()),
            }
        )
    )


if __name__ == "__main__":
    main()
