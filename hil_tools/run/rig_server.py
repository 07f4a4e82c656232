"""The rig server of a run: the C server's command line for the bridge's rig, and its
priority beside the graph (the Python emulator's are the bridge's parameters file)."""

from __future__ import annotations

from typing import Any

from hil_runtime.vocabulary import ClockMode
from hil_tools.run.domain import ROOT, RunError

#: rig_link_c's example rig server (scripts/setup builds it), for ``rig_server: c``
RIG_SERVER_C = ROOT / "rig_link_c" / "build" / "rig_server"


def c_server_args(bridge: dict[str, Any]) -> list[str]:
    """The C rig server's options for the bridge's rig parameters (``params/rig_emulator.yaml``
    for the Python emulator): the same rig, its filter's coefficients as exact hex floats (so
    that its force is the Python rig's to the bit), its SCHED_FIFO priority the nodes'."""
    from test_rig_bridge.params import BRIDGE, rig_config
    from test_rig_bridge.rig import butterworth_coefficients

    if not RIG_SERVER_C.exists():
        raise RunError(f"{RIG_SERVER_C} is not built (scripts/setup builds rig_link_c)")
    v = BRIDGE.resolve({k: x for k, x in bridge.items() if k in BRIDGE.names})
    cfg = rig_config(v, int(bridge.get("watchdog_ticks", 20)))
    r = cfg.rig
    b, a = butterworth_coefficients(r.filter_cutoff_hz, r.dt)
    opts = {
        "--delay-ticks": str(r.delay_ticks),
        "--stiffness": float(r.stiffness_n_per_m).hex(),
        "--static-force": float(r.static_force_n).hex(),
        "--travel-limit": float(r.travel_limit_m).hex(),
        "--force-limit": float(r.force_limit_n).hex(),
        "--hold-ticks": str(r.hold_ticks),
        "--ramp-speed": float(r.ramp_speed_mps).hex(),
        "--watchdog-ticks": str(r.watchdog_ticks),
        "--cutoff-hz": float(r.filter_cutoff_hz).hex(),
        "--a-l0": float(cfg.thermo.geometry.a_l0).hex(),
        "--filter": ",".join(float(x).hex() for x in [*b, *a]),
    }
    return [x for kv in opts.items() for x in kv]


def rig_rt_priority(graph_priority: int, clock_mode: str) -> int:
    """The rig server's SCHED_FIFO priority: one above the graph's in real time (the rig
    controller steps on its own clock and the graph follows it), the graph's in lockstep
    (the rig steps when commanded); 0 where the graph runs without SCHED_FIFO."""
    if graph_priority <= 0:
        return 0
    return min(graph_priority + 1, 98) if clock_mode == ClockMode.REALTIME else graph_priority
