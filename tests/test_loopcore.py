"""The nodes' per-sample logic without ROS: watchdogs, input checks, events."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from airspring_graph import spec
from hil_runtime.loopcore import Level, LoopStatus
from hil_runtime.ticks import Selected
from quarter_car_sim.cores import ActuatorLoop, PlantLoop
from quarter_car_sim.models.quarter_car import QuarterCarParams, StrutMode
from suspension_controller.control import ControllerLoop, ControllerParams
from test_rig_bridge.loop import BridgeLoop
from test_rig_bridge.params import rig_config
from test_rig_bridge.rig import RigStatus


def sel(value: Any, age: int = 0) -> Selected[Any]:
    return Selected(value, tick=-1, age=age)


STATE = (0.01, 0.1, 0.0, 0.0, -0.01, -0.1)
ROAD = (0.0, 0.0, 0.0)


@pytest.mark.parametrize(
    ("age", "state", "status", "event"),
    [
        (0, STATE, LoopStatus.OK, None),
        (20, STATE, LoopStatus.OK, None),  # at the limit: still fresh enough
        (21, STATE, LoopStatus.WATCHDOG, "watchdog"),
        (0, (math.nan, *STATE[1:]), LoopStatus.INVALID_INPUT, "invalid_input"),
        (0, (math.inf, *STATE[1:]), LoopStatus.INVALID_INPUT, "invalid_input"),
        (25, (math.nan, *STATE[1:]), LoopStatus.WATCHDOG, "watchdog"),  # age first
    ],
)
def test_controller_watchdog_and_input_check(
    age: int, state: tuple[float, ...], status: LoopStatus, event: str | None
) -> None:
    core = ControllerLoop(ControllerParams.of_kind("skyhook"), watchdog_ticks=20)
    out = core.compute(5, {"quarter_car/state": sel(state, age), "road/preview": sel(ROAD)})
    cmd = out["actuator/command"]
    assert cmd["status"] == status
    if status is LoopStatus.OK:
        assert cmd["u_act"] == pytest.approx(-1750.0 * 0.1)  # skyhook u = k dz_B
    else:
        assert cmd["u_act"] == 0.0
    events = core.take_events()
    assert [e.key for e in events] == ([event] if event else [])
    assert all(e.level is Level.ERROR for e in events)


def test_a_controller_in_watchdog_does_not_advance_its_integrator() -> None:
    core = ControllerLoop(ControllerParams(k_i=1000.0), watchdog_ticks=2)
    core.compute(0, {"quarter_car/state": sel(STATE, 5), "road/preview": sel(ROAD)})
    assert core.law.integral == 0.0
    core.compute(1, {"quarter_car/state": sel(STATE, 0), "road/preview": sel(ROAD)})
    assert core.law.integral == pytest.approx(1e-3 * STATE[4])


@pytest.mark.parametrize(
    ("u", "upstream", "age", "status"),
    [
        (500.0, LoopStatus.OK, 0, LoopStatus.OK),
        (500.0, LoopStatus.OK, 21, LoopStatus.WATCHDOG),
        (math.nan, LoopStatus.OK, 0, LoopStatus.INVALID_INPUT),
        (500.0, LoopStatus.WATCHDOG, 0, LoopStatus.WATCHDOG),  # the controller's, passed on
        (500.0, LoopStatus.INVALID_INPUT, 0, LoopStatus.INVALID_INPUT),
    ],
)
def test_actuator_valve_closes_on_a_stale_invalid_or_faulted_command(
    u: float, upstream: LoopStatus, age: int, status: LoopStatus
) -> None:
    core = ActuatorLoop(ideal=True, watchdog_ticks=20)
    st = core.compute(1, {"actuator/command": sel((u, int(upstream)), age)})["actuator/state"]
    assert st["status"] == status
    # the ideal actuator follows u at once: the force shows whether the valve got u or 0
    assert st["delta_f_act"] == pytest.approx(500.0 if status is LoopStatus.OK else 0.0)


def test_plant_replaces_a_non_finite_input_by_zero_and_reports_it() -> None:
    core = PlantLoop(QuarterCarParams(), StrutMode.INTERNAL)
    out = core.compute(
        0, {"road/preview": sel((math.nan, 0.0, 0.0, math.inf)), "actuator/state": sel(0.0)}
    )
    assert all(math.isfinite(v) for v in out["quarter_car/state"].values())
    assert [e.key for e in core.take_events()] == ["invalid_input"]


def test_plant_holds_the_mean_road_and_gives_f_w_of_one_instant() -> None:
    """F_W at t_k combines the wheel state and the road of t_k (sent ahead as *_next); over
    the step the road is held at the mean of its two ends."""
    from quarter_car_sim.models.quarter_car import OUTPUT_NAMES, QuarterCar

    p = QuarterCarParams()
    core = PlantLoop(p, StrutMode.INTERNAL)
    road = (0.01, 0.2, 0.02, 0.3)  # z_R, dz_R at t_{k-1}; at t_k
    st = core.compute(0, {"road/preview": sel(road), "actuator/state": sel(0.0)})[
        "quarter_car/state"
    ]
    qc = QuarterCar(p, StrutMode.INTERNAL)
    x = qc.step(np.zeros(4), np.array([0.015, 0.25, 0.0]))
    assert st["z_w"] == pytest.approx(x[2], abs=1e-15)
    f_w = p.c_t * (0.02 - x[2]) + p.d_t * (0.3 - x[3])
    assert st["f_w"] == pytest.approx(f_w, rel=1e-12)
    assert qc.output(x, np.array([0.02, 0.3, 0.0]))[OUTPUT_NAMES.index("f_w")] == pytest.approx(
        f_w, rel=1e-12
    )


def _bridge(watchdog: int = 20) -> BridgeLoop:
    v = spec.resolve("bridge", {"hold_ticks": 2})
    return BridgeLoop(rig_config(v, watchdog))


def _rig_inputs(age: int = 0, act_status: int = 0) -> dict[str, Selected[Any]]:
    return {"rig/command": sel((0.0, 0.0), age), "actuator/state": sel((0.0, 0.0022, act_status))}


@pytest.mark.parametrize(
    ("kw", "estop"),
    [({"age": 21}, False), ({"act_status": int(LoopStatus.WATCHDOG)}, False), ({}, True)],
)
def test_bridge_goes_to_its_safe_state_and_reports_it_once(kw: dict[str, int], estop: bool) -> None:
    core = _bridge()
    core.estop = estop
    fb = core.compute(0, _rig_inputs(**kw))["rig/feedback"]
    assert fb["status"] == RigStatus.SAFE_HOLD
    events = core.take_events()
    assert [e.key for e in events] == ["rig_status:SAFE_HOLD"]
    core.compute(1, _rig_inputs(**kw))
    assert core.take_events() == []  # no new event while the status stays


def test_bridge_runs_with_fresh_inputs() -> None:
    core = _bridge()
    fb = core.compute(0, _rig_inputs())["rig/feedback"]
    assert fb["status"] == RigStatus.RUNNING and core.take_events() == []


@pytest.mark.parametrize(("spring", "latency"), [("linear", 1), ("thermo", 3)])
def test_the_rig_links_latency_budget_delays_the_feedback_by_as_many_samples(
    spring: str, latency: int
) -> None:
    """Lockstep over the link (and its offline reference): the rig's answer to command k is the
    feedback of sample k + rig_latency_ticks, as in real time; before it, the rig at rest."""
    base = spec.resolve("bridge", {"spring": spring})
    link = spec.resolve(
        "bridge", {"spring": spring, "rig_backend": "udp", "rig_latency_ticks": latency}
    )
    plain = BridgeLoop(rig_config(base, 20))
    late = BridgeLoop(rig_config(link, 20))
    rows = []
    for k in range(40):
        z = 0.01 * math.sin(0.3 * k)
        inp = {"rig/command": sel((z, 0.0)), "actuator/state": sel((5.0 * k, 0.0022, 0))}
        rows.append((plain.compute(k, inp)["rig/feedback"], late.compute(k, inp)["rig/feedback"]))
    for k in range(latency):
        rest = rows[k][1]
        assert (
            rest["z_meas"] == 0.0 and rest["f_meas"] == rest["f_static"] == rows[0][0]["f_static"]
        )
    for k in range(latency, 40):
        assert rows[k][1] == rows[k - latency][0]
