"""Start the graph with ``ros2 run``, run a scenario, record it, stop everything in order.

A run folder (``--out DIR``) holds::

    scenario.yaml        the resolved scenario
    params/<node>.yaml   the parameters each node was started with (ROS params-file format)
    manifest.json        seed, ROS domain, git commit, package versions, commands, host
    logs/<node>.log      each process's output
    bag/                 rosbag2 (MCAP, one file, message definitions embedded)
    timing.json          the sim_clock's timing summary (real-time factor, jitter, latency)
    status.json          "completed" or "failed", with the reason and every exit code

Shutdown order: the sim_clock (recorder) first, so the bag is closed, then the five nodes with
SIGINT, SIGTERM after ``INT_WAIT_S`` and SIGKILL after ``KILL_AFTER_S`` more.
"""

from __future__ import annotations

import contextlib
import json
import os
import platform
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from hil_runtime import wiring
from hil_runtime.cpus import format_cpulist
from hil_runtime.vocabulary import ClockMode, RigBackend, RigServer
from hil_tools.machine import rtbudget
from hil_tools.machine.realtime import CpuLatencyRequest, realtime_allowed
from hil_tools.run.checks import run_warnings
from hil_tools.run.domain import FASTDDS_PROFILE as FASTDDS_PROFILE
from hil_tools.run.domain import DomainLease as DomainLease
from hil_tools.run.domain import RunError as RunError
from hil_tools.run.domain import ros_env as ros_env
from hil_tools.run.live import decimation as live_decimation
from hil_tools.run.placement import Placement, PlacementError, plan
from hil_tools.run.processes import (
    Proc,
    ProgressPrinter,
    last_progress,
    signal_proc,
    stop_procs,
    tail,
    wait_for_rig_stop,
)
from hil_tools.run.provenance import git_commit, versions
from hil_tools.run.rig_server import RIG_SERVER_C, c_server_args, rig_rt_priority
from hil_tools.run.scenario import NODES, Scenario

WALL_PER_SIM_S = 10.0  # a run is stopped as hung after this much wall time per sim second
#: After a failure: wall time the recorder gets to bring the rig to its safe state (its own
#: safe_stop_timeout_s, plus the time to close the bag).
SAFE_STOP_WAIT_S = 25.0
#: The rig emulator's command timeout. Real time: a real rig's would be a few samples; on this
#: VM the host takes the vCPUs away for up to about 100 ms (bench/RESULTS.md), so 250 ms. In
#: lockstep (the samples are not paced by a clock) longer than the graph's own stall
#: tolerances (input_timeout_s 2 s, sim_clock's topic_timeout_s 3 s), so that the rig outlives
#: a stalled input and a loaded machine, and still stops on its own when the bridge is gone.
EMULATOR_TIMEOUT_MS: dict[str, float] = {ClockMode.REALTIME: 250.0, ClockMode.LOCKSTEP: 10_000.0}
#: At the end of a run: wall time the rig emulator gets to reach STOPPED on its own.
RIG_STOP_WAIT_S = 15.0


#: Processes of a run that are not loop nodes: their exit does not fail the run (the rig
#: emulator's failures show in the bridge's; the live view is only a view)
AUX_PROCS = ("rig_emulator", "live")


def _params_file(path: Path, params: dict[str, Any], node: str = "/**") -> None:
    """A ROS params file; a dotted name (a plugin's ``params.k``) as the nested map ROS reads
    it from."""
    nested: dict[str, Any] = {}
    for name, value in params.items():
        *outer, leaf = name.split(".")
        d = nested
        for part in outer:
            d = d.setdefault(part, {})
        d[leaf] = value
    path.write_text(
        yaml.safe_dump({node: {"ros__parameters": nested}}, sort_keys=True), encoding="utf-8"
    )


@dataclass
class RunResult:
    out: Path
    status: str
    reason: str
    returncodes: dict[str, int | None]
    wall_s: float

    @property
    def ok(self) -> bool:
        return self.status == "completed"


def prepare_out(out: Path) -> None:
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise RunError(
            f"run folder {out} exists and is not empty; choose another --out "
            "(nothing was overwritten)"
        )
    (out / "params").mkdir(parents=True, exist_ok=True)
    (out / "logs").mkdir(exist_ok=True)


