"""What the live view (run_scenario --live) costs the 1 kHz loop: lockstep real-time factor and
real-time release delay and overruns, with and without it, in alternating pairs (this VM's
speed drifts from minute to minute; a pair is two runs back to back). A client is connected
and subscribed to every loop topic, as Foxglove would be. Appended to bench/HISTORY.md.

Command: ``bench/run_bench --live`` (about 5 minutes)."""

from __future__ import annotations

import json
import sys
import tempfile
import threading
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "tests"))
sys.path.insert(0, str(HERE))

import machine_latency  # noqa: E402

from hil_runtime.vocabulary import ClockMode  # noqa: E402
from hil_tools.bags.bagio import read_topics  # noqa: E402
from hil_tools.run.orchestrator import Run  # noqa: E402
from hil_tools.run.scenario import apply_overrides, named  # noqa: E402


def _client(run: Run, stop: threading.Event, counts: dict[str, int]) -> None:
    from wsclient import WsClient

    while run.live_port is None and not stop.is_set():
        time.sleep(0.05)
    if stop.is_set():
        return
    c = WsClient("127.0.0.1", run.live_port)
    c.pump(1.0)
    subs = [{"id": i + 1, "channelId": i_ch} for i, i_ch in enumerate(sorted(c.channels))]
    c.send_json({"op": "subscribe", "subscriptions": subs})
    try:
        while not stop.is_set():
            counts["messages"] = counts.get("messages", 0) + len(c.pump(0.5))
    except ConnectionError:  # the run ended and the view with it
        return
    c.close()


def one(clock: str, seconds: float, live: bool, out: Path) -> dict:
    sc = apply_overrides(
        named("stochastic-passive-hil"),
        [f"duration_s={seconds}", "transient_s=0", f"clock_mode={clock}"],
    )
    run = Run(sc, out, progress=False, live=(0, 100.0) if live else None)
    stop = threading.Event()
    counts: dict[str, int] = {}
    th = threading.Thread(target=_client, args=(run, stop, counts)) if live else None
    if th:
        th.start()
    res = run.execute()
    stop.set()
    if th:
        th.join()
    timing = json.loads((out / "timing.json").read_text())
    last: dict = {}
    for d in read_topics(out).diagnostics:
        last[d["name"]] = d
    rel = [
        (float(d["release_p50_us"]), float(d["release_p99_us"]), name)
        for name, d in last.items()
        if "release_p50_us" in d
    ]
    worst = max(rel, key=lambda r: r[1], default=(None, None, ""))
    over = {name: int(d.get("overruns", 0)) for name, d in last.items()}
    return {
        "live": live,
        "status": res.status,
        "rtf": timing.get("real_time_factor"),
        "release_p50_us": max((r[0] for r in rel), default=None),
        "release_p99_us": worst[1],
        "worst_node": worst[2],
        "overruns": max(over.values(), default=0),
        "overruns_by_node": over,
        "client_messages": counts.get("messages", 0),
    }


#: (clock, seconds, pairs); ``--realtime``: the real-time pairs only
PLAN = [(ClockMode.LOCKSTEP, 30.0, 2), (ClockMode.REALTIME, 20.0, 3)]


def main() -> None:
    if "--realtime" in sys.argv:
        PLAN[:] = [p for p in PLAN if p[0] == ClockMode.REALTIME]
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        i = 0
        for clock, seconds, pairs in PLAN:
            for _ in range(pairs):
                # the machine's own 1 kHz floor right before the pair (it drifts by the hour)
                floor = machine_latency.measure(10.0, 20) if clock == ClockMode.REALTIME else None
                for live in (False, True):
                    i += 1
                    row = {"clock": clock, **one(clock, seconds, live, Path(tmp) / str(i))}
                    row["floor"] = floor
                    rows.append(row)
    lines = [
        "",
        f"## Live view cost, {time.strftime('%Y-%m-%d %H:%M')}",
        "",
        "Command: `bench/run_bench --live`; stochastic-passive-hil, alternating pairs without "
        "and with `--live` (a WebSocket client subscribed to every channel)",
        "",
        "| clock | live | status | real-time factor | release p50 / p99 [us] (worst node) | "
        "overruns (worst node) | messages to the client | floor before the pair: p99 [us], "
        "1 ms or more late |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        rel = (
            f"{r['release_p50_us']:.0f} / {r['release_p99_us']:.0f}"
            if r["release_p50_us"] is not None
            else "-"
        )
        fl = r["floor"]
        floor = f"{fl['p99_us']:.0f}, {fl['over_1ms'] / fl['samples']:.2%}" if fl else "-"
        lines.append(
            f"| {r['clock']} | {'yes' if r['live'] else 'no'} | {r['status']} | "
            f"{r['rtf']:.2f} | {rel} ({r['worst_node']}) | {r['overruns']} | "
            f"{r['client_messages']} | {floor} |"
        )
    text = "\n".join(lines) + "\n"
    with open(HERE / "HISTORY.md", "a") as fh:
        fh.write(text)
    print(text)


if __name__ == "__main__":
    main()
