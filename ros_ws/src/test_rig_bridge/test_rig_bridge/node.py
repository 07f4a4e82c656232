"""bridge: the test rig. Takes the compression set-point, returns the measured axial force.

Here the rig is virtual (:mod:`test_rig_bridge.rig`, run by :class:`~test_rig_bridge.loop.
BridgeLoop`); a bridge to a real machine keeps this node's topics and replaces that core by
the machine's I/O.
"""

from __future__ import annotations

from typing import Any

from std_msgs.msg import Bool

from hil_runtime.graph_node import GraphNode
from hil_runtime.lifecycle import run_node
from hil_runtime.loopcore import Event, Level
from hil_runtime.pacing import Realtime
from hil_runtime.params import LOOP
from hil_runtime.vocabulary import ClockMode, RigBackend
from quarter_car_sim.models import ParameterError

from .loop import BridgeLoop, RigDriver, UdpRig
from .params import BRIDGE, RigConfig, rig_config
from .remote import PhaseLock, RemoteRig, RigLinkError, release_in_window
from .rig_link import KeyFileError, load_key


class BridgeNode(GraphNode):
    def __init__(self) -> None:
        super().__init__("bridge", LOOP + BRIDGE)
        v = self.values
        cfg = rig_config(v, int(v["watchdog_ticks"]))
        self.remote: RemoteRig | None = None
        backend = self._udp(cfg) if v["rig_backend"] == RigBackend.UDP else None
        self.loop = BridgeLoop(cfg, backend)
        self.attach(self.loop)
        self.add_aux_subscription(Bool, "rig/estop", self._on_estop)
        #: the pacings the phase lock moves: this node's alone (one process per node), every
        #: loop node's in one process (the composed graph keeps its phases to each other)
        self.phase_group: list[Realtime] = []
        #: one process per node: the window the bridge's release is held in [ns], from the
        #: wired offset 100 us before to 400 us after (its inputs' publishers are at 400 and
        #: 700 us, the plant reads its output at 700 us of the next period: tests/test_wiring)
        wired = self.pacing.offset_ns if isinstance(self.pacing, Realtime) else 0
        self._window_ns = (max(wired - 100_000, 0), min(wired + 400_000, self.dt_ns - 1))
        self.phase_moves = 0

    def _udp(self, cfg: RigConfig) -> RigDriver:
        """The rig behind the link, its session open; a key that cannot be read or a rig that
        does not answer refuses the node's start in one line (not a traceback)."""
        v = self.values
        try:
            key = load_key(str(v["rig_key_file"]))
            self.remote = RemoteRig(
                key,
                (str(v["rig_address"]), int(v["rig_port"])),
                self.clock_mode == ClockMode.REALTIME,
                float(v["rig_reply_timeout_ms"]) * 1e-3,
                int(v["rig_retries"]),
                PhaseLock(
                    self.dt_ns,
                    tolerance_ns=round(float(v["rig_phase_tolerance_us"]) * 1e3),
                    target_ns=round(float(v["rig_phase_target_us"]) * 1e3),
                ),
            )
            self.remote.connect()
        except (KeyFileError, RigLinkError) as exc:
            raise ParameterError(f"the rig link did not open: {exc}") from None
        self.get_logger().info(f"rig link open to {v['rig_address']}:{v['rig_port']}")
        return UdpRig(self.remote, cfg, round(float(v["rig_link_timeout_ms"])))

    def _on_estop(self, msg: Bool) -> None:
        if msg.data:
            self.loop.estop = True

    def on_published(self, k: int, held: bool) -> None:
        """Real time over the link: a move of the send time the phase lock asks for is applied
        to this node's release (modulo the period) and reported (the bag's events hold the
        phase the run ran at; docs/rig_link.md, Timing)."""
        remote = self.remote
        if remote is not None and k == self.end_tick:
            # the run's last sample: the session ends now (BYE: the rig to its safe state), not
            # when the node is destroyed; a rig on its own clock would otherwise see its
            # commands stop and trip its watchdog (STALE_COMMAND) while the run is recorded
            remote.close()
            return
        if remote is None or not remote.realtime or not isinstance(self.pacing, Realtime):
            return
        shift = remote.phase.take_shift()
        if shift:
            pacing = self.pacing
            before = pacing.offset_ns
            desired = (before + shift) % self.dt_ns
            if not self.phase_group:  # one process per node: within the bridge's window
                desired = release_in_window(desired, *self._window_ns, self.dt_ns)
            if desired == before:
                return
            moved = desired - before
            for p in self.phase_group or [pacing]:
                p.offset_ns = (p.offset_ns + moved) % self.dt_ns
            self.phase_moves += 1
            self.emit(
                Event(
                    f"link_phase@{k}",
                    Level.OK,
                    f"rig link: the round trip was {(remote.phase.median_ns or 0) / 1e3:.0f} us "
                    f"(median); the bridge's release moves from {before / 1e3:.0f} to "
                    f"{pacing.offset_ns / 1e3:.0f} us in the period",
                    {
                        "median_rtt_us": round((remote.phase.median_ns or 0) / 1e3, 1),
                        "release_offset_us": round(pacing.offset_ns / 1e3, 1),
                    },
                )
            )

    def extra_timing(self) -> dict[str, Any]:
        out = self.loop.backend.values()
        remote = self.remote
        if remote is not None and remote.realtime and isinstance(self.pacing, Realtime):
            out["link_latency_ticks"] = self.loop.backend.delayed
            out["link_stamped"] = int(remote.stamped)
            out["link_release_offset_us"] = round(self.pacing.offset_ns / 1e3, 1)
            out["link_phase_shifts"] = self.phase_moves
            if remote.phase.median_ns is not None:
                out["link_rtt_window_median_us"] = round(remote.phase.median_ns / 1e3, 1)
        return out

    def destroy_node(self) -> None:
        if self.remote is not None:
            self.remote.close()  # BYE: the rig goes to its safe state
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    return run_node(BridgeNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
