"""The machine's real-time readiness for a 1 kHz loop, on one page (``scripts/rt_check``).

What cyclictest and the ROS 2 real-time guides look at, one finding each with a verdict (ok /
warn / info) and what to change: preemption, isolated CPUs, the frequency governor, SMT, RT
throttling, the memlock and real-time priority limits, the timer slack, the idle states,
irqbalance. Then the floor: an empty SCHED_FIFO loop that sleeps to its 1 kHz due times
(``clock_nanosleep``, TIMER_ABSTIME, CLOCK_MONOTONIC) and records how late it wakes, the best a
node of the graph could do here. With ``--load`` also beside
:mod:`hil_tools.machine.loadgen`'s load, free on every CPU and kept off the loop's: what keeping
other work off its core buys.

    scripts/rt_check [--seconds 10] [--cpu N] [--priority 20] [--load] [--json FILE]

A report: exit code 0 whatever it finds, 2 on bad arguments.
"""

from __future__ import annotations

import argparse
import contextlib
import ctypes
import os
import platform
import resource
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hil_runtime.cpus import CpuListError, format_cpulist, online_cpus, parse_cpulist
from hil_tools.machine.loadgen import Load, LoadStartError

CLOCK_MONOTONIC, TIMER_ABSTIME = 1, 1  # <time.h>
#: the toolkit's default real-time budget: the share of periods that may start 1 ms or more
#: late before a real-time run counts as not kept
BUDGET = 0.01
#: the kernel's default RT throttling (sched_rt_runtime_us of sched_rt_period_us) and slack
RT_RUNTIME_DEFAULT_US = 950_000
SLACK_DEFAULT_NS = 50_000
CPU = Path("sys/devices/system/cpu")


class _Timespec(ctypes.Structure):
    _fields_ = [("tv_sec", ctypes.c_long), ("tv_nsec", ctypes.c_long)]


@dataclass(frozen=True)
class Finding:
    """One line of the report: what was looked at, what was found, the verdict (``ok``,
    ``warn``: it costs the loop, ``info``: worth knowing, nothing to change) and what to
    change when not ok."""

    name: str
    found: str
    verdict: str
    advice: str = ""


# --- reading the machine (through ``root``, so that a test can hand a fake tree) --------


def read(root: Path, rel: str | Path) -> str:
    """The text of ``root/rel``; "" when it cannot be read (absent, no permission)."""
    try:
        return (root / rel).read_text(encoding="utf-8", errors="replace").strip()
    except OSError:
        return ""


def _cpus(root: Path, rel: str | Path) -> frozenset[int]:
    """The CPU list in ``root/rel``; none when absent or not a CPU list."""
    try:
        return parse_cpulist(read(root, rel))
    except CpuListError:
        return frozenset()


def _word(cpus: frozenset[int] | set[int]) -> str:
    """``CPU 3`` or ``CPUs 0-1``."""
    return ("CPU " if len(cpus) == 1 else "CPUs ") + format_cpulist(cpus)


def cpus_online_at(root: Path) -> frozenset[int]:
    """The CPUs online by the tree at ``root`` (this machine's where the tree has none)."""
    return _cpus(root, CPU / "online") or online_cpus()


def _cmdline(root: Path) -> dict[str, str]:
    """The kernel's command line as ``{name: value}`` (``""`` for a bare flag), up to ``--``."""
    out: dict[str, str] = {}
    for word in read(root, "proc/cmdline").split():
        if word == "--":
            break
        name, _, value = word.partition("=")
        out[name] = value
    return out


def shield_cpus(root: Path) -> frozenset[int]:
    """The CPUs ``scripts/isolate`` keeps free of other work now (empty: not active), by its
    own :func:`hil_tools.machine.isolate.shield`; under a ``root`` other than ``/``, its state file
    there."""
    from hil_tools.machine.isolate import shield

    state = None if root == Path("/") else root / "run/airspring-hil/isolate.json"
    found = shield(state)
    return found.cpus if found is not None else frozenset()


# --- the findings ---------------------------------------------------------------------------


