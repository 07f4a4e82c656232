"""A lab's own controller node: the paper's skyhook, u = k dz_B, in plain rclpy.

It uses nothing of the toolkit but its messages: what any node in any language must do to
take the controller's place (``nodes.controller.executable: lab_skyhook/skyhook_node``):

* subscribe ``quarter_car/state`` and ``road/preview`` and publish ``actuator/command``
  (airspring_msgs), with the loop's QoS: reliable, transient local, keep last 1000;
* compute sample k from the inputs' samples k-1 (sample 0 from the initial zeros, once the
  run's ``/clock`` has started), stamp it ``tick * 1 ms`` and give its ``tick``;
* apply the output limit ``u_max`` and set ``saturated``.

In lockstep the inputs pace it, so its record equals the built-in skyhook's (a test). It
reads ``k_dz_b`` and ``u_max`` from its parameters (the params file the orchestrator gives
every node); the toolkit's other parameters in that file are ignored.
"""

from __future__ import annotations

import rclpy
from airspring_msgs.msg import ActuatorCommand, QuarterCarState, RoadPreview
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

LOOP_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1000,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
#: a publisher that breaks the contract (``breaking``, a test): best effort
BEST_EFFORT = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT
)
DT_NS = 1_000_000


class Skyhook(Node):
    def __init__(self, publish: bool = True, keep_contract: bool = True) -> None:
        super().__init__(
            "controller",
            allow_undeclared_parameters=True,
            automatically_declare_parameters_from_overrides=True,
        )
        self.k = float(self._param("k_dz_b", -1750.0))
        self.u_max = float(self._param("u_max", 1180.0))
        self.publish = publish
        qos = LOOP_QOS if keep_contract else BEST_EFFORT
        self.pub = self.create_publisher(ActuatorCommand, "actuator/command", qos)
        self.state: dict[int, float] = {}
        self.road: set[int] = set()
        self.next = 0
        self.started = False
        if keep_contract:
            self.create_subscription(QuarterCarState, "quarter_car/state", self._on_state, LOOP_QOS)
        self.create_subscription(RoadPreview, "road/preview", self._on_road, LOOP_QOS)
        self.create_subscription(Clock, "/clock", self._on_clock, LOOP_QOS)

    def _param(self, name: str, default: float) -> float:
        p = self.get_parameter_or(name, None)
        return default if p is None or p.value is None else float(p.value)

    def _on_clock(self, _msg: Clock) -> None:
        self.started = True
        self._compute()

    def _on_state(self, msg: QuarterCarState) -> None:
        self.state[int(msg.tick)] = float(msg.dz_b)
        self._compute()

    def _on_road(self, msg: RoadPreview) -> None:
        self.road.add(int(msg.tick))
        self._compute()

    def _compute(self) -> None:
        """Every sample whose inputs (of the sample before) have arrived, in order."""
        while self.started and self.publish:
            k = self.next
            if k > 0 and not (k - 1 in self.state and k - 1 in self.road):
                return
            dz_b = self.state.pop(k - 1, 0.0)
            self.road.discard(k - 1)
            u = self.k * dz_b
            msg = ActuatorCommand(tick=k, u_unsat=u, saturated=abs(u) > self.u_max)
            msg.u_act = max(-self.u_max, min(self.u_max, u))
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(k * DT_NS, 1_000_000_000)
            self.pub.publish(msg)
            self.next = k + 1


def _spin(publish: bool, keep_contract: bool = True) -> int:
    rclpy.init()
    node = Skyhook(publish, keep_contract)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def main() -> int:
    return _spin(True)


def silent() -> int:
    """The same node that never publishes: a node that breaks the contract (a test)."""
    return _spin(False)


def breaking() -> int:
    """The node with its output best effort and no subscription to ``quarter_car/state``: a
    node that breaks the QoS and the topic contract (a test)."""
    return _spin(True, keep_contract=False)


if __name__ == "__main__":
    raise SystemExit(main())
