"""The QoS of the graph's topics, each chosen on purpose (docs, "Topics")."""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

#: The loop topics: reliable (a lost sample would break the lockstep and the bag), keep-last
#: 1000 (1 s): far above the lookahead, so that a reader a few ticks behind loses nothing,
#: and transient local: a reader whose DDS match completes a moment after the writer's first
#: samples (discovery is asynchronous; seen at start-up) still receives them.
LOOP_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1000,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
#: /clock: the same, so that no tick is skipped by a node that is triggered by it.
CLOCK_QOS = LOOP_QOS
#: Events (watchdog, faults) and emergency stop: reliable and transient local, so that a
#: recorder or monitor that joins late still sees them.
EVENT_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=50,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
#: Diagnostics at 1 Hz: keep-last 10, reliable.
DIAG_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=10,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