def kernel(root: Path) -> Finding:
    """PREEMPT_RT or not: on a kernel without it, long non-preemptible kernel sections (disk,
    network, memory compaction) can hold the loop's wake-up for milliseconds."""
    version = read(root, "proc/sys/kernel/version")
    release = read(root, "proc/sys/kernel/osrelease")
    if read(root, "sys/kernel/realtime") == "1" or "PREEMPT_RT" in version:
        return Finding("kernel", f"{release} PREEMPT_RT", "ok")
    debug = read(root, "sys/kernel/debug/sched/preempt")  # "none voluntary (full) lazy"
    mode = next((w.strip("()") for w in debug.split() if w.startswith("(")), "")
    mode = mode or _cmdline(root).get("preempt", "")
    dynamic = "PREEMPT_DYNAMIC" in version
    how = "PREEMPT_DYNAMIC" if dynamic else ("PREEMPT" if "PREEMPT" in version else "no PREEMPT")
    how += f", mode {mode}" if mode else (", mode: debugfs not readable" if dynamic else "")
    advice = "boot a PREEMPT_RT kernel (Debian: linux-image-rt-amd64; Ubuntu Pro: realtime)"
    if dynamic and mode in ("none", "voluntary"):
        advice += "; until then preempt=full on the kernel command line"
    return Finding("kernel", f"{release}, not PREEMPT_RT ({how})", "warn", advice)


def isolation(root: Path) -> Finding:
    """CPUs kept free of other work (``isolcpus``, ``nohz_full``, ``rcu_nocbs``, or
    scripts/isolate's cpuset): the loop then shares its core with nothing, ticks and RCU
    callbacks included."""
    cmd = _cmdline(root)
    iso = _cpus(root, CPU / "isolated")
    shield = shield_cpus(root)
    kinds = [f"{k}={cmd[k]}" for k in ("isolcpus", "nohz_full", "rcu_nocbs") if k in cmd]
    found = (
        f"isolated: {format_cpulist(iso) or 'none'}"
        f" ({' '.join(kinds) or 'no isolcpus, nohz_full, rcu_nocbs'}); scripts/isolate: "
        + (f"active on {_word(shield)}" if shield else "not active")
    )
    online = cpus_online_at(root)
    if iso or shield:
        return Finding("isolation", found, "ok")
    if len(online) < 2:
        return Finding("isolation", found + "; one CPU: nothing to isolate", "info")
    c = max(online)
    return Finding(
        "isolation",
        found,
        "warn",
        f"isolcpus={c} nohz_full={c} rcu_nocbs={c} on the kernel command line, or "
        f"scripts/isolate while the runs go; then loop_cpus: '{c}' in the scenario",
    )


def governor(root: Path) -> Finding:
    """The CPU frequency governor: anything but ``performance`` lowers the clock when the CPU
    looks idle (a 1 kHz loop mostly sleeps) and ramps it up late, stretching each sample."""
    files = sorted((root / CPU).glob("cpu[0-9]*/cpufreq/scaling_governor"))
    if not files:
        return Finding("governor", "no cpufreq: on a VM the hypervisor sets the clock", "info")
    by: dict[str, set[int]] = {}
    for f in files:
        by.setdefault(read(f.parent, f.name) or "?", set()).add(int(f.parent.parent.name[3:]))
    found = "; ".join(f"{g} on {_word(c)}" for g, c in sorted(by.items()))
    if set(by) == {"performance"}:
        return Finding("governor", found, "ok")
    return Finding(
        "governor",
        found,
        "warn",
        "performance on every CPU: cpupower frequency-set -g performance "
        "(or write performance to cpu*/cpufreq/scaling_governor)",
    )


def smt(root: Path) -> Finding:
    """SMT (hyper-threading): a sibling thread shares the loop core's execution units and
    caches, so work on the sibling slows the loop down even with the loop's CPU isolated."""
    control = read(root, CPU / "smt/control")
    active = read(root, CPU / "smt/active")
    if control in ("notsupported", "notimplemented"):
        return Finding("smt", f"{control}: no sibling threads (on a VM: the host's)", "info")
    if control in ("off", "forceoff") or active == "0":
        return Finding("smt", f"control {control or '?'}, active {active or '?'}", "ok")
    if not control:
        return Finding("smt", "not reported by this kernel", "info")
    return Finding(
        "smt",
        f"control {control}, active {active}: the loop's core has a sibling thread",
        "warn",
        "nosmt on the kernel command line (or write off to /sys/devices/system/cpu/smt/control)"
        ", or keep the loop core's sibling free too",
    )


