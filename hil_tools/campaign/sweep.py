"""scripts/run_sweep SWEEP.yaml --out DIR [--jobs N | --scheduler tcp://HOST:PORT]
[--resume]: a grid of scenarios run as tasks on Dask, one table of results.

A sweep file::

    base: stochastic-skyhook-hil        # a named scenario or a scenario file
    set: [duration_s=15]                # overrides for every run (optional)
    grid:                               # every combination of these overrides
      controller.k_dz_b: [-1000, -1750, -2500]
      seed: [0, 1]
    # or instead of grid:  list: [[controller.k_dz_b=-1000], [controller.k_dz_b=-2500]]

Each run is one task (:func:`run_task`) on a Dask worker (``dask.distributed``): by default an
embedded ``LocalCluster`` of ``--jobs`` single-threaded worker processes (one graph per two
cores: a graph takes both of them), or the cluster of ``--scheduler`` that a lab already has
(for Slurm or PBS, ``dask-jobqueue``: docs/guides/sweeps.md). ``--jobs 1`` (the default on a
2-core machine) runs the tasks one after the other in this process, with no cluster: a
scheduler and one worker process took 1.4-1.7 s to start and close here (before the worker
imports the toolkit), and add nothing for one graph at a time. A task
runs its scenario on a ROS domain of its own on its worker's machine and writes its run folder
under ``--out`` itself: on a cluster ``--out`` must be on a file system every worker shares,
at the same path (the folders are not copied back). It returns its row of the table, never an
exception: a failed or hung run is a row with its cause; the sweep goes on.

``--resume`` keeps the runs whose folders are complete (their ``row.json`` says completed) and
runs the others again, an incomplete folder first moved aside as ``<run>.incomplete-N``
(nothing is deleted). Ctrl-C asks every running task to stop its graph (a Dask ``Event`` the
tasks watch, or in the serial sweep a ``threading.Event``: the graph is stopped as SIGINT stops
it), waits for them, and writes the table of what finished; the runs not yet started are rows
"not run". Progress: runs done / running / failed and an estimate of the time left.

Writes DIR/<run name>/ for every combination (run folder, metrics.json, row.json) and
DIR/results.csv, DIR/results.md.
"""

from __future__ import annotations

import argparse
import csv
import itertools
import json
import os
import signal
import socket
import sys
import threading
import time
import uuid
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from airspring_graph import metrics
from hil_tools.run.orchestrator import Run, RunError
from hil_tools.run.scenario import ScenarioError, apply_overrides, load

#: The metrics of the results table, after run, overrides and status.
COLUMNS = tuple(
    m.name
    for m in (
        metrics.BODY_ACC_STD,
        metrics.BODY_ACC_STD_0P1_1HZ,
        metrics.BODY_ACC_WK_RMS,
        metrics.WHEEL_LOAD_STD_REL,
        metrics.COMPRESSION_STD,
        metrics.ACTUATOR_FORCE_STD,
        metrics.BODY_ACC_PEAK,
        metrics.MISSING_TICKS,
        metrics.OVERRUNS,
        metrics.COMPLETE,
    )
)


def combinations(spec: dict[str, Any]) -> list[list[str]]:
    unknown = set(spec) - {"base", "set", "grid", "list"}
    if unknown:
        raise ScenarioError(f"sweep: unknown field(s) {sorted(unknown)}")
    if "base" not in spec:
        raise ScenarioError("sweep: missing field 'base'")
    if ("grid" in spec) == ("list" in spec):
        raise ScenarioError("sweep: give exactly one of 'grid' or 'list'")
    if "grid" in spec:
        grid = spec["grid"]
        if not isinstance(grid, dict) or not grid:
            raise ScenarioError("sweep: 'grid' must map override keys to lists of values")
        keys = list(grid)
        for k in keys:
            if not isinstance(grid[k], list) or not grid[k]:
                raise ScenarioError(f"sweep: grid.{k} must be a non-empty list")
        return [
            [f"{k}={v}" for k, v in zip(keys, vals, strict=True)]
            for vals in itertools.product(*(grid[k] for k in keys))
        ]
    items = spec["list"]
    if not isinstance(items, list) or not all(isinstance(i, list) for i in items):
        raise ScenarioError("sweep: 'list' must be a list of lists of key=value overrides")
    return [[str(x) for x in i] for i in items]


