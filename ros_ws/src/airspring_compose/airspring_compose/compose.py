"""compose: the whole graph in one process: the five loop nodes and the recorder, one loop.

``ros2 run airspring_compose compose --ros-args --params-file road_preview.yaml ...`` (one
file per node, each keyed by its node's name; the orchestrator writes them: ``run_scenario
--compose`` or the scenario field ``compose: true``).

It is what a ROS 2 component container is for: several nodes in one process. Each node is
the same rclpy node as in its own process (:class:`~hil_runtime.graph_node.GraphNode`,
:class:`~hil_runtime.sim_clock.SimClockNode`), with its name, parameters,
parameter services and topics, over the same rmw: Fast DDS delivers between the nodes of one
participant within the process (no shared-memory transport, no other thread woken). What
changes is who runs them: instead of six processes each waiting in its own wait set, one
thread runs them in rounds (:class:`ComposedLoop`):

0. in the process, what needs no middleware does not go through it, as with rclcpp's
   intra-process communication: each loop sample's bytes go from its publisher to its
   readers in the process (the consumers' inputs, ``GraphNode.local_inputs``, and the
   recorder, ``SimClockNode.record_locally``), and through the middleware only while a
   reader outside the process is matched (an operator's ``ros2 topic echo``); the nodes get
   /clock from this loop (``GraphNode.in_process``), and /clock is still published for the
   operator's tools. The samples, their bytes and their order are those of the
   multi-process graph;
1. take every message that has arrived for the nodes (and, in lockstep, the recorder):
   directly, without a wait set (a rcl wait costs about 2 us per entity it holds); the
   loop waits only when a round found nothing to do;
2. lockstep: each loop node, in the wiring's order, computes every sample its inputs allow;
   real time: every sample due by now, in the order of the due times (each node's
   ``epoch + k dt + release offset``), so that after a stall the graph catches up in the
   schedule's own order and each node still finds its inputs' previous samples (the run's
   fidelity holds: tests/test_compose.py);
3. the recorder records, advances /clock and runs its checks, as in its own process.

A sample's values do not depend on the schedule (each node computes sample k from its inputs'
samples k-1), so a lockstep run gives the multi-process graph's bag to the last bit
(tests/test_compose.py). The nodes' release offsets stay as wired: in real time the loop
wakes at each node's due time.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from time import perf_counter
from typing import Any

import rclpy

from hil_runtime.graph_node import GraphNode
from hil_runtime.lifecycle import apply_realtime, lock_memory, quiet_gc, run_node
from hil_runtime.pacing import Realtime
from hil_runtime.sim_clock import SimClockNode
from hil_runtime.vocabulary import ClockMode
from hil_runtime.waitloop import WaitLoop, serve_services, take_all
from hil_runtime.wiring import NODE_NAMES
from quarter_car_sim.nodes.actuator_valve import ActuatorValveNode
from quarter_car_sim.nodes.plant import PlantNode
from quarter_car_sim.nodes.road_preview import RoadPreviewNode
from suspension_controller.node import ControllerNode
from test_rig_bridge.node import BridgeNode

#: The loop nodes' classes by node name.
FACTORIES: dict[str, Callable[[], GraphNode]] = {
    "road_preview": RoadPreviewNode,
    "controller": ControllerNode,
    "actuator_valve": ActuatorValveNode,
    "bridge": BridgeNode,
    "plant": PlantNode,
}
if set(FACTORIES) != set(NODE_NAMES):  # pragma: no cover - a wiring/factory mismatch
    raise RuntimeError(f"compose: node classes {sorted(FACTORIES)} != nodes {NODE_NAMES}")


#: real time: the housekeeping (the nodes' diagnostics) and the recorder's step run only where
#: the next node is not due for this long [ns]: in the gap after the plant, not just before the
#: bridge's send (A/B: the bridge's releases 200 us or more late 208 -> 89 per 25 s run, mean of
#: 4; bench/HISTORY.md)
HOUSE_SLACK_NS = 250_000


def has_room(next_due_ns: int | None, now_ns: int, slack_ns: int = HOUSE_SLACK_NS) -> bool:
    """Real time: whether the loop may do its housekeeping or the recorder's step now: not
    when the next node is due within ``slack_ns`` (CLOCK_MONOTONIC ns); a node already due (a
    graph behind its schedule) or none due leaves room, so that they still get their turn."""
    return next_due_ns is None or not 0 < next_due_ns - now_ns < slack_ns


class ComposedLoop:
    """The loop nodes (in the wiring's order) and the recorder, run by one thread."""

    def __init__(self) -> None:
        self.loop_nodes: list[GraphNode] = []
        try:
            for name in NODE_NAMES:
                self.loop_nodes.append(FACTORIES[name]())
            self.recorder = SimClockNode()
            # the recorder is fed by the publishers, the nodes' /clock by this loop: no sample
            # goes through the middleware to a reader in this process that needs no copy
            sinks = {t: [tap] for t, tap in self.recorder.record_locally().items()}
            readers: dict[str, list[Any]] = {t: [] for t in sinks}
            for node in self.loop_nodes:
                for topic, handle in node.local_inputs().items():
                    readers[topic].append(handle)
            for node in self.loop_nodes:
                node.in_process(sinks, readers)
            for node in self.loop_nodes:
                if isinstance(node, BridgeNode):
                    # real time over the rig link: the phase lock moves the whole graph's
                    # period, so the nodes keep their phases to each other (issue 34)
                    node.phase_group = [
                        n.pacing for n in self.loop_nodes if isinstance(n.pacing, Realtime)
                    ]
        except BaseException:
            self.destroy_node()  # the ones already made
            raise
        #: the newest /clock tick handed to the nodes
        self._clock_fed = -1
        #: rounds of the loop, and waits (for the benchmark's profile: timing.json)
        self.rounds = 0
        self.waits = 0
        #: wall time [s] in: takes without waiting, waits (sleep and takes), the nodes'
        #: samples, the recorder's steps
        self.spent_s = [0.0, 0.0, 0.0, 0.0]
        #: the longest housekeeping (the nodes' diagnostics), nodes' part and recorder's part
        #: of one round [s]: what can hold the loop up for a whole period
        self.housekeeping_max_s = 0.0
        self.step_max_s = [0.0, 0.0]
        #: when the nodes' housekeeping and (real time) the recorder's next step are due
        #: (CLOCK_MONOTONIC and perf_counter s): a round does only what is due
        self._next_house = 0.0
        self._rec_due = 0.0
        self._next_take = 0.0

    @property
    def nodes(self) -> list[Any]:
        """Every node of the process (run_node checks each one's parameters)."""
        rec = getattr(self, "recorder", None)
        return [*self.loop_nodes, *([rec] if rec is not None else [])]

    def get_name(self) -> str:
        return "compose"

    def _watched(self) -> list[Any]:
        """What the loop takes on arrival: each node's own choice, the recorder's in lockstep
        (in real time it takes its inputs once per sample, itself)."""
        out = [w for node in self.loop_nodes for w in node.watched()]
        if self.recorder.clock_mode != ClockMode.REALTIME:
            out += self.recorder.watched()
        return out

    def run(self) -> int:
        rec = self.recorder
        try:
            if not rec.ready():
                return 2
            return self._loop()
        finally:
            if rclpy.ok(context=rec.context):
                # the nodes' last diagnostics, into the bag and timing.json
                for node in self.loop_nodes:
                    node.publish_diagnostics()
                for w in rec.watched():
                    take_all(w)
            rec.composed = self.profile()
            rec.finish()

    def profile(self) -> dict[str, Any]:
        """The loop's rounds and waits, and where its wall time went, per sample [us]."""
        n = max(self.recorder.n_ticks, 1)
        names = ("take_us", "wait_us", "nodes_us", "recorder_us")
        return {
            "rounds": self.rounds,
            "waits": self.waits,
            "max_us": {
                "housekeeping": round(self.housekeeping_max_s * 1e6),
                "nodes": round(self.step_max_s[0] * 1e6),
                "recorder": round(self.step_max_s[1] * 1e6),
            },
            "per_sample": {
                k: round(t / n * 1e6, 1) for k, t in zip(names, self.spent_s, strict=True)
            },
        }

    def _loop(self) -> int:
        rec, nodes = self.recorder, self.loop_nodes
        realtime = rec.clock_mode == ClockMode.REALTIME
        takes = self._watched()
        # what may wake the loop when it has nothing to do: a rcl wait costs about 2 us per
        # entity it holds (bench/RESULTS.md), so a busy round takes directly (about 0.8 us per
        # empty subscription) and waits only when idle; in real time nothing but a signal
        # needs to wake it (every node's inputs are taken when its sample is due)
        loop = WaitLoop(rec, [] if realtime else takes)
        quiet_gc()
        apply_realtime(rec.rt_priority, rec.get_logger())
        if any(node.values["lock_memory"] for node in nodes):
            lock_memory(rec.get_logger())
        for i, node in enumerate(nodes):
            node.begin(phase=i / len(nodes))  # one node's report at a time, not all five
        rec.begin()
        self._feed_clock()
        try:
            with serve_services(nodes, loop.guard):
                self._next_house, self._rec_due = 0.0, 0.0
                if realtime:
                    return self._realtime_loop(loop, takes)
                while loop.ok():
                    rc, idle_s = self._round(loop, takes, realtime)
                    if rc is not None:
                        return rc
                    if idle_s <= 0.0:
                        continue
                    t3 = perf_counter()
                    loop.wait(min(round(idle_s * 1e9), *(n.timeout_ns() for n in nodes)))
                    self.waits += 1
                    self.spent_s[1] += perf_counter() - t3
                return rec.interrupted()
        finally:
            loop.destroy()

    def _round(self, loop: WaitLoop, takes: list[Any], realtime: bool) -> tuple[int | None, float]:
        """One round: the takes, the nodes' samples, the housekeeping when due (the nodes'
        diagnostics, staggered), the recorder's step (lockstep: every round, /clock follows
        the samples; real time: when it asked to be woken, its /clock and drain times).
        Returns the exit code once the run is over, and how long the loop may wait (0: go
        on at once, there was something to do)."""
        rec, nodes, spent = self.recorder, self.loop_nodes, self.spent_s
        t0 = perf_counter()
        taken = 0
        if not realtime or t0 >= self._next_take:
            # real time: the auxiliary topics (the e-stop) once per period, not every round
            for w in takes:
                taken += take_all(w)
            self._next_take = t0 + 0.001
        t1 = perf_counter()
        self.rounds += 1
        if realtime:
            busy, next_due_ns = self._realtime_samples()
        else:
            busy, next_due_ns = self._lockstep_round(), None
        if taken or busy:
            # the graph is alive (its nodes are this process: a real-time graph behind its
            # clock computes long after the last /clock came)
            loop.last_ready = time.monotonic()
        room = not realtime or has_room(next_due_ns, time.monotonic_ns())
        if room and time.monotonic() >= self._next_house:
            th = perf_counter()
            for node in nodes:
                orphan = node.housekeeping(loop.last_ready)
                if orphan is not None:
                    return orphan, 0.0
            self._next_house = min(node.next_housekeeping_s for node in nodes)
            self.housekeeping_max_s = max(self.housekeeping_max_s, perf_counter() - th)
        t2 = perf_counter()
        rc = None
        if not realtime or (t2 >= self._rec_due and room):
            rc, rec_timeout_s = rec.step()
            self._rec_due = perf_counter() + rec_timeout_s
            if rec.clock != self._clock_fed:
                self._feed_clock()
        else:  # not due, or due with no room: then after the next node (its due time, below)
            rec_timeout_s = self._rec_due - t2 if room else 1.0
        t3 = perf_counter()
        self.step_max_s[0] = max(self.step_max_s[0], t2 - t1)
        self.step_max_s[1] = max(self.step_max_s[1], t3 - t2)
        spent[0] += t1 - t0
        spent[2] += t2 - t1
        spent[3] += t3 - t2
        if rc is not None:
            return rc, 0.0
        if not realtime:
            return None, 0.0 if busy or taken else rec_timeout_s
        return None, self._idle_s(rec_timeout_s, next_due_ns, room)

    def _idle_s(self, rec_timeout_s: float, next_due_ns: int | None, room: bool = True) -> float:
        """Real time: how long to sleep to what is due next (a node, the recorder, the
        housekeeping: with no ``room``, not before the next node) [s]; 0 or less: something
        is due now."""
        idle_s = min(rec_timeout_s, self._next_house - time.monotonic() if room else 1.0)
        if next_due_ns is not None:
            idle_s = min(idle_s, (next_due_ns - time.monotonic_ns()) * 1e-9)
        return idle_s

    def _realtime_loop(self, loop: WaitLoop, takes: list[Any]) -> int:
        """Real time: :meth:`_round` with the wait computed from what the round saw (the next
        node's due time, the recorder's, the housekeeping's), not by a second, idle round and a
        timeout asked of every node; the shutdown checked once a period (a round trip into
        rcl's context, under its lock). Half the rounds of :meth:`_round`'s loop, each round
        one wake-up (issue 34: bench/RESULTS.md)."""
        ahead_ns = max(
            round(float(n.values.get("wake_ahead_us", 0.0)) * 1e3) for n in self.loop_nodes
        )
        next_ok = 0.0
        ok = True
        while ok:
            rc, idle_s = self._round(loop, takes, True)
            if rc is not None:
                return rc
            now = time.monotonic()
            if now >= next_ok:
                ok = loop.ok()
                next_ok = now + 0.001
            if idle_s <= 0.0 or not ok:
                continue
            t3 = perf_counter()
            loop.wait(max(round(idle_s * 1e9) - ahead_ns, 0))
            self.waits += 1
            self.spent_s[1] += perf_counter() - t3
        return self.recorder.interrupted()

    def _feed_clock(self) -> None:
        """The recorder's /clock to every node, as its subscription would have delivered it."""
        tick, now = self.recorder.clock, time.monotonic_ns()
        for node in self.loop_nodes:
            node.on_clock_tick(tick, now)
        self._clock_fed = tick

    def _lockstep_round(self) -> int:
        """Each node, in the wiring's order, computes every sample its inputs allow."""
        return sum(node.compute_ready() for node in self.loop_nodes)

    def _realtime_samples(self) -> tuple[int, int | None]:
        """Every sample due by now, in the order of their due times, as if the process had
        never been late: the node whose next sample is due first computes it (its inputs
        were handed over as they were published), until none is due (or one per node: then
        the recorder's turn, so that a graph far behind, after a stall or on a slow machine,
        does not fill the recorder's history while it catches up). After a stall the graph
        thus catches up in the schedule's own order, and each node finds its inputs' previous
        samples. Returns the samples computed and the next due time (CLOCK_MONOTONIC ns, None:
        no node has one)."""
        nodes = self.loop_nodes  # their inputs are handed over in the process: nothing to take
        dues = [node.next_due_ns() for node in nodes]
        n = 0
        now = time.monotonic_ns()
        while n < len(nodes):
            best, t_best = -1, 0
            for i, t in enumerate(dues):
                if t is not None and (best < 0 or t < t_best):
                    best, t_best = i, t
            if best < 0:
                return n, None
            if t_best > now:  # not due at the last look: look at the clock again
                now = time.monotonic_ns()
                if t_best > now:
                    return n, t_best
            node = nodes[best]
            if not node.compute_ready(1):
                return n, None
            dues[best] = node.next_due_ns()
            n += 1
        return n, min((t for t in dues if t is not None), default=None)

    def destroy_node(self) -> None:
        for node in reversed(self.nodes):
            node.destroy_node()


def main(args: list[str] | None = None) -> int:
    return run_node(ComposedLoop, args, interrupted_rc=130)


if __name__ == "__main__":
    raise SystemExit(main())