def throttling(root: Path) -> Finding:
    """RT throttling: SCHED_FIFO threads may use ``sched_rt_runtime_us`` of each
    ``sched_rt_period_us`` on each CPU; the rest goes to normal work. The backstop against a
    runaway real-time thread. A loop that sleeps every period can still reach it: what counts
    is the real-time load per CPU (one process per node on two cores here ran up to 842-950 ms
    of a second under SCHED_FIFO on a CPU and was throttled: bench/writer_priority.json); every
    real-time run watches it (hil_tools/machine/rtbudget.py)."""
    try:
        runtime = int(read(root, "proc/sys/kernel/sched_rt_runtime_us"))
        period = int(read(root, "proc/sys/kernel/sched_rt_period_us"))
    except ValueError:
        return Finding("rt throttle", "not readable", "info")
    if runtime < 0:
        return Finding(
            "rt throttle",
            f"off (sched_rt_runtime_us -1, period {period} us): a runaway SCHED_FIFO thread "
            "keeps its CPU for good",
            "warn",
            f"echo {RT_RUNTIME_DEFAULT_US} > /proc/sys/kernel/sched_rt_runtime_us (the default):"
            " a 1 kHz loop that sleeps every period gains nothing from -1, the machine loses "
            "its backstop",
        )
    share = runtime / period if period > 0 else 0.0
    found = (
        f"{runtime} of {period} us: SCHED_FIFO threads may run {share:.0%} of each CPU's "
        "time, the rest goes to normal work; a graph whose real-time load on a CPU reaches it "
        "is stopped there until the period ends (each real-time run's status.json says if it "
        "was; -1 disables it, and with it the backstop against a runaway SCHED_FIFO thread)"
    )
    if share >= 0.5:
        return Finding("rt throttle", found, "ok")
    return Finding(
        "rt throttle",
        found,
        "warn",
        f"echo {RT_RUNTIME_DEFAULT_US} > /proc/sys/kernel/sched_rt_runtime_us (the default)",
    )


def _has_cap(root: Path, bit: int) -> bool:
    """Whether this process holds the capability ``bit`` (``CapEff`` of /proc/self/status)."""
    for line in read(root, "proc/self/status").splitlines():
        if line.startswith("CapEff:"):
            return bool(int(line.split()[1], 16) >> bit & 1)
    return False


def memlock(root: Path, limit: int | None = None) -> Finding:
    """The memlock limit: a node's ``lock_memory`` (``mlockall``, no page fault while the
    loop runs) needs CAP_IPC_LOCK or a limit above what the process maps (about 100 MB)."""
    soft = resource.getrlimit(resource.RLIMIT_MEMLOCK)[0] if limit is None else limit
    cap = _has_cap(root, 14)  # CAP_IPC_LOCK; root holds it
    size = "unlimited" if soft == resource.RLIM_INFINITY else f"{soft / 2**20:g} MB"
    found = f"RLIMIT_MEMLOCK {size}" + (", CAP_IPC_LOCK (mlockall allowed)" if cap else "")
    if cap or soft == resource.RLIM_INFINITY:
        return Finding("memlock", found, "ok")
    return Finding(
        "memlock",
        found + ", no CAP_IPC_LOCK: mlockall of a node fails",
        "warn",
        "'@realtime - memlock unlimited' in /etc/security/limits.d/ and the user in group "
        "realtime (the ROS 2 real-time guide), or run as root",
    )


def rtprio(allowed: bool | None = None, priority: int = 20) -> Finding:
    """May this user run SCHED_FIFO (RLIMIT_RTPRIO, CAP_SYS_NICE, the cgroup's RT budget)?
    Tried in a child process, as the orchestrator does before a real-time run."""
    if allowed is None:
        from hil_tools.machine.realtime import realtime_allowed

        allowed = realtime_allowed(priority) > 0
    soft, hard = resource.getrlimit(resource.RLIMIT_RTPRIO)
    found = f"RLIMIT_RTPRIO {soft} (hard {hard}){', root' if os.geteuid() == 0 else ''}: "
    if allowed:
        return Finding("rt priority", found + f"SCHED_FIFO {priority} allowed", "ok")
    return Finding(
        "rt priority",
        found + f"SCHED_FIFO {priority} refused: the nodes run SCHED_OTHER",
        "warn",
        "'@realtime - rtprio 98' in /etc/security/limits.d/ and the user in group realtime (the"
        " ROS 2 real-time guide), or CAP_SYS_NICE; in a container also an RT budget for its "
        "cgroup (docker --cpu-rt-runtime)",
    )


