"""CPU per sample of the loop, steady state (issue 22): the pure cores, the offline reference,
and the graph in lockstep (composed and one process per node), each over a window after
start-up (bench/graph_bench.py's profile: /proc CPU of every thread, ticks from the recorder's
progress lines).

Usage: python bench/loop_cost.py [--seconds S] [--only composed|multi|cores] [--json FILE]
Prints one JSON line per measurement.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import graph_bench  # noqa: E402

from airspring_graph.reference import GraphConfig, simulate  # noqa: E402
from hil_runtime.ticks import Selected  # noqa: E402
from hil_runtime.vocabulary import Wiring, values  # noqa: E402

SCENARIO = "stochastic-preview-hil"
#: the scenario's graph, for the cores and the reference (road, controller, mode)
CORE_CASES = (("stochastic", "preview", "hil"), ("bump", "skyhook", "sim"))


def cores(n: int = 20_000) -> list[dict[str, Any]]:
    """Each loop core alone (inputs held at their initial values, age 0), and the offline
    reference with its bookkeeping: microseconds per sample, best of three."""
    import machine_latency

    out = []
    for road, ctl, mode in CORE_CASES:
        speed = machine_latency.speed_index()
        cfg = GraphConfig(road=road, controller=ctl, mode=mode)
        per: dict[str, float] = {}
        for name, core in cfg.loops().items():
            held = {i.topic: Selected(i.initial, 0, 0) for i in core.inputs}
            best = float("inf")
            for rep in range(3):
                t = time.perf_counter()
                for k in range(rep * n, (rep + 1) * n):
                    core.compute(k, held)
                best = min(best, (time.perf_counter() - t) / n * 1e6)
            per[name] = round(best, 2)
        best = float("inf")
        for _ in range(3):
            t = time.perf_counter()
            simulate(cfg, n)
            best = min(best, time.perf_counter() - t)
        out.append(
            {
                "case": f"{road}-{ctl}-{mode}",
                "speed_index_us": round(speed, 2),
                "cores_us": per,
                "cores_total_us": round(sum(per.values()), 2),
                "reference_samples_per_s": round((n + 1) / best),
            }
        )
    return out


def graph(
    label: str,
    overrides: list[str],
    seconds: float,
    window_s: float = 6.0,
    out: Path | None = None,
) -> dict[str, Any]:
    """One run of ``seconds`` (transient 1 s) and its steady-state CPU per sample; the run
    folder is ``out`` (kept) or a temporary one."""
    if out is None:
        with tempfile.TemporaryDirectory() as tmp:
            return graph(label, overrides, seconds, window_s, Path(tmp) / "run")
    ov = [f"duration_s={seconds}", "transient_s=1", *overrides]
    r = graph_bench.run(SCENARIO, ov, out, 20, profile=window_s)
    total, rows = graph_bench._profile_rows(r["profile"])
    return {
        "label": label,
        "status": r["status"],
        "rtf": r["timing"]["real_time_factor"],
        "speed_index_us": r["speed_index_us"],
        "cpu_us_per_sample": total,
        "rows": rows,
        "composed": r["timing"].get("composed"),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=25.0, help="sim time of each graph run")
    ap.add_argument("--only", choices=(*values(Wiring), "cores"), action="append")
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    only = set(args.only or (*values(Wiring), "cores"))
    res: list[dict[str, Any]] = []
    if "cores" in only:
        for c in cores():
            print(json.dumps(c), flush=True)
            res.append(c)
    if Wiring.COMPOSED in only:
        g = graph("composed, lockstep", ["compose=true"], args.seconds)
        print(json.dumps(g), flush=True)
        res.append(g)
    if Wiring.MULTI_PROCESS in only:
        g = graph("multi-process, lockstep", [], args.seconds)
        print(json.dumps(g), flush=True)
        res.append(g)
    if args.json:
        args.json.write_text(json.dumps(res, indent=2))


if __name__ == "__main__":
    main()
