"""A/B of the Pareto lines at the test grid (6/14 points): run once with the tree's
suspension_controller and once with an old one on PYTHONPATH (see bench/RESULTS.md)."""
import sys, time, json
t = time.process_time()
from suspension_controller.pareto import pareto_lines
import suspension_controller.design as d
d0 = pareto_lines(initial_points=6, max_points=14)
print(json.dumps({"src": d.__file__, "cpu_s": round(time.process_time() - t, 2),
  "lines": {k: v["seconds"] for k, v in d0["lines"].items()},
  "ok": all(v["check"]["ok"] for v in d0["lines"].values())}))