def timer_slack(root: Path) -> Finding:
    """The timer slack: how much later than asked the kernel may end a SCHED_OTHER thread's
    timed sleep (to batch wake-ups); SCHED_FIFO threads get none."""
    try:
        ns = int(read(root, "proc/self/timerslack_ns"))
    except ValueError:
        return Finding("timer slack", "not readable", "info")
    found = (
        f"{ns} ns{' (the default)' if ns == SLACK_DEFAULT_NS else ''}: a SCHED_OTHER thread's "
        f"sleep may end up to {ns / 1000:g} us late; SCHED_FIFO threads get no slack"
    )
    if ns <= SLACK_DEFAULT_NS:
        return Finding("timer slack", found, "ok")
    return Finding(
        "timer slack",
        found,
        "warn",
        "a slack above the default was set for this session (systemd TimerSlackNSec=, "
        "prctl): SCHED_OTHER nodes wake later; 50000 ns or less",
    )


def cpuidle(root: Path) -> Finding:
    """The idle states: a CPU woken from a deep one runs the woken thread late. A run holds a
    0 us PM QoS request (``/dev/cpu_dma_latency``, the orchestrator's CpuLatencyRequest) so
    that idle CPUs poll instead, when it may write that file."""
    driver = read(root, CPU / "cpuidle/current_driver") or "none"
    gov = read(root, CPU / "cpuidle/current_governor_ro") or read(
        root, CPU / "cpuidle/current_governor"
    )
    writable = os.access(root / "dev/cpu_dma_latency", os.W_OK)
    found = f"driver {driver}" + (f", governor {gov}" if gov else "") + "; /dev/cpu_dma_latency "
    if writable:
        return Finding("cpuidle", found + "writable: a run holds a 0 us request", "ok")
    if driver == "none":
        return Finding("cpuidle", found + "not writable; no idle states to leave", "info")
    return Finding(
        "cpuidle",
        found + "not writable: a run cannot hold its 0 us request",
        "warn",
        "run as root or let the user write /dev/cpu_dma_latency (a udev rule); or "
        "processor.max_cstate=1 intel_idle.max_cstate=0 on the kernel command line",
    )


def irqbalance(root: Path) -> Finding:
    """irqbalance moves interrupts between CPUs as it sees fit, onto the loop's CPU too
    (version 1.8 and later leave isolcpus and nohz_full CPUs alone)."""
    pids = [
        p.name
        for p in (root / "proc").glob("[0-9]*")
        if p.name.isdigit() and read(p, "comm") == "irqbalance"
    ]
    if not pids:
        return Finding("irqbalance", "not running", "ok")
    found = f"running (pid {', '.join(sorted(pids, key=int))})"
    if _cpus(root, CPU / "isolated") or "nohz_full" in _cmdline(root):
        return Finding("irqbalance", found + "; the isolated CPUs are left alone (1.8+)", "info")
    return Finding(
        "irqbalance",
        found + ": interrupts may land on the loop's CPU",
        "warn",
        "IRQBALANCE_BANNED_CPULIST=<the loop's CPUs> in /etc/default/irqbalance, or stop it "
        "and set /proc/irq/*/smp_affinity_list away from the loop's CPU",
    )


def findings(
    root: Path = Path("/"), rt_allowed: bool | None = None, priority: int = 20
) -> list[Finding]:
    """Every finding, in the report's order (``rt_allowed`` None: tried in a child)."""
    before = (kernel, isolation, governor, smt, throttling, memlock)
    after = (timer_slack, cpuidle, irqbalance)
    return [*(f(root) for f in before), rtprio(rt_allowed, priority), *(f(root) for f in after)]


# --- the floor ------------------------------------------------------------------------------


