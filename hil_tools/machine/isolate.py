"""Machine-wide CPU isolation for a lab's HiL PC, with an undo: ``scripts/isolate`` (issue 35).

A run pins its loop to the scenario's ``loop_cpus``, but the rest of the machine (daemons, a
desktop, a compiler, interrupts) still runs there too. ``scripts/isolate CPUS`` (root, only ever
run by hand) moves all other work off CPUS with the cpuset cgroups (v1 or v2) and the IRQ
affinities, and makes the group ``airspring-hil`` that a run's loop processes enter
(:func:`shield`). ``--undo`` restores what it changed; ``--status`` says what is isolated.

Crash safety: every original value is written to the state file (``$AIRSPRING_ISOLATE_STATE``,
else ``/run/airspring-hil/isolate.json``) before anything changes; undo works from whatever it
records, is idempotent, and after a reboot (another boot id) only removes it.
Exit codes: 0 done (``--status``: isolated); 1 failed midway, an undo left a group, or
``--status``: not isolated; 2 refused, nothing changed.
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hil_runtime.cpus import (
    CpuListError,
    format_cpulist,
    isolated_cpus,
    online_cpus,
    parse_cpulist,
)

STATE_ENV = "AIRSPRING_ISOLATE_STATE"
DEFAULT_STATE = Path("/run/airspring-hil/isolate.json")
#: The cpuset the rest of the machine is moved into (v1 only) and the loop's own group.
SYSTEM_GROUP = "airspring-system"
HIL_GROUP = "airspring-hil"
BOOT_ID = Path("/proc/sys/kernel/random/boot_id")
MOUNTS = Path("/proc/mounts")
IRQ_DIR = Path("/proc/irq")
PROC = Path("/proc")
#: The state file's format (undo reads the fields it knows).
FORMAT = 1

State = dict[str, Any]


class IsolateError(RuntimeError):
    """A refusal: nothing was changed; the message is one line that says why."""


class ApplyError(RuntimeError):
    """A change failed midway: the state file records what to restore (``--undo``)."""


@dataclass(frozen=True)
class Shield:
    """An active isolation, as a run sees it."""

    cpus: frozenset[int]  # the isolated CPUs
    procs: Path | None  # airspring-hil's cgroup.procs: a loop process writes "0" to it to enter


def _read(path: Path) -> str:
    try:
        return path.read_text(encoding="utf-8").strip()
    except (OSError, UnicodeDecodeError):
        return ""


def _write(path: Path, text: str) -> None:
    """One value to a kernel file, as ``echo text > path``: never created, refusals raised."""
    fd = os.open(path, os.O_WRONLY | os.O_TRUNC)
    try:
        os.write(fd, f"{text}\n".encode())
    finally:
        os.close(fd)


def _mkdir(path: Path) -> None:  # a seam, as _write and _rmdir: the tests fake a kernel
    path.mkdir()


def _rmdir(path: Path) -> None:
    path.rmdir()


def _ids(path: Path) -> list[int]:
    return [int(w) for w in _read(path).split() if w.isdigit()]


def _cpu_word(cpus: frozenset[int]) -> str:
    return f"CPU{'s' if len(cpus) > 1 else ''} {format_cpulist(cpus)}"


def _plural(n: int, word: str) -> str:
    return f"{n} {word}{'' if n == 1 else 's'}"


def _hex_mask(cpus: frozenset[int]) -> str:
    """{0, 3} -> ``"9"``: the kernel's hex bitmap (``default_smp_affinity``), in 32-bit words
    separated by commas."""
    digits = f"{sum(1 << c for c in cpus):x}"
    return ",".join(reversed([digits[max(0, i - 8) : i] for i in range(len(digits), 0, -8)]))


def _narrow(old: frozenset[int], within: frozenset[int]) -> frozenset[int]:
    """What is left of ``old`` on ``within``; all of ``within`` where nothing is (a pin to
    CPU 0 stays on CPU 0, a pin to an isolated CPU goes to the housekeeping CPUs)."""
    return (old & within) or within


def default_state() -> Path:
    """The state file: ``$AIRSPRING_ISOLATE_STATE``, else ``/run/airspring-hil/isolate.json``
    (a tmpfs: a reboot, which ends any isolation, also removes it)."""
    env = os.environ.get(STATE_ENV, "")
    return Path(env) if env else DEFAULT_STATE


def _save_state(state_file: Path, state: State) -> None:
    """Atomically (tmp + rename): a crash leaves the old file or the new one. Mode 0644: it
    holds only CPU lists, paths and pids, and a run as a normal user must read it."""
    state_file.parent.mkdir(parents=True, exist_ok=True)
    tmp = state_file.with_name(f".{state_file.name}.{os.getpid()}.tmp")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
    os.fchmod(fd, 0o644)
    with os.fdopen(fd, "w", encoding="utf-8") as f:
        json.dump(state, f, indent=1)
        f.flush()
        os.fsync(f.fileno())
    tmp.replace(state_file)


def _load_state(state_file: Path) -> State | None:
    try:
        state = json.loads(state_file.read_text(encoding="utf-8"))
    except FileNotFoundError:
        return None
    except ValueError:
        state = None
    if not isinstance(state, dict) or "boot_id" not in state or "root" not in state:
        raise IsolateError(f"{state_file} is not a state file of scripts/isolate; remove it")
    return state


def _version_of(root: Path) -> int | None:
    if "cpuset" in _read(root / "cgroup.controllers").split():
        return 2
    if (root / "cpuset.cpus").is_file() and (root / "tasks").is_file():
        return 1
    return None


def find_hierarchy(cgroup_root: Path | None = None) -> tuple[int, Path]:
    """The cpuset hierarchy, as (cgroup version, root). Why both versions: current
    distributions mount the unified v2 hierarchy at /sys/fs/cgroup, older and container hosts
    a v1 cpuset one. ``cgroup_root`` (a test's own cgroup) is taken when it is either kind."""
    if cgroup_root is not None:
        version = _version_of(cgroup_root)
        if version is None:
            raise IsolateError(f"{cgroup_root} is not a cpuset cgroup (v1 or v2)")
        return version, cgroup_root
    for line in _read(MOUNTS).splitlines():
        fields = line.split()
        if len(fields) < 4:
            continue
        mount, fstype = Path(fields[1]), fields[2]
        if fstype == "cgroup2" and _version_of(mount) == 2:
            return 2, mount
        if fstype == "cgroup" and "cpuset" in fields[3].split(","):
            return 1, mount
    raise IsolateError(
        "no cpuset cgroup hierarchy found (neither cgroup v2 with the cpuset controller "
        "nor a v1 cpuset mount in /proc/mounts)"
    )


def _check_cpus(cpus: frozenset[int], online: frozenset[int]) -> None:
    listed = f"(online: {format_cpulist(online)})"
    if not cpus:
        raise IsolateError("no CPU given (e.g. scripts/isolate 1)")
    if cpus - online:
        raise IsolateError(f"{_cpu_word(cpus - online)} not online {listed}")
    if cpus >= online:
        raise IsolateError(f"{_cpu_word(cpus)} leaves no CPU for the rest {listed}")


def _plan_children(parent: Path, within: frozenset[int], v1: bool) -> list[list[str]]:
    """[file, old, new] of the cpusets below ``parent`` that may use an isolated CPU. v1: every
    level, deepest first (v1 keeps a child's CPUs within its parent's at every write), an empty
    cpuset left so (it holds no task); v2: the direct children, "" (inherit: all) narrowed too
    (a v2 child's effective CPUs are within its parent's)."""
    out: list[list[str]] = []
    for child in sorted(p for p in parent.iterdir() if p.is_dir()):
        old_text = _read(child / "cpuset.cpus")
        old = parse_cpulist(old_text)
        new = old if v1 and not old else _narrow(old, within)
        if v1:
            out += _plan_children(child, new or within, v1)
        if new != old:
            out.append([str(child / "cpuset.cpus"), old_text, format_cpulist(new)])
    return out


def _start_time(tid: int) -> int | None:
    """The task's start time in clock ticks since boot (field 22 of /proc/TID/stat): with the
    tid, it names one task, so an undo never touches a task that reused the number."""
    text = _read(PROC / str(tid) / "stat")
    try:
        return int(text[text.rindex(")") + 2 :].split()[19])
    except (ValueError, IndexError):
        return None


def _plan_tasks(procs: Path, hk: frozenset[int]) -> list[list[Any]]:
    """[tid, start time, old CPUs, new CPUs] of every thread of the processes in ``procs``
    whose affinity reaches an isolated CPU (v2: the processes in the root cgroup itself)."""
    out: list[list[Any]] = []
    for pid in _ids(procs):
        try:
            tids = sorted(int(p.name) for p in (PROC / str(pid) / "task").iterdir())
            olds = [frozenset(os.sched_getaffinity(tid)) for tid in tids]
        except (OSError, ValueError):
            continue  # exited meanwhile
        for tid, old in zip(tids, olds, strict=True):
            start, new = _start_time(tid), _narrow(old, hk)
            if start is not None and new != old:
                out.append([tid, start, format_cpulist(old), format_cpulist(new)])
    return out


def _plan_irqs(hk: frozenset[int]) -> list[list[str]]:
    """[file, old, new] of every IRQ's ``smp_affinity_list``, then ``default_smp_affinity``."""
    out: list[list[str]] = []
    try:
        numbered = sorted((int(d.name), d) for d in IRQ_DIR.iterdir() if d.name.isdigit())
    except OSError:
        return out
    for _n, d in numbered:
        old = _read(d / "smp_affinity_list")
        try:
            new = format_cpulist(_narrow(parse_cpulist(old), hk))
        except CpuListError:
            continue
        if old:
            out.append([str(d / "smp_affinity_list"), old, new])
    old = _read(IRQ_DIR / "default_smp_affinity")
    if old:
        out.append([str(IRQ_DIR / "default_smp_affinity"), old, _hex_mask(hk)])
    return out


def _plan(
    version: int, root: Path, cpus: frozenset[int], online: frozenset[int], irqs: bool
) -> State:
    """Every original value that isolating changes, read before anything is changed."""
    hk = online - cpus
    created = [root / SYSTEM_GROUP, root / HIL_GROUP] if version == 1 else [root / HIL_GROUP]
    for group in created:
        if group.exists():
            raise IsolateError(
                f"{group} exists but no isolation is recorded (a state file lost?): "
                "move its tasks out and rmdir it first"
            )
    state: State = dict(format=FORMAT, boot_id=_read(BOOT_ID), cgroup=version, root=str(root))
    state.update(cpus=format_cpulist(cpus), housekeeping=format_cpulist(hk), applied=False)
    state.update(created=[str(g) for g in created], hil=str(root / HIL_GROUP))
    state.update(time=time.strftime("%Y-%m-%d %H:%M:%S"), irqs=_plan_irqs(hk) if irqs else [])
    if version == 1:
        state.update(mems=_read(root / "cpuset.mems"), subtree=False, tasks=[])
        state["hil_cpus"] = _read(root / "cpuset.cpus") or format_cpulist(online)
        state["children"] = _plan_children(root, hk, v1=True)
    else:
        subtree = "cpuset" not in _read(root / "cgroup.subtree_control").split()
        state.update(mems="", hil_cpus=format_cpulist(online), subtree=subtree)
        state["children"] = _plan_children(root, hk, v1=False)
        state["tasks"] = _plan_tasks(root / "cgroup.procs", hk)
    return state


def move_tasks(src: Path, dst: Path, passes: int = 3) -> tuple[int, int]:
    """Write every task listed in ``src`` (``tasks``, ``cgroup.procs``) to ``dst``: moved into
    that group; (moved, refused). Why passes: a task may fork before it is moved, its child
    born where it was. An exited task (ESRCH) counts as neither; one the kernel refuses (a
    per-CPU kernel thread: EINVAL) is skipped and counted."""
    tried: set[int] = set()
    moved = refused = 0
    for _ in range(passes):
        pending = [t for t in _ids(src) if t not in tried]
        if not pending:
            break
        for tid in pending:
            tried.add(tid)
            try:
                _write(dst, str(tid))
            except ProcessLookupError:
                continue
            except OSError:
                refused += 1
            else:
                moved += 1
    return moved, refused


def _set_affinity(tid: int, cpus: frozenset[int]) -> str:
    try:
        os.sched_setaffinity(tid, cpus)
    except ProcessLookupError:
        return "gone"
    except OSError:
        return "refused"
    return "done"


def _apply_tasks(state: State) -> tuple[int, int]:
    """The planned affinities, (changed, refused); the state keeps only the tasks changed."""
    results = [_set_affinity(e[0], parse_cpulist(e[3])) for e in state["tasks"]]
    state["tasks"] = [e for e, r in zip(state["tasks"], results, strict=True) if r == "done"]
    return len(state["tasks"]), results.count("refused")


def _give_to_sudo_user(group: Path) -> None:
    """The loop's group to the user who ran ``sudo scripts/isolate``: a run as that user then
    moves its loop processes in (cgroup v1; v2 also asks for the root's cgroup.procs)."""
    uid = os.environ.get("SUDO_UID")
    if not uid or not uid.isdigit():
        return
    for name in ("cgroup.procs", "tasks"):
        with contextlib.suppress(OSError):
            os.chown(group / name, int(uid), -1)


def _apply_cgroups(state: State) -> tuple[int, int]:
    """The cgroup changes of the plan, in an order each version accepts; (moved, refused)."""
    root = Path(state["root"])
    if state["subtree"]:
        _write(root / "cgroup.subtree_control", "+cpuset")
    for path, _old, new in state["children"]:
        _write(Path(path), new)
    for group in (Path(g) for g in state["created"]):
        _mkdir(group)
        key = "hil_cpus" if group.name == HIL_GROUP else "housekeeping"
        _write(group / "cpuset.cpus", state[key])
        if state["cgroup"] == 1:
            _write(group / "cpuset.mems", state["mems"])
        if group.name == HIL_GROUP:
            _give_to_sudo_user(group)
    if state["cgroup"] == 1:
        return move_tasks(root / "tasks", root / SYSTEM_GROUP / "tasks")
    return _apply_tasks(state)


def _apply_irqs(state: State) -> tuple[int, int]:
    """The IRQ affinities; a refusal (EIO: a managed IRQ; EPERM) is skipped and counted.
    Returns (moved, skipped) of the numbered IRQs; the state keeps only those changed."""
    done: list[list[str]] = []
    moved = skipped = 0
    for entry in state["irqs"]:
        path, old, new = entry
        numbered = Path(path).name == "smp_affinity_list"
        if new != old:
            try:
                _write(Path(path), new)
            except OSError:
                skipped += int(numbered)
                continue
            done.append(entry)
        moved += int(numbered)
    state["irqs"] = done
    return moved, skipped


def isolate(
    cpus: frozenset[int], state_file: Path, cgroup_root: Path | None = None, irqs: bool = True
) -> dict[str, Any]:
    """Move all other work (cpusets, cgroups, and with ``irqs`` the interrupts) off ``cpus``
    to the other online CPUs, and make the loop's group ``airspring-hil`` with every CPU. Why
    the state file first: after a crash midway ``undo(state_file)`` restores. Raises
    :class:`IsolateError` (nothing changed) or :class:`ApplyError` (changed in part)."""
    previous = _load_state(state_file)
    if previous is not None and previous["boot_id"] == _read(BOOT_ID):
        raise IsolateError(f"already isolated ({state_file}): undo first: {_undo_cmd(state_file)}")
    online = online_cpus()
    _check_cpus(cpus, online)
    version, root = find_hierarchy(cgroup_root)
    try:
        state = _plan(version, root, cpus, online, irqs)
        _save_state(state_file, state)
    except (OSError, CpuListError) as exc:
        raise IsolateError(f"cannot read the current settings or save them: {exc}") from exc
    try:
        moved, refused = _apply_cgroups(state)
        irqs_total = sum(Path(e[0]).name == "smp_affinity_list" for e in state["irqs"])
        irqs_moved, irqs_skipped = _apply_irqs(state)
        state["applied"] = True
        _save_state(state_file, state)
    except OSError as exc:
        raise ApplyError(
            f"failed midway ({exc}); {state_file} records what to restore: {_undo_cmd(state_file)}"
        ) from exc
    summary = dict(state, version=version, moved=moved, skipped=refused, irqs_total=irqs_total)
    summary.update(irqs_moved=irqs_moved, irqs_skipped=irqs_skipped, groups=len(state["children"]))
    summary["stale_removed"] = previous is not None
    return summary


def _remove_group(group: Path, root: Path, name: str) -> tuple[int, str]:
    """Tasks back to ``root``, then rmdir (retried: a task still exiting keeps it busy a while);
    (moved, "" or what is left)."""
    moved, problem = 0, ""
    for _ in range(5):
        moved += move_tasks(group / name, root / name)[0]
        try:
            _rmdir(group)
        except FileNotFoundError:
            return moved, ""
        except OSError as exc:
            problem = f"{group} ({exc.strerror})"
            if exc.errno != errno.EBUSY:
                break
            time.sleep(0.05)
        else:
            return moved, ""
    return moved, problem


def _write_back(entries: list[list[Any]]) -> tuple[int, int]:
    """The old values, last change first (v1: parents grow before their children); a file that
    is gone is fine. Returns (restored, failed)."""
    ok = failed = 0
    for path, old, _new in reversed(entries):
        if not Path(path).exists():
            continue
        try:
            _write(Path(path), old)
        except OSError:
            failed += 1
        else:
            ok += 1
    return ok, failed


def _restore_tasks(entries: list[list[Any]]) -> int:
    """The saved affinities of the tasks still alive; a tid now another task's is left alone."""
    alive = [(tid, old) for tid, start, old, _new in entries if _start_time(tid) == start]
    return [_set_affinity(tid, parse_cpulist(old)) for tid, old in alive].count("done")


def undo(state_file: Path) -> dict[str, Any]:
    """Restore what :func:`isolate` changed, from whatever ``state_file`` records. Why this
    forgiving: it must finish after a crash at any point of isolate (a value never changed is
    written back as it is, a group never made is fine) and twice is a no-op. After a reboot only
    the file is removed; it is kept when a group could not be removed, for another undo."""
    state = _load_state(state_file)
    if state is None:
        return {"absent": True}
    if state["boot_id"] != _read(BOOT_ID):
        state_file.unlink(missing_ok=True)
        return {"stale": True}
    root = Path(state["root"])
    name = "tasks" if state["cgroup"] == 1 else "cgroup.procs"
    moved, left = 0, []
    for group in reversed([Path(g) for g in state["created"]]):
        n, problem = _remove_group(group, root, name)
        moved += n
        if problem:
            left.append(problem)
    groups, _ = _write_back(state["children"])
    tasks = _restore_tasks(state["tasks"])
    if state["subtree"]:
        _write_back([[str(root / "cgroup.subtree_control"), "-cpuset", ""]])
    irqs, irqs_failed = _write_back(state["irqs"])
    if not left:
        state_file.unlink(missing_ok=True)
    out = dict(version=state["cgroup"], root=str(root), moved=moved, groups=groups, left=left)
    out.update(tasks=tasks, irqs=irqs, irqs_failed=irqs_failed)
    return out


def shield(state_file: Path | None = None) -> Shield | None:
    """The active isolation, for the orchestrator: the loop's own CPUs and the group its
    processes enter to use them. Why None, never an error: without an isolation (no file, a
    stale boot id, an unfinished isolate, the group gone) a run simply runs without."""
    try:
        state = _load_state(state_file or default_state())
    except (IsolateError, OSError):
        return None
    if state is None or state["boot_id"] != _read(BOOT_ID) or not state.get("applied"):
        return None
    hil = Path(state["hil"])
    if not hil.is_dir():
        return None
    return Shield(cpus=parse_cpulist(state["cpus"]), procs=hil / "cgroup.procs")


def _undo_cmd(state_file: Path) -> str:
    extra = "" if state_file == DEFAULT_STATE else f" --state {state_file}"
    return f"scripts/isolate --undo{extra}"


def isolate_lines(s: dict[str, Any], state_file: Path) -> list[str]:
    cpus, hk = parse_cpulist(s["cpus"]), parse_cpulist(s["housekeeping"])
    what = _plural(s["moved"], "task")
    if s["groups"]:
        what += f" and {_plural(s['groups'], 'cpuset' if s['version'] == 1 else 'cgroup')}"
    line = f"isolated {_cpu_word(cpus)}: {what} moved to {_cpu_word(hk)}"
    if s["skipped"]:
        n = s["skipped"]
        line += f" ({_plural(n, 'kernel thread')} stay{'s' if n == 1 else ''})"
    if s["irqs_total"]:
        line += f", {s['irqs_moved']} of {s['irqs_total']} IRQs moved"
    else:
        line += ", IRQs left as they are"
    stale = [f"{state_file} was from an earlier boot: replaced"] if s["stale_removed"] else []
    group = f"loop group: {s['hil']} (a run's loop processes enter it and pin to {_cpu_word(cpus)})"
    return [*stale, f"{line}; undo: {_undo_cmd(state_file)}", group]


def undo_lines(u: dict[str, Any], state_file: Path) -> list[str]:
    if u.get("absent"):
        return [f"not isolated (no {state_file}): nothing to undo"]
    if u.get("stale"):
        return [f"{state_file} was from an earlier boot (nothing is isolated): removed it"]
    line = (
        f"undone: {_plural(u['moved'], 'task')} back in {u['root']}, "
        f"{_plural(u['groups'], 'cpuset' if u['version'] == 1 else 'cgroup')}, "
        f"{u['tasks']} task affinities and {_plural(u['irqs'], 'IRQ')} restored"
    )
    if u["irqs_failed"]:
        line += f" ({u['irqs_failed']} IRQs refused)"
    lines = [line]
    if u["left"]:
        lines.append(f"still there: {', '.join(u['left'])}; {state_file} kept: run the undo again")
    return lines


def status(state_file: Path) -> int:
    kernel = isolated_cpus()
    note = [f"the kernel isolates {_cpu_word(kernel)} (isolcpus=)"] if kernel else []
    found = shield(state_file)
    state = _load_state(state_file)
    if found is None or state is None:
        line = "not isolated"
        if state is not None and state["boot_id"] != _read(BOOT_ID):
            line += f" ({state_file} is from an earlier boot: {_undo_cmd(state_file)} removes it)"
        elif state is not None:
            line += f": {state_file} records an unfinished isolate: {_undo_cmd(state_file)}"
        print("\n".join([line, *note]))
        return 1
    hk = parse_cpulist(state["housekeeping"])
    name = "tasks" if state["cgroup"] == 1 else "cgroup.procs"
    print(
        f"isolated {_cpu_word(found.cpus)} since {state['time']}: other work on {_cpu_word(hk)}"
        f" (cgroup v{state['cgroup']} cpuset {state['root']})"
    )
    hil = Path(state["hil"])
    print("\n".join([f"loop group: {hil} ({_plural(len(_ids(hil / name)), 'task')})", *note]))
    return 0


def refuse(message: str) -> int:
    print(f"isolate: {message}", file=sys.stderr)
    return 2
