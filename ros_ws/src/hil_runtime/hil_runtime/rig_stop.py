"""The rig in the recorder's verdict (pure, no rclpy): the rig's status and fault names, the
one-line cause of a run whose rig left RUNNING, and the run's safe stop after a failure (issue
34's rule: a run is complete only if the rig was RUNNING with no fault in every sample)."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

#: Rig faults (RigFeedback.FAULT_*) that fail the run: the recorder starts the safe stop.
FAILING_FAULTS = {
    7: "rig link lost (the rig controller stopped answering)",
    8: "foreign writer on an input of the bridge",
}

#: RigFeedback's STATUS_* and FAULT_* by value (the names the rig's log uses; test_rig_bridge's
#: RigStatus / RigFault, which this package cannot import: tests/test_analysis.py keeps them equal)
RIG_STATUS_NAMES = ("RUNNING", "SAFE_HOLD", "SAFE_RAMP", "STOPPED")

RIG_FAULT_NAMES = (
    "NONE",
    "TRAVEL_LIMIT",
    "FORCE_LIMIT",
    "STALE_COMMAND",
    "INVALID_COMMAND",
    "EMERGENCY_STOP",
    "ACTUATOR_FAULT",
    "LINK_LOST",
    "FOREIGN_WRITER",
)


def status_name(names: tuple[str, ...], value: int) -> str:
    return names[value] if 0 <= value < len(names) else str(value)


def rig_stop_cause(status: int, fault: int, tick: int) -> str:
    """The one-line cause of a run whose rig left RUNNING (or reported a fault) at ``tick``,
    e.g. "rig stopped itself: STALE_COMMAND at tick 6958 (SAFE_HOLD)"."""
    state = status_name(RIG_STATUS_NAMES, status)
    if fault == 5:  # EMERGENCY_STOP: the e-stop (the operator's or a node's), not the rig's own
        return f"rig stopped by the e-stop: EMERGENCY_STOP at tick {tick} ({state})"
    what = status_name(RIG_FAULT_NAMES, fault) if fault else "left RUNNING without a fault"
    return f"rig stopped itself: {what} at tick {tick} ({state})"


#: The cause of fault 8 until the recorder has seen the writer itself and can name the topic.
BRIDGE_SAW_FOREIGN = FAILING_FAULTS[8]

#: Key of ``foreign_writers`` (timing.json) for such a writer until the topic is known.
BRIDGE_INPUT = "an input of the bridge"


class SafeStop:
    """The run's safe stop after a failure: the e-stop to the rig, then recording on until the
    rig reports STOPPED (or ``timeout_s`` of wall time), so that the bag holds the transition.

    The status values are those of ``RigFeedback`` (0 RUNNING ... 3 STOPPED). ``estop`` sends
    the e-stop, ``log`` logs an error line.
    """

    STOPPED = 3

    def __init__(
        self, estop: Callable[[], None], log: Callable[[str], None], dt: float, timeout_s: float
    ) -> None:
        self._estop, self._log, self.dt = estop, log, dt
        self.timeout_s = timeout_s
        self.cause = ""
        self.requested_tick = -1
        self.requested_s = 0.0
        self.safe_tick = -1
        self.safe_s = 0.0
        self.stopped_tick = -1
        self.stopped_s = 0.0
        self.last_status = -1

    def request(self, cause: str, tick: int) -> None:
        if self.cause:
            return
        self.cause, self.requested_tick, self.requested_s = cause, tick, time.monotonic()
        self._estop()
        self._log(f"{cause}: rig to its safe state (e-stop), recording on")

    def on_feedback(self, status: int, tick: int) -> None:
        self.last_status = status
        if status != 0 and self.safe_tick < 0:
            self.safe_tick, self.safe_s = tick, time.monotonic()
        if status == self.STOPPED and self.stopped_tick < 0:
            self.stopped_tick, self.stopped_s = tick, time.monotonic()

    def finished(self, now: float) -> bool:
        return self.stopped_tick >= 0 or now - self.requested_s > self.timeout_s

    def summary(self) -> dict[str, Any]:
        if not self.cause:
            return {}
        dt = self.dt
        out: dict[str, Any] = {
            "cause": self.cause,
            "requested_tick": self.requested_tick,
            "rig_status": self.last_status,
        }
        if self.safe_tick >= 0:
            out["safe_tick"] = self.safe_tick
            out["safe_after_s"] = round(self.safe_s - self.requested_s, 3)
            out["safe_after_sim_s"] = round((self.safe_tick - self.requested_tick) * dt, 3)
        if self.stopped_tick >= 0:
            out["stopped_tick"] = self.stopped_tick
            out["stopped_after_s"] = round(self.stopped_s - self.requested_s, 3)
            out["stopped_after_sim_s"] = round((self.stopped_tick - self.requested_tick) * dt, 3)
        else:
            # what the record covers: the recorder may have ended before its own limit (the
            # orchestrator's stop, a dead rig), and the note says the time it recorded
            waited = time.monotonic() - self.requested_s
            out["recorded_after_s"] = round(waited, 3)
            out["note"] = (
                f"the rig did not report STOPPED in the {waited:.1f} s recorded after the "
                f"e-stop (the recorder waits at most {self.timeout_s} s)"
            )
        return out
