"""The phase lock's target over the rig link in real time (issue 34): A/B in one sitting.

The bridge's phase lock holds the median round trip of its commands at
``bridge.rig_phase_target_us``. A feedback is late (the bridge computes from an older one) in
two ways: its command reached the rig after the rig's step (the rig steps again on the previous
command: ``link_duplicates``), or the rig's answer came after the bridge's next release. The
target sets how the period is shared between the two. For each rig server and each target, in
rounds with the order alternated, ``stochastic-preview-hil-udp`` composed in real time (linear
spring) for ``--seconds``: the link's late and duplicate feedback, the round trip, the bridge's
fidelity, the verdict, and the worst node's share of samples released 1 ms or more late.

Writes bench/phase.json (``--out``); bench/RESULTS.md is generated from it
(``python tools/bench_results.py``).
Usage: python bench/phase_bench.py [--seconds 25] [--rounds 2] [--targets 500/200 700/100]
       [--servers python c]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import graph_bench  # noqa: E402
from results import write_json  # noqa: E402

from hil_runtime.vocabulary import RigServer, values  # noqa: E402
from hil_tools.analysis.runs import analyze  # noqa: E402

SCENARIO = "stochastic-preview-hil-udp"


def one(
    server: str, target_us: float, tolerance_us: float, seconds: float, out: Path
) -> dict[str, Any]:
    """One run; its link, timing and verdict numbers."""
    overrides = [
        "clock_mode=realtime",
        "bridge.spring=linear",
        "compose=true",
        f"rig_server={server}",
        f"duration_s={seconds:g}",
        "transient_s=2",
        f"bridge.rig_phase_target_us={target_us:g}",
        f"bridge.rig_phase_tolerance_us={tolerance_us:g}",
    ]
    r = graph_bench.run(SCENARIO, overrides, out, 20, strict=False)
    (m,) = analyze([out], None, plots=False)
    nodes = r["timing"]["nodes"]
    bridge = nodes["/bridge"]
    late = {
        k.strip("/"): r["node_overruns"].get(k, 0) / max(int(v.get("release_n", 0)), 1)
        for k, v in nodes.items()
    }
    n = max(int(bridge.get("link_sent", 0)), 1)
    return {
        "server": server,
        "target_us": target_us,
        "tolerance_us": tolerance_us,
        "status": r["status"],
        "speed_index_us": r["speed_index_us"],
        "link_late": int(bridge.get("link_late", 0)),
        "link_late_share": int(bridge.get("link_late", 0)) / n,
        "link_duplicates": int(bridge.get("link_duplicates", 0)),
        # of them: the rig's step before had taken the command (the rig late), or our next
        # command came after its step (ours late); absent in runs before these counters
        "link_duplicates_rig_late": int(bridge.get("link_duplicates_rig_late", 0)),
        "link_duplicates_command_late": int(bridge.get("link_duplicates_command_late", 0)),
        "rtt_p50_us": bridge.get("link_rtt_p50_us"),
        "rtt_p99_us": bridge.get("link_rtt_p99_us"),
        "rtt_window_median_us": bridge.get("link_rtt_window_median_us"),
        "phase_moves": bridge.get("link_phase_shifts"),
        "bridge_release_200us_or_more": bridge.get("release_200us_or_more"),
        "late_1ms_worst": max(late.values()),
        "fidelity": m["fidelity"],
        "complete": bool(m["complete"]),
        "incomplete_because": m["incomplete_because"],
        "rig_not_running": m["rig_not_running"],
        "sigma_ddz_b": m["body_acc_std_mps2"],
    }


def sitting(
    servers: list[str], targets: list[tuple[float, float]], seconds: float, rounds: int
) -> list[dict[str, Any]]:
    """Every (server, target) once per round, the targets' order reversed every round."""
    runs = []
    with tempfile.TemporaryDirectory() as tmp:
        for rnd in range(rounds):
            order = targets if rnd % 2 == 0 else targets[::-1]
            for server in servers:
                for target, tol in order:
                    path = Path(tmp) / f"r{rnd}_{server}_{target:g}_{tol:g}"
                    res = one(server, target, tol, seconds, path)
                    res["round"] = rnd + 1
                    runs.append(res)
                    print(json.dumps(res), flush=True)
    return runs


def summary(runs: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per (server, target, tolerance): runs, complete, late feedback share mean and worst."""
    keys = sorted({(r["server"], r["target_us"], r["tolerance_us"]) for r in runs})
    out = []
    for server, target, tol in keys:
        rs = [
            r
            for r in runs
            if (r["server"], r["target_us"], r["tolerance_us"]) == (server, target, tol)
        ]
        shares = [r["link_late_share"] for r in rs]
        out.append(
            {
                "server": server,
                "target_us": target,
                "tolerance_us": tol,
                "runs": len(rs),
                "complete": sum(r["complete"] for r in rs),
                "link_late_share_mean": sum(shares) / len(shares),
                "link_late_share_max": max(shares),
                "fidelity_min": min(r["fidelity"] for r in rs),
            }
        )
    return out


def _target(text: str) -> tuple[float, float]:
    """``TARGET/TOLERANCE`` [us] of the command line."""
    try:
        target, tol = (float(x) for x in text.split("/"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: give TARGET/TOLERANCE in us") from None
    return target, tol


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=25.0)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument(
        "--targets",
        type=_target,
        nargs="+",
        default=[(500.0, 200.0), (700.0, 100.0)],
        help="TARGET/TOLERANCE in us (default: 500/200, the lock before, and 700/100)",
    )
    servers = values(RigServer)
    ap.add_argument("--servers", nargs="+", choices=servers, default=list(servers))
    ap.add_argument("--out", type=Path, default=HERE / "phase.json")
    a = ap.parse_args()
    runs = sitting(a.servers, a.targets, a.seconds, a.rounds)
    write_json(
        a.out,
        {
            "seconds": a.seconds,
            "runs": runs,
            "summary": summary(runs),
        },
    )


if __name__ == "__main__":
    main()
