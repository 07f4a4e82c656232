"""scripts/rt_check (issue 35): the findings on a fake /sys and /proc, the floor, the page."""

from __future__ import annotations

import importlib.util
import json
import os
import resource
from pathlib import Path

import pytest

from hil_runtime.cpus import format_cpulist, online_cpus
from hil_tools.cli.rt_check import main
from hil_tools.machine import rtcheck
from hil_tools.machine.realtime import realtime_allowed
from hil_tools.machine.rtcheck import (
    cpuidle,
    default_cpu,
    findings,
    floor,
    governor,
    irqbalance,
    isolation,
    kernel,
    memlock,
    rtprio,
    smt,
    throttling,
    timer_slack,
)

ROOT = Path(__file__).resolve().parents[1]
#: a plain 4-CPU machine without PREEMPT_RT, isolation or cpufreq
BASE = {
    "proc/sys/kernel/version": "#1 SMP PREEMPT_DYNAMIC Debian 6.1.0",
    "proc/sys/kernel/osrelease": "6.1.0-test-amd64",
    "proc/cmdline": "BOOT_IMAGE=/vmlinuz quiet",
    "sys/devices/system/cpu/online": "0-3",
    "sys/devices/system/cpu/isolated": "",
    "proc/sys/kernel/sched_rt_runtime_us": "950000",
    "proc/sys/kernel/sched_rt_period_us": "1000000",
    "proc/self/timerslack_ns": "50000",
    "sys/devices/system/cpu/cpuidle/current_driver": "intel_idle",
}


def tree(tmp_path: Path, files: dict[str, str] | None = None) -> Path:
    """BASE with ``files`` (path under the root: text) written under ``tmp_path``."""
    for rel, text in {**BASE, **(files or {})}.items():
        p = tmp_path / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(text + "\n")
    return tmp_path


@pytest.mark.parametrize(
    "files",
    [{"sys/kernel/realtime": "1"}, {"proc/sys/kernel/version": "#1 SMP PREEMPT_RT Debian"}],
)
def test_a_preempt_rt_kernel_is_ok(tmp_path: Path, files: dict[str, str]) -> None:
    f = kernel(tree(tmp_path, files))
    assert (f.verdict, f.advice) == ("ok", "")
    assert "PREEMPT_RT" in f.found and "6.1.0-test-amd64" in f.found


def test_a_kernel_without_preempt_rt_is_a_warning_naming_its_mode(tmp_path: Path) -> None:
    f = kernel(tree(tmp_path, {"sys/kernel/debug/sched/preempt": "none (voluntary) full lazy"}))
    assert f.verdict == "warn"
    assert "not PREEMPT_RT (PREEMPT_DYNAMIC, mode voluntary)" in f.found
    assert "PREEMPT_RT kernel" in f.advice and "preempt=full" in f.advice
    full = kernel(tree(tmp_path, {"sys/kernel/debug/sched/preempt": "none voluntary (full)"}))
    assert full.verdict == "warn" and "mode full" in full.found
    assert "preempt=full" not in full.advice  # already the best a non-RT kernel has


def test_isolated_cpus_are_ok_none_is_a_warning_with_the_command_line(tmp_path: Path) -> None:
    iso = isolation(
        tree(
            tmp_path,
            {
                "sys/devices/system/cpu/isolated": "3",
                "proc/cmdline": "quiet isolcpus=nohz,domain,3 nohz_full=3 rcu_nocbs=3 -- init=x",
            },
        )
    )
    assert (iso.verdict, iso.advice) == ("ok", "")
    assert "isolated: 3 (isolcpus=nohz,domain,3 nohz_full=3 rcu_nocbs=3)" in iso.found
    none = isolation(tree(tmp_path, {"sys/devices/system/cpu/isolated": "", "proc/cmdline": "q"}))
    assert none.verdict == "warn" and "isolated: none" in none.found
    assert "isolcpus=3 nohz_full=3 rcu_nocbs=3" in none.advice  # the highest CPU
    assert "loop_cpus: '3'" in none.advice and "scripts/isolate" in none.advice
    one = isolation(tree(tmp_path, {"sys/devices/system/cpu/online": "0"}))
    assert one.verdict == "info" and "one CPU" in one.found