def cpu_seconds() -> tuple[float, float]:
    """(busy, stolen) CPU-seconds of all CPUs since boot (/proc/stat: user + nice + system +
    irq + softirq, and steal)."""
    with open("/proc/stat", encoding="ascii") as fh:
        f = [int(x) for x in fh.readline().split()[1:]]
    user, nice, system, _idle, _iowait, irq, softirq, steal = f[:8]
    hz = os.sysconf("SC_CLK_TCK")
    return (user + nice + system + irq + softirq) / hz, steal / hz


def _sleep_loop(n: int, period_ns: int) -> np.ndarray:
    """How late (ns) each of ``n`` wake-ups at ``t0 + k * period_ns`` came."""
    libc = ctypes.CDLL("libc.so.6", use_errno=True)
    sleep = libc.clock_nanosleep
    ts_p = ctypes.POINTER(_Timespec)
    sleep.argtypes = [ctypes.c_int, ctypes.c_int, ts_p, ts_p]
    late = np.empty(n, dtype=np.int64)
    ts = _Timespec()
    t0 = time.monotonic_ns() + 10 * period_ns
    for k in range(n):
        due = t0 + k * period_ns
        ts.tv_sec, ts.tv_nsec = divmod(due, 1_000_000_000)
        sleep(CLOCK_MONOTONIC, TIMER_ABSTIME, ctypes.byref(ts), None)
        late[k] = time.monotonic_ns() - due
    return late


def floor(
    seconds: float, priority: int = 20, cpu: int | None = None, period_ns: int = 1_000_000
) -> dict[str, Any]:
    """The machine's wake-up latency floor: an empty loop at ``1e9 / period_ns`` Hz, this
    thread under SCHED_FIFO ``priority`` (when allowed; 0: not asked) and on ``cpu`` (None:
    where it runs), for ``seconds``. Also the CPU time the machine was busy and the host stole
    meanwhile (/proc/stat). The thread's policy and CPUs are restored after.

    Returns p50/p99/p99.9/max in us, the wake-ups 200 us and 1 ms or more late, and
    ``share_1ms``: the share of periods that started 1 ms or more late.
    """
    policy, param = os.sched_getscheduler(0), os.sched_getparam(0)
    cpus = os.sched_getaffinity(0)
    if cpu is not None:
        os.sched_setaffinity(0, {cpu})
    fifo = False
    if priority > 0:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
            fifo = True
        except OSError as exc:
            print(f"SCHED_FIFO not applied: {exc}", file=sys.stderr)
    n = max(1, round(seconds * 1e9 / period_ns))
    busy0, steal0 = cpu_seconds()
    wall0 = time.monotonic()
    try:
        us = _sleep_loop(n, period_ns) / 1e3
    finally:
        if fifo:
            os.sched_setscheduler(0, policy, param)
        os.sched_setaffinity(0, cpus)
    busy1, steal1 = cpu_seconds()
    over_1ms = int((us >= 1000).sum())
    return {
        "samples": n,
        "sched_fifo": fifo,
        "priority": priority,
        "cpu": cpu,
        "p50_us": float(np.percentile(us, 50)),
        "p99_us": float(np.percentile(us, 99)),
        "p999_us": float(np.percentile(us, 99.9)),
        "max_us": float(us.max()),
        "over_200us": int((us >= 200).sum()),
        "over_1ms": over_1ms,
        "share_1ms": over_1ms / n,
        "wall_s": time.monotonic() - wall0,
        "busy_cpu_s": busy1 - busy0,
        "steal_s": steal1 - steal0,
    }


def default_cpu(root: Path = Path("/")) -> int:
    """The loop's CPU: the first isolated one (isolcpus or scripts/isolate), else the highest
    online (CPU 0 takes most of the machine's interrupts and housekeeping)."""
    online = online_cpus()
    free = (_cpus(root, CPU / "isolated") | shield_cpus(root)) & online
    return min(free) if free else max(online)