class Run:
    """One scenario through the real node graph."""

    def __init__(
        self,
        scenario: Scenario,
        out: Path,
        *,
        rt_priority: int = 20,
        progress: bool = True,
        wait_timeout_s: float = 60.0,
        extra_clock_params: dict[str, Any] | None = None,
        stop_on_node_exit: bool = True,
        lease: DomainLease | None = None,
        cpu_latency: bool = True,
        rig_faults: Any = None,
        live: tuple[int, float] | None = None,
        rig_command_timeout_ms: float | None = None,
    ) -> None:
        self.sc = scenario
        #: the rig emulator's own command timeout [ms]: ``rig_command_timeout_ms``, or
        #: EMULATOR_TIMEOUT_MS of the clock mode (a test of the timeout need not wait the
        #: lockstep's 10 s)
        self.rig_timeout_ms = float(
            EMULATOR_TIMEOUT_MS[scenario.clock_mode]
            if rig_command_timeout_ms is None
            else rig_command_timeout_ms
        )
        #: ``(port, rate_hz)``: serve the run to Foxglove (hil_tools.run.live); port 0: any free
        self.live = live
        self.live_port: int | None = None
        self.live_udp_port = 0
        #: a ``hil_tools.run.fault_proxy.Faults`` put between the bridge and the rig emulator
        self.rig_faults = rig_faults
        self.proxy: Any = None
        # a domain leased by the caller (who releases it), e.g. to start a process of its own
        # on the run's domain before the run
        self.lease = lease
        self.cpu_latency = cpu_latency
        self.out = out
        self.rt_priority = rt_priority
        self.progress = progress
        self.wait_timeout_s = wait_timeout_s
        self.extra_clock_params = extra_clock_params or {}
        #: real time: the kernel's real-time budget as the run saw it (status.json)
        self.rt_budget: dict[str, Any] | None = None
        self.stop_on_node_exit = stop_on_node_exit
        self.node_died: str | None = None
        #: the name of the node whose exit ``node_died`` tells
        self.dead_node: str | None = None
        self.procs: list[Proc] = []
        self._env: dict[str, str] = {}
        self._stop_requested = False
        self._rt = 0
        #: where the run's processes run (issue 35), decided by :meth:`execute`
        self.placement = Placement(frozenset(), frozenset(), "none")
        self._warnings: list[str] = []

    @property
    def recorder_log(self) -> Path:
        """The log of the recorder's process (the composed graph's, when composed)."""
        return self.out / "logs" / ("compose.log" if self.sc.compose else "sim_clock.log")

    # ---------------------------------------------------------------- process control
    def _start(
        self, name: str, package: str, executable: str, params: dict[str, Any], env: dict[str, str]
    ) -> Proc:
        pfile = self.out / "params" / f"{name}.yaml"
        _params_file(pfile, params)
        cmd = ["ros2", "run", package, executable, "--ros-args", "--params-file", str(pfile)]
        return self._spawn(name, cmd, env)

    def _start_composed(self, params: dict[str, dict[str, Any]], env: dict[str, str]) -> Proc:
        """The whole graph in one process (``compose``): one parameter file per node, each
        keyed by its node's name (a ``/**`` file would set every node's parameters)."""
        cmd = ["ros2", "run", "airspring_compose", "compose", "--ros-args"]
        for name, p in params.items():
            pfile = self.out / "params" / f"{name}.yaml"
            _params_file(pfile, p, node=name)
            cmd += ["--params-file", str(pfile)]
        return self._spawn("compose", cmd, env)

    def _spawn(self, name: str, cmd: list[str], env: dict[str, str]) -> Proc:
        log = self.out / "logs" / f"{name}.log"
        # own session: a Ctrl-C in the terminal reaches only the orchestrator, which then
        # stops the graph in order
        with open(log, "wb") as fh:
            popen = subprocess.Popen(
                cmd,
                stdout=fh,
                stderr=subprocess.STDOUT,
                env=env,
                start_new_session=True,
                stdin=subprocess.DEVNULL,
            )
        # issue 35: the loop's processes on loop_cpus, the rig server and the live view on the
        # others (set now, while the wrapper is one thread: the node it starts, and every
        # thread of that, inherit it)
        if name in AUX_PROCS:
            self.placement.place_other(popen.pid)
        else:
            self.placement.place_loop(popen.pid)
        proc = Proc(name, cmd, popen, log)
        self.procs.append(proc)
        return proc

    def _on_signal(self, signum: int, _frame: Any) -> None:
        self.stop()

    def stop(self) -> None:
        """Ask a running :meth:`execute` (in another thread) to stop its graph, as SIGINT does:
        the run ends "failed", interrupted, every process it started stopped."""
        self._stop_requested = True

    # ---------------------------------------------------------------- the run
    def execute(self) -> RunResult:
        """Run the scenario: start the graph, supervise it, stop it, write status.json.

        Raises :class:`RunError` before anything starts when the scenario's ``loop_cpus``
        cannot be honoured on this machine (nothing is written then)."""
        try:
            self.placement = plan(self.sc.loop_cpus)
        except PlacementError as exc:
            raise RunError(str(exc)) from None
        with self.placement.orchestrator():
            return self._execute()

    def _execute(self) -> RunResult:
        prepare_out(self.out)
        self._warn()
        t0 = time.monotonic()
        lease = self.lease if self.lease is not None else DomainLease()
        rt = realtime_allowed(self.rt_priority)
        self._rt = rt
        latency = CpuLatencyRequest(self.cpu_latency)
        env = ros_env(lease.domain_id)
        self._env = env
        status, reason = "failed", "not started"
        clock: Proc | None = None
        old = {}
        if threading.current_thread() is threading.main_thread():
            old = {s: signal.signal(s, self._on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
        try:
            (self.out / "scenario.yaml").write_text(
                yaml.safe_dump(self.sc.to_dict(), sort_keys=False), encoding="utf-8"
            )
            clock = self._start_processes(rt, env)
            self._write_manifest(lease.domain_id, rt, latency.reason)
            self._announce(lease.domain_id)
            with self._rt_watch() as watch:
                status, reason = self._supervise(clock)
            self.rt_budget = watch.report() if watch is not None else None
            if status == "failed" and self.rt_budget and self.rt_budget["throttle"]:
                reason += f"\n{self.rt_budget['throttle']}"
            started = bool(last_progress(clock.log))
            if status == "failed" and clock.popen.poll() is None and self.node_died and started:
                if self.dead_node == "bridge":
                    # the graph's only way to the rig and the only writer of rig/feedback:
                    # no e-stop can reach the rig and nothing can report STOPPED (the recorder
                    # would wait its 15 s for it); a rig behind the link stops on its own
                    # command timeout, an in-process rig ended with the bridge. Decided here,
                    # where the process's exit is known at once: the recorder learns of a
                    # killed writer only from DDS discovery (its participant's lease, Fast DDS's
                    # default 20 s)
                    reason += (
                        "\nno safe stop through the graph: the bridge is gone (a rig behind the "
                        "link stops on its own command timeout)"
                    )
                else:
                    reason += self._safe_stop(clock)
        except Exception as exc:  # a process of the run that did not start: say which, why
            if reason == "not started":
                reason = f"not started: {str(exc).strip() or type(exc).__name__}"
            raise
        finally:
            self._stop_all(clock)
            if clock is not None and clock.returncode is None:
                clock.returncode = clock.popen.poll()
            for s, h in old.items():
                signal.signal(s, h)
            latency.release()
            if lease is not self.lease:
                lease.release()
            codes = {p.name: p.returncode for p in self.procs}
            result = RunResult(self.out, status, reason, codes, time.monotonic() - t0)
            self._write_status(result)
        return result

    @contextlib.contextmanager
    def _rt_watch(self) -> Iterator[rtbudget.RtBudgetWatch | None]:
        """Real time under SCHED_FIFO: the kernel's real-time budget watched (a throttle
        stops the loop for up to 50 ms: issue 34); otherwise nothing."""
        if self.sc.clock_mode != ClockMode.REALTIME or not self._rt:
            yield None
            return
        with rtbudget.RtBudgetWatch() as watch:
            yield watch

    def _start_processes(self, rt: int, env: dict[str, str]) -> Proc:
        """The run's processes: the rig server (if the run has one), the live view, and the
        graph, composed or one process per node; the recorder's process."""
        params = {n: {**self.sc.node_parameters(n), "rt_priority": rt} for n in NODES}
        self._start_emulator(params["bridge"], env)
        if self.live is not None:
            self._start_live(env)
        if self.sc.compose:
            return self._start_composed({**params, "sim_clock": self._clock_params(rt)}, env)
        for name in NODES:
            pkg, exe = self.sc.executable(name)  # the toolkit's, or the lab's own
            if name == "plant" and params[name].get("test_signal", "none") != "none":
                exe = "component_test"  # the component test in the plant's place
            self._start(name, pkg, exe, params[name], env)
        clock_params = self._clock_params(rt)
        rec = wiring.RECORDER
        return self._start(rec.name, rec.package, rec.executable, clock_params, env)

    def _announce(self, domain_id: int) -> None:
        """The run's first lines on the terminal: how to join it, and where the loop runs."""
        if not self.progress:
            return
        print(
            f"run: ROS_DOMAIN_ID={domain_id}, discovery LOCALHOST; attach a shell "
            f"with: scripts/attach {self.out}",
            flush=True,
        )
        if self.placement.placed:
            print(f"run: {self.placement.describe()}", flush=True)

    def _warn(self) -> None:
        """What the run is warned of, before anything starts (standard error, manifest)."""
        self._warnings = run_warnings(self.sc, self.placement)
        for warning in self._warnings:  # with or without progress
            print(f"run: warning: {warning}", file=sys.stderr, flush=True)

    def _clock_params(self, rt: int) -> dict[str, Any]:
        """The recorder's parameters."""
        # /clock in steps of half the smallest lookahead: in lockstep it never holds a
        # node back; in real time the nodes pace themselves by the wall clock and need
        # /clock only for their epoch. Either way it cuts the /clock deliveries.
        lookahead = min(int(self.sc.node_parameters(n).get("lookahead_ticks", 10)) for n in NODES)
        return {
            "clock_mode": self.sc.clock_mode,
            "mode": self.sc.mode,
            "clock_stride_ticks": max(1, lookahead // 2),
            # the nodes' priority: below them the recorder lags behind,
            # and the readers' backlog then stalls the writers' publish (seen as stalls of
            # tens of milliseconds in real time)
            "rt_priority": rt,
            "duration_s": float(self.sc.duration_s),
            "bag_path": str(self.out / "bag"),
            "bag_compression": self.sc.bag_compression,
            "bag_index": self.sc.bag_index,
            "bag_split_mb": float(self.sc.bag_split_mb),
            "bag_split_s": float(self.sc.bag_split_s),
            "live_port": self.live_udp_port,
            "live_every": live_decimation(self.live[1]) if self.live else 10,
            "timing_path": str(self.out / "timing.json"),
            "wait_timeout_s": float(self.wait_timeout_s),
            # issue 35: the bag writer's thread off the loop's CPUs, and where the loop ran
            "writer_cpus": format_cpulist(self.placement.others),
            "loop_cpus": format_cpulist(self.placement.loop),
            "loop_isolation": self.placement.isolation,
            **self.extra_clock_params,
        }

    def _stop_all(self, clock: Proc | None) -> None:
        """Every process of the run, in order: the recorder (it closes the bag), the nodes,
        then the rig emulator once it has reached its safe state, then the link's proxy."""
        rig = [p for p in self.procs if p.name == "rig_emulator"]
        nodes = [p for p in self.procs if p is not clock and p not in rig]
        if clock is not None and clock.popen.poll() is None:
            stop_procs([clock])  # the recorder first: it closes the bag
        stop_procs(nodes)
        if rig:  # last: the bridge's BYE (or its silence) puts it in its safe state
            wait_for_rig_stop(self.out / "logs" / "rig_emulator.jsonl", RIG_STOP_WAIT_S, rig[0])
        stop_procs(rig)
        if self.proxy is not None:
            self.proxy.stop()
            (self.out / "rig_proxy.json").write_text(json.dumps(self.proxy.stats(), indent=2))

    def _start_emulator(self, bridge: dict[str, Any], env: dict[str, str]) -> Proc | None:
        """``rig_backend: udp`` without a ``rig_port``: start the rig emulator for the run, with
        a new key (mode 0600, in the run folder) and the bridge's rig parameters; the bridge
        gets its port and key. With a ``rig_port`` the rig is the user's (already there)."""
        if bridge.get("rig_backend") != RigBackend.UDP or int(bridge.get("rig_port", 0)):
            return None
        from test_rig_bridge.params import BRIDGE, LINK_PARAMS
        from test_rig_bridge.rig_link import write_key

        key_file = self.out / "rig.key"
        write_key(key_file)
        physics = {k: v for k, v in bridge.items() if k in BRIDGE.names and k not in LINK_PARAMS}
        physics["watchdog_ticks"] = bridge.get("watchdog_ticks", 20)
        pfile = self.out / "params" / "rig_emulator.yaml"
        pfile.write_text(yaml.safe_dump(physics, sort_keys=True), encoding="utf-8")
        ready = self.out / "rig_emulator.port"
        args = [
            "--port",
            "0",
            "--ready",
            str(ready),
            "--key-file",
            str(key_file),
            "--clock",
            self.sc.clock_mode,
            "--command-timeout-ms",
            str(self.rig_timeout_ms),
            "--log",
            str(self.out / "logs" / "rig_emulator.jsonl"),
            # the rig controller is its own real-time target, the loop's time master: in real
            # time one SCHED_FIFO level above the graph's (it costs little, and a graph that
            # takes both cores must not delay the rig's steps; issue 34)
            "--rt-priority",
            str(rig_rt_priority(int(bridge.get("rt_priority", 0)), self.sc.clock_mode)),
        ]
        if self.sc.rig_server == RigServer.C:  # the same rig as options (it reads no YAML)
            cmd = [str(RIG_SERVER_C), *args, *c_server_args(bridge)]
        else:
            cmd = ["ros2", "run", "test_rig_bridge", "rig_emulator", *args, "--params", str(pfile)]
        proc = self._spawn("rig_emulator", cmd, env)
        deadline = time.monotonic() + 30.0
        while not ready.exists():
            if proc.popen.poll() is not None or time.monotonic() > deadline:
                raise RunError(f"the rig emulator did not start:\n{tail(proc.log)}")
            time.sleep(0.05)
        port = int(ready.read_text())
        if self.rig_faults is not None:
            from hil_tools.run.fault_proxy import UdpFaultProxy

            self.proxy = UdpFaultProxy(("127.0.0.1", 0), ("127.0.0.1", port), self.rig_faults)
            self.proxy.start()
            port = self.proxy.address[1]
        bridge["rig_port"] = port
        bridge["rig_key_file"] = str(key_file)
        return proc

    def _start_live(self, env: dict[str, str]) -> Proc:
        """The live view (hil_tools.run.live) on the run's domain; waits until it serves."""
        assert self.live is not None
        port, rate = self.live
        ready = self.out / "live.port"
        cmd = [sys.executable, "-m", "hil_tools.run.live", "--port", str(port), "--rate", str(rate)]
        proc = self._spawn("live", [*cmd, "--ready", str(ready)], env)
        deadline = time.monotonic() + 30.0
        while not ready.exists():
            if proc.popen.poll() is not None or time.monotonic() > deadline:
                raise RunError(f"the live view did not start:\n{tail(proc.log)}")
            time.sleep(0.05)
        ws_port, udp_port = ready.read_text().split()
        self.live_port, self.live_udp_port = int(ws_port), int(udp_port)
        if self.progress:
            print(
                f"run: live view for Foxglove on ws://127.0.0.1:{self.live_port} "
                f"(loop topics at {rate:g} Hz; layout config/foxglove_fig10.json)",
                flush=True,
            )
        return proc

    def _safe_stop(self, clock: Proc) -> str:
        """After a failure: the recorder commands the rig's safe state and records on until
        the rig reports it (sim_clock, SIGUSR1); what it saw, for the run's status."""
        signal_proc(clock, signal.SIGUSR1)
        with contextlib.suppress(subprocess.TimeoutExpired):
            clock.popen.wait(timeout=SAFE_STOP_WAIT_S)
        safe = self._timing().get("safe_stop") or {}
        if "stopped_after_s" in safe:
            return (
                f"\nrig safe: STOPPED {safe['stopped_after_s']} s (wall) after the e-stop, "
                f"at sample {safe['stopped_tick']}"
            )
        if safe:
            return f"\nrig not STOPPED after the e-stop: {safe.get('note', '')}"
        return "\nthe recorder did not report a safe stop"

    def _supervise(self, clock: Proc) -> tuple[str, str]:
        printer = ProgressPrinter(self.sc.name, clock.log) if self.progress else None
        # a backstop for a graph that neither finishes nor fails (sim_clock has its own stall
        # timeout; this catches a recorder starved or hung beyond it)
        limit_s = self.wait_timeout_s + 60.0 + WALL_PER_SIM_S * self.sc.duration_s
        deadline = time.monotonic() + limit_s
        while True:
            if self._stop_requested:
                return "failed", "interrupted by a signal to the orchestrator"
            if time.monotonic() > deadline:
                return "failed", (
                    f"the run took longer than {limit_s:.0f} s of wall time "
                    f"({WALL_PER_SIM_S:.0f} s per second of sim time, plus "
                    f"start-up); stopped. sim_clock's last output:\n"
                    f"{tail(clock.log)}"
                )
            rc = clock.popen.poll()
            if self._a_node_died(clock) and self.stop_on_node_exit:
                # a node died while the run was on: stop the rest, keep the bag
                return "failed", str(self.node_died)
            if rc is not None:
                if self.node_died is not None:
                    return "failed", self.node_died
                if rc == 0:
                    return "completed", "ran the whole duration"
                return "failed", self._recorder_failure(rc, clock)
            if printer is not None:
                printer.update()
            # a run's end is seen within 50 ms (every test and sweep point waits for it)
            time.sleep(0.05)

    def _timing(self) -> dict[str, Any]:
        """The recorder's timing.json ({} while there is none)."""
        try:
            data = json.loads((self.out / "timing.json").read_text())
        except (OSError, ValueError):
            return {}
        return data if isinstance(data, dict) else {}

    def _recorder_failure(self, rc: int, clock: Proc) -> str:
        safe = self._timing().get("safe_stop") or {}
        if safe:
            text = f"{safe.get('cause')}; rig status {safe.get('rig_status')}"
            if "stopped_after_s" in safe:
                text += f", STOPPED {safe['stopped_after_s']} s (wall) after the e-stop"
            return text
        return f"{clock.name} exited with code {rc}:\n{tail(clock.log)}"

    def _a_node_died(self, clock: Proc) -> bool:
        """True once a node (not the recorder) has exited; its reason in ``node_died``."""
        if self.node_died is not None:
            return True
        for p in self.procs:
            if p is not clock and p.name not in AUX_PROCS and p.popen.poll() is not None:
                self.dead_node = p.name
                self.node_died = (
                    f"node '{p.name}' exited with code {p.popen.returncode} "
                    f"during the run; last output:\n{tail(p.log)}"
                )
                return True
        return False

    def _write_manifest(self, domain_id: int, rt_priority: int, cpu_latency: str) -> None:
        data = {
            "scenario": self.sc.name,
            "seed": self.sc.seed,
            "ros_domain_id": domain_id,
            "rt_priority": rt_priority,
            "cpu_dma_latency": cpu_latency,
            "placement": {
                "loop_cpus": format_cpulist(self.placement.loop),
                "other_cpus": format_cpulist(self.placement.others),
                "isolation": self.placement.isolation,
                "text": self.placement.describe(),
            },
            "fastdds_profile": self._env.get("FASTRTPS_DEFAULT_PROFILES_FILE", ""),
            "warnings": self._warnings,
            "git": git_commit(),
            "versions": versions(),
            "host": {
                "machine": platform.machine(),
                "cpus": os.cpu_count(),
                "system": platform.platform(),
            },
            "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
            "commands": {p.name: p.cmd for p in self.procs},
            "pids": {p.name: p.popen.pid for p in self.procs},
            # the ROS nodes of the run (`ros2 node list` in a shell that joined it waits for
            # these, or says which are missing)
            "ros_nodes": sorted(f"/{n}" for n in (*NODES, "sim_clock")),
        }
        (self.out / "manifest.json").write_text(json.dumps(data, indent=2), encoding="utf-8")

    def _write_status(self, result: RunResult) -> None:
        data = {
            "status": result.status,
            "reason": result.reason,
            "returncodes": result.returncodes,
            "wall_time_s": round(result.wall_s, 3),
            "signals_sent": {p.name: p.signals_sent for p in self.procs},
            "finished": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
            # real time: the kernel's real-time budget per CPU, and any throttle (rtbudget)
            "rt_budget": self.rt_budget,
        }
        (self.out / "status.json").write_text(json.dumps(data, indent=2), encoding="utf-8")
        if self.progress and sys.stderr.isatty():
            sys.stderr.write("\n")