def test_an_active_scripts_isolate_counts_as_isolation(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    isolate = pytest.importorskip("hil_tools.machine.isolate")
    monkeypatch.setattr(isolate, "shield", lambda state=None: isolate.Shield(frozenset({3}), None))
    f = isolation(tree(tmp_path))
    assert (f.verdict, f.advice) == ("ok", "")
    assert f.found.endswith("scripts/isolate: active on CPU 3")


def _governors(root: Path, *names: str) -> Path:
    for cpu, name in enumerate(names):
        p = root / f"sys/devices/system/cpu/cpu{cpu}/cpufreq/scaling_governor"
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(name + "\n")
    return root


def test_the_governor_powersave_is_a_warning_performance_is_ok(tmp_path: Path) -> None:
    root = tree(tmp_path)
    assert governor(root).verdict == "info" and "hypervisor" in governor(root).found  # no cpufreq
    slow = governor(_governors(root, "powersave", "powersave", "performance", "performance"))
    assert slow.verdict == "warn"
    assert slow.found == "performance on CPUs 2-3; powersave on CPUs 0-1"
    assert "cpupower frequency-set -g performance" in slow.advice
    fast = governor(_governors(root, *["performance"] * 4))
    assert (fast.verdict, fast.found, fast.advice) == ("ok", "performance on CPUs 0-3", "")


def test_rt_throttling_default_is_ok_off_and_starved_are_warnings(tmp_path: Path) -> None:
    default = throttling(tree(tmp_path))
    assert default.verdict == "ok" and "950000 of 1000000 us" in default.found
    assert "95%" in default.found and "-1 disables it" in default.found
    off = throttling(tree(tmp_path, {"proc/sys/kernel/sched_rt_runtime_us": "-1"}))
    assert off.verdict == "warn" and "runaway" in off.found
    assert "echo 950000 > /proc/sys/kernel/sched_rt_runtime_us" in off.advice
    starved = throttling(tree(tmp_path, {"proc/sys/kernel/sched_rt_runtime_us": "100000"}))
    assert starved.verdict == "warn" and "10%" in starved.found


@pytest.mark.parametrize(
    ("control", "active", "verdict"),
    [
        ("on", "1", "warn"),
        ("off", "0", "ok"),
        ("forceoff", "0", "ok"),
        ("notsupported", "0", "info"),
    ],
)
def test_smt(tmp_path: Path, control: str, active: str, verdict: str) -> None:
    cpu = "sys/devices/system/cpu"
    f = smt(tree(tmp_path, {f"{cpu}/smt/control": control, f"{cpu}/smt/active": active}))
    assert f.verdict == verdict
    assert ("nosmt" in f.advice) == (verdict == "warn")


def test_timer_slack_memlock_and_rt_priority(tmp_path: Path) -> None:
    root = tree(tmp_path)
    assert timer_slack(root).verdict == "ok" and "(the default)" in timer_slack(root).found
    wide = timer_slack(tree(tmp_path, {"proc/self/timerslack_ns": "200000"}))
    assert wide.verdict == "warn" and "200 us late" in wide.found
    low = memlock(root, limit=8 << 20)  # no /proc/self/status in the tree: no CAP_IPC_LOCK
    assert low.verdict == "warn" and "8 MB" in low.found and "memlock unlimited" in low.advice
    assert memlock(root, limit=resource.RLIM_INFINITY).verdict == "ok"
    capped = tree(tmp_path, {"proc/self/status": "Name:\tx\nCapEff:\t0000000000004000"})
    assert memlock(capped, limit=8 << 20).verdict == "ok"
    refused = rtprio(allowed=False)
    assert refused.verdict == "warn" and "rtprio 98" in refused.advice
    assert rtprio(allowed=True).verdict == "ok"


def test_cpuidle_and_irqbalance(tmp_path: Path) -> None:
    root = tree(tmp_path)
    deep = cpuidle(root)
    assert deep.verdict == "warn" and "intel_idle" in deep.found and "udev" in deep.advice
    none = cpuidle(tree(tmp_path, {"sys/devices/system/cpu/cpuidle/current_driver": "none"}))
    assert none.verdict == "info"
    held = cpuidle(tree(tmp_path, {"dev/cpu_dma_latency": ""}))
    assert held.verdict == "ok" and "writable" in held.found
    assert irqbalance(root).verdict == "ok"
    busy = irqbalance(tree(tmp_path, {"proc/812/comm": "irqbalance", "proc/9/comm": "bash"}))
    assert busy.verdict == "warn" and "pid 812" in busy.found and "BANNED" in busy.advice
    kept = irqbalance(tree(tmp_path, {"sys/devices/system/cpu/isolated": "3"}))
    assert kept.verdict == "info"


def test_findings_are_one_of_each_with_a_verdict_and_advice_when_not_ok(tmp_path: Path) -> None:
    got = findings(tree(tmp_path), rt_allowed=True)
    assert len({f.name for f in got}) == len(got) == 10
    for f in got:
        assert f.verdict in ("ok", "warn", "info")
        assert bool(f.advice) == (f.verdict == "warn"), f


def test_the_floor_measures_on_the_cpu_asked_and_restores_the_thread() -> None:
    cpus, policy = os.sched_getaffinity(0), os.sched_getscheduler(0)
    cpu = default_cpu()
    r = floor(0.2, priority=20, cpu=cpu)
    assert (os.sched_getaffinity(0), os.sched_getscheduler(0)) == (cpus, policy)
    assert r["samples"] == 200 and r["cpu"] == cpu
    assert r["sched_fifo"] is (realtime_allowed(20) == 20)  # as a child process finds it
    # an absolute sleep never ends early: every wake-up is late by 0 or more
    assert 0 <= r["p50_us"] <= r["p99_us"] <= r["p999_us"] <= r["max_us"]
    assert r["share_1ms"] == r["over_1ms"] / 200 and r["over_1ms"] <= r["over_200us"]
    assert r["wall_s"] >= 0.2  # 200 periods of 1 ms, the last one slept to its due time
    assert set(r) >= {"busy_cpu_s", "steal_s", "priority", "p999_us"}


def test_machine_latency_measures_with_the_same_floor() -> None:
    spec = importlib.util.spec_from_file_location(
        "machine_latency", ROOT / "bench/machine_latency.py"
    )
    assert spec is not None and spec.loader is not None
    ml = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(ml)
    assert ml.cpu_seconds is rtcheck.cpu_seconds
    r = ml.measure(0.05, 0)
    assert r["samples"] == 50 and r["sched_fifo"] is False and r["cpu"] is None


def test_the_floor_beside_the_load_free_and_confined(monkeypatch: pytest.MonkeyPatch) -> None:
    """The three loaded floors, placed as they should be (the load's own kinds are
    tests/test_loadgen.py's: here a CPU load alone, so that the pure suite stays short)."""
    from hil_tools.machine import loadgen

    def light(kinds: tuple[str, ...] = ("cpu",), cpus: frozenset[int] | None = None):  # type: ignore[no-untyped-def]
        return loadgen.Load(kinds, cpus)

    monkeypatch.setattr(rtcheck, "Load", light)
    cpu = default_cpu()
    got = rtcheck.floors_beside_load(0.1, 20, cpu)
    assert got["free"]["load"].startswith("cpu, free on")
    others = online_cpus() - {cpu}
    if others:
        assert got["confined"]["load"].endswith(f"confined to CPU {format_cpulist(others)}") or (
            got["confined"]["load"].endswith(f"confined to CPUs {format_cpulist(others)}")
        )
        assert got["busy"]["load"].endswith(f", CPU {cpu} kept busy")
        assert set(got) == {"free", "confined", "busy"}
    else:
        assert set(got) == {"free"}
    assert all(r["samples"] == 100 and r["cpu"] == cpu for r in got.values())


def test_main_writes_the_page_and_the_json(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "rt.json"
    assert main(["--seconds", "0.2", "--json", str(out)]) == 0
    page = capsys.readouterr().out.splitlines()
    assert page[0].startswith("rt_check on ") and "CPUs online" in page[0]
    assert page[-1].startswith("ready for 1 kHz: ") and page[-1].endswith(" warnings")
    assert len(page) <= 20  # one page
    data = json.loads(out.read_text())
    assert [f["name"] for f in data["findings"]] == [f.name for f in findings(rt_allowed=True)]
    assert data["floor"]["samples"] == 200 and "share_1ms" in data["floor"]
    assert data["warnings"] == sum(f["verdict"] == "warn" for f in data["findings"])
    assert data["ready"] is (data["floor"]["sched_fifo"] and data["floor"]["share_1ms"] <= 0.01)
    assert "load" not in data


@pytest.mark.parametrize(
    "bad", [["--cpu", "4096"], ["--seconds", "0"], ["--seconds", "x"], ["--priority", "0"]]
)
def test_bad_arguments_exit_2(bad: list[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(bad)
    assert exc.value.code == 2