def _scenarios(sweep: Path, out: Path, resume: bool = False) -> list[tuple[Any, list[str]]]:
    """The sweep's scenarios with their overrides; checks that ``out`` is free (unless
    ``resume``)."""
    spec = yaml.safe_load(sweep.read_text())
    if not isinstance(spec, dict):
        raise ScenarioError("sweep: the file must be a mapping")
    combos = combinations(spec)
    base = apply_overrides(load(str(spec["base"])), [str(s) for s in spec.get("set", [])])
    scenarios: list[tuple[Any, list[str]]] = []
    for i, combo in enumerate(combos):
        name = f"{base.name}--{i:03d}"
        try:
            sc: Any = apply_overrides(base, combo)
        except ScenarioError as exc:  # refused before any graph starts: a row, not the end
            sc = Refused(name, str(exc))
        sc.name = name
        scenarios.append((sc, combo))
    if not resume and out.exists() and any(out.iterdir()):
        raise RunError(
            f"{out} exists and is not empty (nothing was overwritten; --resume to go on with it)"
        )
    return scenarios


def _write_tables(out: Path, rows: list[dict[str, Any]]) -> None:
    """``out/results.csv`` and ``out/results.md``: one row per run."""
    with open(out / "results.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    md = ["| " + " | ".join(rows[0]) + " |", "|" + "---|" * len(rows[0])]
    for r in rows:
        md.append(
            "| "
            + " | ".join(f"{v:.4g}" if isinstance(v, float) else str(v) for v in r.values())
            + " |"
        )
    (out / "results.md").write_text("\n".join(md) + "\n")


#: the row's bookkeeping, before the metrics
ROW_FIELDS = ("run", "overrides", "status", "cause", "host", "wall_s")
#: a task checks this often whether the sweep asked it to stop [s]
STOP_POLL_S = 0.5
#: the scheduler unreachable this long: a task's watcher stops looking [s]
WATCH_GIVE_UP_S = 60.0
#: after Ctrl-C: how long a task may take to stop its graph (the orchestrator's SIGINT,
#: SIGTERM, SIGKILL and the recorder's safe stop) [s]
STOP_WAIT_S = 120.0


@dataclass
class Refused:
    """A combination of the sweep that the scenario check refused (a value the nodes would
    refuse, a road file that is not there): its row says why, and no graph is started."""

    name: str
    reason: str


def _stop_event(stop_event: str | threading.Event) -> Any:
    """The sweep's stop: a ``distributed.Event`` by its name (made here, in the task: it needs
    the worker's client), or the ``threading.Event`` itself (in-process)."""
    if isinstance(stop_event, str):
        from distributed import Event

        return Event(stop_event)
    return stop_event


def run_task(
    sc: Any, combo: list[str], out: str, stop_event: str | threading.Event | None = None
) -> dict[str, Any]:
    """One run of a sweep, on a Dask worker (or in-process): the scenario run into ``out``,
    analysed, its row of the table returned and written to ``out/row.json``. Never raises: a
    run that failed, hung or could not start is a row with its cause. ``stop_event``: the
    name of a ``distributed.Event`` (on a worker), or a ``threading.Event`` (in-process);
    once set, the run's graph is stopped, and a run not yet started is not started."""
    t0 = time.monotonic()
    row: dict[str, Any] = {
        "run": sc.name,
        "overrides": " ".join(combo),
        "status": "failed",
        "cause": "",
        "host": socket.gethostname(),
        "wall_s": None,
    }
    m: dict[str, Any] = {}
    if isinstance(sc, Refused):
        row["cause"] = f"refused before the run: {sc.reason}".splitlines()[0]
        row["wall_s"] = 0.0
        row.update(dict.fromkeys(COLUMNS))
        return row
    run = Run(sc, Path(out), progress=False)
    done = threading.Event()
    watcher: threading.Thread | None = None
    if stop_event is not None:
        ev = _stop_event(stop_event)
        if ev.is_set():
            row.update(status="not run", cause="the sweep was interrupted before this run")
            row.update(dict.fromkeys(COLUMNS))
            return row
        watcher = threading.Thread(target=_watch, args=(ev, run, done), daemon=True)
        watcher.start()
    try:
        res = run.execute()
        row["status"] = res.status
        row["cause"] = "" if res.ok else (res.reason.strip().splitlines() or [""])[0]
        if (res.out / "bag").exists():
            from hil_tools.analysis.runs import (
                analyze,  # here: the sweep's own process never analyses
            )

            m = analyze([res.out], plots=False)[0]
    except Exception as exc:  # a run that cannot even start is a row, not the sweep's end
        row["cause"] = f"{type(exc).__name__}: {exc}".splitlines()[0]
    finally:
        done.set()
        if watcher is not None:
            # its look at the Event ends within STOP_POLL_S; a look still pending when the
            # sweep closes its cluster was cancelled there, and the scheduler printed that as
            # an ERROR with a traceback at the end of every sweep
            watcher.join(timeout=2 * STOP_POLL_S)
    row["wall_s"] = round(time.monotonic() - t0, 1)
    row.update({c: m.get(c) for c in COLUMNS})
    if Path(out).is_dir():
        (Path(out) / "row.json").write_text(json.dumps(row, indent=2), encoding="utf-8")
    return row


def _watch(ev: Any, run: Run, done: threading.Event) -> None:
    """Stop ``run`` once the sweep's Event ``ev`` is set (or return when the run is done).

    A failed look at the Event is tried again: under a lockstep graph (SCHED_FIFO on every
    core) the worker's link to the scheduler can time out for a while, and giving up then
    left the graph running after a Ctrl-C. Only after ``WATCH_GIVE_UP_S`` without one good
    look is the scheduler taken for gone."""
    last_ok = time.monotonic()
    while not done.is_set():
        try:
            if ev.wait(timeout=STOP_POLL_S):
                run.stop()
                return
            last_ok = time.monotonic()
        except Exception:  # the scheduler unreachable: now, or for good
            if time.monotonic() - last_ok > WATCH_GIVE_UP_S:
                return
            done.wait(STOP_POLL_S)


def finished_row(folder: Path) -> dict[str, Any] | None:
    """The row of a complete run folder (``--resume``), else None."""
    try:
        row = json.loads((folder / "row.json").read_text())
    except (OSError, ValueError):
        return None
    return row if isinstance(row, dict) and row.get("status") == "completed" else None


def _set_aside(folder: Path) -> Path:
    """Move an incomplete run folder out of the way (``<run>.incomplete-N``), deleting nothing."""
    n = 1
    while (dest := folder.with_name(f"{folder.name}.incomplete-{n}")).exists():
        n += 1
    folder.rename(dest)
    return dest


class Progress:
    """Runs done / running / failed, and the time left, on one line per finished run."""

    def __init__(self, total: int, workers: int) -> None:
        self.total, self.workers = total, max(1, workers)
        self.done = self.failed = 0
        self.walls: list[float] = []
        self.t0 = time.monotonic()

    def finished(self, row: dict[str, Any]) -> str:
        self.done += 1
        self.failed += row["status"] != "completed"
        if row.get("wall_s") is not None:
            self.walls.append(float(row["wall_s"]))
        left = self.total - self.done
        running = min(left, self.workers)
        eta = ""
        if self.walls and left:
            per = sum(self.walls) / len(self.walls)
            eta = f", about {per * -(-left // self.workers):.0f} s left"
        cause = f" ({row['cause']})" if row["cause"] else ""
        return (
            f"run_sweep: {row['run']} [{row['overrides']}]: {row['status']}{cause} | "
            f"{self.done}/{self.total} done, {self.failed} failed, {running} running{eta}"
        )


def _client(args: argparse.Namespace) -> tuple[Any, Any, int]:
    """(client, own cluster or None, workers)."""
    from distributed import Client, LocalCluster

    if args.scheduler:
        client = Client(args.scheduler, timeout=30)
        return client, None, max(1, len(client.scheduler_info().get("workers", {})))
    cluster = LocalCluster(
        n_workers=args.jobs,
        threads_per_worker=1,
        processes=True,
        dashboard_address=":0",  # never the default port another cluster may hold
        silence_logs=40,
    )
    return Client(cluster), cluster, args.jobs


def run_serial(
    todo: list[tuple[Any, list[str]]], out: Path
) -> tuple[dict[str, dict[str, Any]], bool]:
    """Every run of ``todo`` in this process, one after the other (``--jobs 1``, no cluster);
    (rows by run name, interrupted?). Each task runs in a thread of its own; Ctrl-C (SIGINT)
    and SIGTERM, taken by this thread, set the tasks' stop Event: the running graph is stopped
    and every task left returns at once as "not run". No KeyboardInterrupt is raised here:
    one inside ``Thread.join`` left ``is_alive()`` False for a thread still running (seen here,
    CPython 3.11: a row lost, the graph outliving the sweep), and one between two runs would
    leave the loop without its table."""
    rows: dict[str, dict[str, Any]] = {}
    progress = Progress(len(todo), 1)
    stop = threading.Event()

    def on_signal(_signum: int, _frame: Any) -> None:
        if not stop.is_set():
            print("run_sweep: interrupted: stopping every graph of the sweep ...", flush=True)
            stop.set()

    old = {}
    if threading.current_thread() is threading.main_thread():
        old = {sig: signal.signal(sig, on_signal) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        for sc, combo in todo:
            got: list[dict[str, Any]] = []
            task = threading.Thread(
                target=lambda into, *a: into.append(run_task(*a)),
                args=(got, sc, combo, str(out / sc.name), stop),
                name=f"run-{sc.name}",
            )
            task.start()
            while task.is_alive():
                task.join(timeout=0.2)  # the signal handler runs between two waits
            row = got[0] if got else _lost(sc, combo, "the task ended without a row")
            rows[sc.name] = row
            if not stop.is_set():
                print(progress.finished(row), flush=True)
    finally:
        for sig, handler in old.items():
            signal.signal(sig, handler)
    return rows, stop.is_set()


def run_all(
    todo: list[tuple[Any, list[str]]], out: Path, args: argparse.Namespace
) -> tuple[dict[str, dict[str, Any]], bool]:
    """Every run of ``todo`` as a task; (rows by run name, interrupted?)."""
    if args.jobs == 1 and not args.scheduler:
        return run_serial(todo, out)
    from distributed import Event, as_completed

    client, cluster, workers = _client(args)
    stop = f"run-sweep-stop-{uuid.uuid4().hex}"
    rows: dict[str, dict[str, Any]] = {}
    futures = {}
    progress = Progress(len(todo), workers)
    interrupted = False
    try:
        for sc, combo in todo:
            fut = client.submit(
                run_task, sc, combo, str(out / sc.name), stop, key=f"run-{sc.name}", pure=False
            )
            futures[fut] = (sc, combo)
        pending = as_completed(list(futures))
        try:
            for fut in pending:
                rows.update(_collect(fut, futures[fut]))
                print(progress.finished(rows[futures[fut][0].name]), flush=True)
        except KeyboardInterrupt:
            interrupted = True
            print("run_sweep: interrupted: stopping every graph of the sweep ...", flush=True)
            # a running task stops its graph, a task not yet started returns at once
            # ("not run"): every task is waited for, none is cancelled under a graph
            Event(stop, client=client).set()
            for fut, (sc, combo) in futures.items():
                if sc.name not in rows:
                    rows.update(_collect(fut, (sc, combo), timeout=STOP_WAIT_S))
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    return rows, interrupted


def _collect(
    fut: Any, item: tuple[Any, list[str]], timeout: float | None = None
) -> dict[str, dict[str, Any]]:
    sc, combo = item
    try:
        row = fut.result(timeout=timeout)
    except Exception as exc:  # the worker died under the task, or the task was lost
        row = _lost(sc, combo, f"{type(exc).__name__}: {exc}")
    return {sc.name: row}


def _lost(sc: Any, combo: list[str], why: str) -> dict[str, Any]:
    """The row of a task that returned none."""
    return {
        "run": sc.name,
        "overrides": " ".join(combo),
        "status": "failed",
        "cause": f"the task was lost: {why}".splitlines()[0],
        "host": "",
        "wall_s": None,
        **dict.fromkeys(COLUMNS),
    }


def parser() -> argparse.ArgumentParser:
    """The command line of ``scripts/run_sweep``."""
    ap = argparse.ArgumentParser(prog="run_sweep", description=__doc__.split("\n\n")[0])
    ap.add_argument("sweep", type=Path)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument(
        "--jobs",
        type=int,
        default=max(1, (os.cpu_count() or 2) // 2),
        help="workers of the embedded LocalCluster, one graph each (default: one per two "
        "cores; each graph is six processes, their CPU load: bench/RESULTS.md); 1: the runs "
        "one after the other in this process, no cluster",
    )
    ap.add_argument(
        "--scheduler",
        metavar="tcp://HOST:PORT",
        help="run on this Dask cluster instead (--out on a file system all workers share)",
    )
    ap.add_argument(
        "--resume", action="store_true", help="keep the complete runs of --out, redo the rest"
    )
    return ap


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    if args.jobs < 1:
        print("run_sweep: error: --jobs must be at least 1", file=sys.stderr)
        return 2
    try:
        scenarios = _scenarios(args.sweep, args.out, args.resume)
    except (ScenarioError, RunError, OSError, yaml.YAMLError) as exc:
        print(f"run_sweep: error: {exc}", file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    kept: dict[str, dict[str, Any]] = {}
    todo = []
    for sc, combo in scenarios:
        folder = args.out / sc.name
        row = finished_row(folder) if args.resume else None
        if row is not None:
            kept[sc.name] = row
            continue
        if folder.exists():
            print(f"run_sweep: {sc.name}: incomplete, moved to {_set_aside(folder).name}")
        todo.append((sc, combo))
    if kept:
        print(f"run_sweep: --resume: {len(kept)} complete run(s) kept, {len(todo)} to run")
    rows, interrupted = run_all(todo, args.out, args) if todo else ({}, False)
    rows.update(kept)
    table = [rows[sc.name] for sc, _ in scenarios if sc.name in rows]
    if table:
        _write_tables(args.out, table)
    print(f"run_sweep: {len(table)} of {len(scenarios)} runs -> {args.out / 'results.md'}")
    if interrupted:
        return 130
    return (
        0
        if len(table) == len(scenarios)
        and all(r["status"] == "completed" and r.get("complete") for r in table)
        else 1
    )


if __name__ == "__main__":
    sys.exit(main())
