"""The bridge node's per-sample logic (pure; see hil_runtime.loopcore), with its rig backend.

The backend is the test rig: :class:`VirtualRig` (the in-process
:class:`~test_rig_bridge.rig.TestRig`) or :class:`UdpRig` (a rig controller over the rig link,
:mod:`test_rig_bridge.remote`). Both take the same inputs of sample k-1 and return the rig's
measurement of sample k, so the rest of the graph cannot tell them apart.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping
from typing import Any, Protocol

from hil_runtime.loopcore import Fields, InputSpec, Level, LoopCore, LoopStatus
from hil_runtime.ticks import Selected

from .params import RigConfig
from .remote import RemoteRig, command_flags
from .rig import RigFault, RigInputs, RigOutput, RigStatus, TestRig
from .rig_link import Command, Feedback


class RigDriver(Protocol):
    """A test rig: the inputs of sample k-1 in, the measurement of sample k - ``delayed`` out
    (the virtual rig and lockstep over the link: of sample k, ``delayed`` 0; real time over
    the link: the feedback the sample is owed, ``delayed`` the latency budget)."""

    #: samples of the link's latency the backend's output already carries
    delayed: int
    #: the last step's output is older than it is owed (real time: the feedback came late)
    late: bool

    def step(self, k: int, inp: RigInputs, dz_set: float) -> RigOutput: ...

    def trip(self, fault: RigFault) -> None: ...

    def values(self) -> dict[str, Any]: ...


class VirtualRig:
    """The in-process virtual rig."""

    delayed = 0
    late = False

    def __init__(self, cfg: RigConfig) -> None:
        self.rig = TestRig(cfg.rig, cfg.thermo)

    def step(self, k: int, inp: RigInputs, dz_set: float) -> RigOutput:
        return self.rig.step(inp)

    def trip(self, fault: RigFault) -> None:
        self.rig.trip(fault)

    def values(self) -> dict[str, Any]:
        return {}


class UdpRig:
    """A rig controller over the rig link. A lost link is latched: from then on every command
    carries the e-stop and the published status is the last one the rig reported, with the
    fault LINK_LOST (the rig's own command timeout brings it to its safe state)."""

    late = False

    def __init__(self, remote: RemoteRig, cfg: RigConfig, rt_lost_ticks: int = 500) -> None:
        self.remote = remote
        self.rt_lost_ticks = rt_lost_ticks
        self.lost = False
        self.tripped: RigFault | None = None
        self._first_tick: int | None = None
        #: real time: the feedback of sample k is the answer to command k - latency
        self.latency = max(cfg.latency_ticks, 1)
        self.delayed = self.latency if remote.realtime else 0
        self._hello_tick = 0
        self._last = RigOutput(
            0.0, cfg.rig.static_force_n, cfg.rig.static_force_n, RigStatus.RUNNING, RigFault.NONE
        )

    def step(self, k: int, inp: RigInputs, dz_set: float) -> RigOutput:
        if self.remote.realtime:
            return self._step_realtime(k, inp, dz_set)
        estop = inp.estop or self.lost or self.tripped is not None
        cmd = Command(
            tick=k,
            z_set_m=inp.z_set,
            dz_set_mps=dz_set,
            delta_f_act_n=inp.delta_f_act,
            a_l_m2=inp.a_l,
            command_age_ticks=min(inp.command_age_ticks, 2**32 - 1),
            flags=command_flags(estop, inp.actuator_fault),
        )
        if self.lost and not self.remote.realtime:
            self.remote.send(cmd)  # the e-stop, without waiting: the link is known lost
            fb = None
        else:
            fb = self.remote.exchange(cmd)
        if self._link_lost(k, fb):
            self.lost = True
        if fb is None:
            fault = RigFault.LINK_LOST if self.lost else self._last.fault
            return RigOutput(
                self._last.z_meas, self._last.f_meas, self._last.f_static, self._last.status, fault
            )
        fault = fb.fault if self.tripped is None or fb.fault is not RigFault.NONE else self.tripped
        if self.lost:  # real time: the rig answers again, but the loss is latched
            fault = RigFault.LINK_LOST
        self._last = RigOutput(fb.z_meas_m, fb.f_meas_n, fb.f_static_n, fb.status, fault)
        return self._last

    def _step_realtime(self, k: int, inp: RigInputs, dz_set: float) -> RigOutput:
        """Real time: command k out at once, then the feedback sample k is owed (that of
        command k - latency) from what has arrived; plain values all the way (issue 34)."""
        remote = self.remote
        flags = 1  # ENABLE
        if inp.estop or self.lost or self.tripped is not None:
            flags |= 2  # ESTOP
        if inp.actuator_fault:
            flags |= 8  # ACTUATOR_FAULT
        if remote.sender.session_id is not None:
            remote.send_command(
                k,
                inp.z_set,
                dz_set,
                inp.delta_f_act,
                inp.a_l,
                min(inp.command_age_ticks, 0xFFFFFFFF),
                flags,
            )
        elif k - self._hello_tick >= REOPEN_EVERY_TICKS:
            remote.reopen()  # no WELCOME yet: offer again
            self._hello_tick = k
        remote.poll()
        owed = k - self.latency
        fb = remote.owed(owed) if owed >= 0 else None
        # late: the feedback owed had not come (the newest older one, or none yet, is used)
        self.late = owed >= 0 and (fb is None or fb[0] != owed)
        if self._first_tick is None:
            self._first_tick = k
        newest = remote.newest_tick if remote.newest_tick >= 0 else self._first_tick
        if k - newest > self.rt_lost_ticks and not self.lost:
            self.lost = True
            # the rig's command timeout has ended the session: a new one, to see and record
            # the rig's safe stop (the commands carry the e-stop from now on)
            remote.reopen()
            self._hello_tick = k
        if fb is None:
            last = self._last
            fault = RigFault.LINK_LOST if self.lost else last.fault
            return RigOutput(last.z_meas, last.f_meas, last.f_static, last.status, fault)
        fault = _FAULTS[fb[7]]
        if self.tripped is not None and fault is RigFault.NONE:
            fault = self.tripped
        if self.lost:  # the rig answers again, but the loss is latched
            fault = RigFault.LINK_LOST
        self._last = RigOutput(fb[3], fb[4], fb[5], _STATUSES[fb[6]], fault)
        return self._last

    def _link_lost(self, k: int, fb: Feedback | None) -> bool:
        """Lockstep: no answer after the retries. Real time: no feedback newer than
        ``rt_lost_ticks`` samples (the first samples may come before the first feedback)."""
        if not self.remote.realtime:
            return fb is None
        if self._first_tick is None:
            self._first_tick = k
        newest = fb.tick if fb is not None else self._first_tick
        return k - newest > self.rt_lost_ticks

    def trip(self, fault: RigFault) -> None:
        if self.tripped is None:
            self.tripped = fault

    def values(self) -> dict[str, Any]:
        out = self.remote.stats.values(self.remote.receiver)
        if self.remote.realtime and self.remote.reopen_sent:
            out["link_reopen_hellos"] = self.remote.reopen_sent
            out["link_reopened"] = self.remote.reopened
        return out


#: Real time, the link lost: a HELLO this often until a WELCOME opens a new session [samples]
REOPEN_EVERY_TICKS = 200

#: the rig's enumerations by value (the fast path's plain ints to the members)
_STATUSES = {int(x): x for x in RigStatus}
_FAULTS = {int(x): x for x in RigFault}


class BridgeLoop(LoopCore):
    """The test rig behind the bridge: set-point and actuator state in, feedback out.

    The rig's watchdog sees the age of the older of the two inputs; an actuator that reports a
    fault, or the emergency stop (:attr:`estop`, set by the node), also puts it in its safe
    state. Every change of the rig's status (and a lost rig link) is reported.
    """

    def __init__(self, cfg: RigConfig, backend: RigDriver | None = None) -> None:
        super().__init__()
        self.backend: RigDriver = backend if backend is not None else VirtualRig(cfg)
        self.estop = False
        #: the link's latency budget the backend does not carry itself (lockstep over the link,
        #: and the offline reference of such a run): the rig's outputs wait in this line, so
        #: that the feedback of sample k is the rig's answer to command k - latency, as in
        #: real time (tests/test_udp_backend.py)
        n = max(cfg.latency_ticks - self.backend.delayed, 0)
        # the rig at rest: the static force of its spring (TestRig's f_static)
        f0 = (
            cfg.rig.static_force_n
            if cfg.rig.spring == "linear"
            else cfg.thermo.geometry.static_force_n
        )
        rest = RigOutput(0.0, f0, f0, RigStatus.RUNNING, RigFault.NONE)
        self._line: deque[RigOutput] | None = deque([rest] * n) if n else None
        self._last: tuple[RigStatus, RigFault] = (RigStatus.RUNNING, RigFault.NONE)
        self.inputs = (
            InputSpec(
                "actuator/state",
                (0.0, cfg.thermo.geometry.a_l0, int(LoopStatus.OK)),
                lambda m: (m.delta_f_act, m.a_l, m.status),
            ),
            InputSpec("rig/command", (0.0, 0.0), lambda m: (m.z_set, m.dz_set)),
        )

    @property
    def rig(self) -> TestRig:
        """The virtual rig (VirtualRig backend only)."""
        assert isinstance(self.backend, VirtualRig)
        return self.backend.rig

    def refuse(self, topic: str) -> None:
        """A loop input had a foreign writer: the rig goes to its safe state."""
        self.backend.trip(RigFault.FOREIGN_WRITER)

    def compute(self, k: int, inputs: Mapping[str, Selected[Any]]) -> dict[str, Fields]:
        cmd, act = inputs["rig/command"], inputs["actuator/state"]
        d_f, a_l, act_status = act.value
        z_set, dz_set = cmd.value
        inp = RigInputs(
            z_set=z_set,
            command_age_ticks=max(cmd.age, act.age),
            delta_f_act=d_f,
            a_l=a_l,
            actuator_fault=act_status != LoopStatus.OK,
            estop=self.estop,
        )
        out = self.backend.step(k, inp, dz_set)
        self.output_stale = self.backend.late
        if self._line is not None:
            self._line.append(out)
            out = self._line.popleft()
        if (out.status, out.fault) != self._last:
            self._report(out)
        return {
            "rig/feedback": {
                "z_meas": float(out.z_meas),
                "f_meas": float(out.f_meas) if math.isfinite(out.f_meas) else 0.0,
                "f_static": float(out.f_static),
                "status": int(out.status),
                "fault_code": int(out.fault),
            }
        }

    def _report(self, out: RigOutput) -> None:
        status_changed = out.status is not self._last[0]
        self._last = (out.status, out.fault)
        level = Level.ERROR if out.fault is not RigFault.NONE else Level.WARN
        if out.fault is RigFault.LINK_LOST:
            self.report(
                "rig_link_lost",
                Level.ERROR,
                "the rig controller stopped answering; "
                "commands now carry the e-stop (the rig's own timeout acts)",
            )
        if status_changed:
            self.report(
                f"rig_status:{out.status.name}",
                level,
                f"rig {out.status.name} (fault {out.fault.name})",
                fault=int(out.fault),
                status=int(out.status),
            )
