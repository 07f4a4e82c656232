"""The recorder's watch for a second writer on the graph's topics (a stranger's node on the
run's domain): its samples refused, the run failed and the rig stopped, the writer named (docs,
"Safety"). A part of :class:`~hil_runtime.sim_clock.SimClockNode`."""

from __future__ import annotations

from typing import TYPE_CHECKING

from .cdr import LOOP_TOPICS
from .events import writer_names
from .rig_stop import BRIDGE_INPUT, BRIDGE_SAW_FOREIGN

if TYPE_CHECKING:
    from .sim_clock import SimClockNode


class ForeignWriters:
    """What the recorder saw of second writers: ``seen`` (topic -> what was seen, timing.json's
    ``foreign_writers``) and ``samples`` (topic -> samples refused)."""

    def __init__(self, node: SimClockNode) -> None:
        self.node = node
        self.seen: dict[str, str] = {}
        self.samples: dict[str, int] = {}

    def sample(self, topic: str, seq: int) -> None:
        """A sample from a second writer (its sequence number is not above the last one's):
        not recorded; the run fails and the rig is stopped."""
        self.samples[topic] = self.samples.get(topic, 0) + 1
        if topic not in self.seen:
            self.seen[topic] = (
                f"a sample with publication sequence number {seq} after "
                f"{self.node.last_seq[topic]}: a second writer"
            )
            self.cause(topic)

    def cause(self, topic: str) -> None:
        """Start the safe stop for a foreign writer on ``topic``; if the bridge saw a foreign
        writer first (fault 8, the topic unknown), the cause is made precise: same stop."""
        cause = f"foreign writer on {topic}: {self.seen[topic]}"
        if self.node.safe.cause.startswith(BRIDGE_SAW_FOREIGN):
            self.node.safe.cause = f"{cause} (the bridge saw it first)"
            self.seen.pop(BRIDGE_INPUT, None)
        elif self.node.safe.cause.startswith("rig stopped"):
            # the stranger is named first: the rig's stop (its watchdog on a loop the
            # stranger's samples upset) came before the recorder's check found the writer
            self.node.safe.cause = f"{cause}; before it was seen: {self.node.safe.cause}"
        else:
            self.node.safe.request(cause, self.node.clock)

    def node_saw(self, data: bytes) -> None:
        """A node refused an input for a second writer (its event ``foreign_writer:TOPIC``):
        the run fails naming it, even when the stranger upset the loop, the rig stopped and the
        run ended before this participant's discovery showed the writer in its own count (one
        process per node: a stranger's /clock, issue 34)."""
        from diagnostic_msgs.msg import DiagnosticStatus
        from rclpy.serialization import deserialize_message

        st = deserialize_message(data, DiagnosticStatus)
        topic = str(st.hardware_id).split(":", 1)[1]
        if topic and topic not in self.seen and topic != BRIDGE_INPUT:
            self.seen[topic] = f"seen by {st.name}: {st.message}"
            self.node.get_logger().error(f"foreign writer on {topic}: {self.seen[topic]}")
            self.cause(topic)

    def check(self) -> None:
        """A loop topic with a second writer: refused, the run fails, the rig is stopped.
        Recording locally (composed), the count is the ROS graph's (every publisher of the
        topic the discovery knows: the process's own one, and a stranger's)."""
        # /clock is this node's own: a second writer is a stranger's (the nodes refuse it;
        # composed, it reaches none of them), and the run cannot be trusted either way
        n = self.node.count_publishers("/clock")
        if n > 1 and "/clock" not in self.seen:
            self.second("/clock", n)
        if self.node.local_loop:
            for topic, _ in LOOP_TOPICS:
                n = self.node.count_publishers(topic)
                if n > 1 and topic not in self.seen:
                    self.second(topic, n)
            return
        for topic, w in self.node.loop_subs.items():
            n = w.subscription.get_publisher_count()
            if n > 1 and topic not in self.seen:
                self.second(topic, n)

    def far_ahead(self, topic: str, seq: int) -> None:
        """No node of the run can be that far ahead of the run's clock: a stranger whose sample
        came before its writer showed in the publisher count. Not recorded; the run fails."""
        if topic not in self.seen:
            n = self.node.loop_subs[topic].subscription.get_publisher_count()
            self.second(topic, max(2, n))
        self.sample(topic, seq)

    def second(self, topic: str, n: int) -> None:
        self.seen[topic] = f"{n} publishers ({writer_names(self.node, topic)})"
        self.node.get_logger().error(f"foreign writer on {topic}: {self.seen[topic]}")
        self.cause(topic)