def floors_beside_load(seconds: float, priority: int, cpu: int) -> dict[str, dict[str, Any]]:
    """The floor beside the load generator, free on every CPU (``free``), kept off the loop's
    CPU (``confined``), and confined with the loop's CPU kept busy below the floor (``busy``: a
    SCHED_IDLE spinner there, as a real loop's CPU looks to a VM's host, which may then take
    the vCPU away: the floor's ``steal_s``)."""
    others = online_cpus() - {cpu}
    plans: list[tuple[str, frozenset[int] | None, bool]] = [("free", None, False)]
    if others:
        plans += [("confined", others, False), ("busy", others, True)]
    out: dict[str, dict[str, Any]] = {}
    for label, cpus, busy in plans:
        with contextlib.ExitStack() as stack:
            load = stack.enter_context(Load(cpus=cpus))
            if busy:
                stack.enter_context(Load(("idle",), frozenset({cpu})))
            time.sleep(0.3)  # every worker at its work (the mem worker's arrays allocated)
            r = floor(seconds, priority, cpu)
            r["load"] = load.describe() + (f", CPU {cpu} kept busy" if busy else "")
        out[label] = r
    return out


# --- the page -------------------------------------------------------------------------------


def _floor_line(label: str, r: dict[str, Any]) -> str:
    """One floor, with its verdict against the toolkit's real-time budget."""
    within = "within" if r["share_1ms"] <= BUDGET else "not within"
    verdict = f"{within} the {BUDGET:.0%} budget" if r["sched_fifo"] else "SCHED_FIFO refused"
    return (
        f"floor   {label}: p50 {r['p50_us']:.0f} / p99 {r['p99_us']:.0f} / max "
        f"{r['max_us']:.0f} us late, {r['share_1ms']:.2%} of {r['samples']} periods 1 ms or "
        f"more late, host steal {r['steal_s']:.2f} s -> {verdict}"
    )


def header(root: Path) -> str:
    """The machine: host, CPUs online, kernel."""
    online = cpus_online_at(root)
    release = read(root, "proc/sys/kernel/osrelease") or platform.release()
    version = read(root, "proc/sys/kernel/version") or platform.version()
    return (
        f"rt_check on {platform.node()}: {len(online)} CPUs online "
        f"({format_cpulist(online)}), kernel {release} ({version})"
    )


def page(report: dict[str, Any]) -> list[str]:
    """The report as the page's lines: header, findings, floors, the summary."""
    lines = [report["machine"]["header"]]
    for f in report["findings"]:
        line = f"{f['verdict']:<4}  {f['name']:<12} {f['found']}"
        lines.append(line + (f"  -> {f['advice']}" if f["advice"] else ""))
    fl = report["floor"]
    if "error" in fl:
        lines.append(f"floor   not measured: {fl['error']}")
    else:
        lines.append(_floor_line(f"CPU {fl['cpu']}, idle", fl))
    for label, r in report.get("load", {}).items():
        lines.append(_floor_line(f"CPU {r['cpu']}, beside {r['load']} ({label})", r))
    if "load_error" in report:
        lines.append(f"floor   beside the load: not measured: {report['load_error']}")
    lines.append(f"        CPU latency request: {report['cpu_dma_latency']}")
    lines.append(
        f"ready for 1 kHz: {'yes' if report['ready'] else 'no'}, {report['warnings']} warnings"
    )
    return lines


def ready(report: dict[str, Any]) -> bool:
    """The floor within the budget under SCHED_FIFO, and beside the load (when measured) with
    the load kept off the loop's CPU and that CPU busy, as a run with loop_cpus has it (a VM's
    host may take a busy vCPU away where it leaves an idle one alone)."""

    def within(r: dict[str, Any]) -> bool:
        return "error" not in r and bool(r["sched_fifo"]) and r["share_1ms"] <= BUDGET

    load = report.get("load", {})
    real = load.get("busy") or load.get("confined") or load.get("free")
    return within(report["floor"]) and (real is None or within(real))


def measure(a: argparse.Namespace, cpu: int, report: dict[str, Any]) -> None:
    """The floors into ``report``, under the 0 us CPU latency request a run holds."""
    from hil_tools.machine.realtime import CpuLatencyRequest

    req = CpuLatencyRequest()
    report["cpu_dma_latency"] = req.reason
    try:
        report["floor"] = floor(a.seconds, a.priority, cpu)
        if a.load:
            report["load"] = floors_beside_load(a.seconds, a.priority, cpu)
    except OSError as exc:  # the CPU outside this process's cpuset, ...
        report["floor"] = {"error": f"on CPU {cpu}: {exc}", "cpu": cpu}
    except LoadStartError as exc:
        report["load_error"] = str(exc)
    finally:
        req.release()
