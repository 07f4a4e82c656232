"""The wiring of the HiL graph, written down once (pure, no rclpy).

Which nodes there are (package, executable, real-time release offset), and for every loop
topic its message type, its one publisher and its readers (some only in one graph mode). Every
loop hop has the same semantics: a node computes its sample k from its inputs' samples k-1, so
each hop adds exactly one sample (docs, "Timing").

The nodes subscribe and publish by these names, the recorder (sim_clock) derives the
subscribers it waits for from them, the offline reference follows them, and the reference's
topic table is generated from them (``airspring_graph.spec.topic_table``).
"""

from __future__ import annotations

from dataclasses import dataclass

from .vocabulary import ClockMode, values

#: The graph modes: ``sim`` (the strut force is computed in the plant from the actuator's
#: dF_Act) and ``hil`` (the rig's measured force closes the loop).
MODES: tuple[str, ...] = ("sim", "hil")
CLOCK_MODES: tuple[str, ...] = values(ClockMode)


@dataclass(frozen=True)
class NodeSpec:
    """One process of the graph.

    Attributes
    ----------
    name : str
        ROS node name (also the key of a scenario's ``nodes`` section).
    package, executable : str
        What ``ros2 run`` starts.
    release_offset_us : float
        Real time: where in the 1 ms period the node computes (it staggers the nodes so that
        they do not queue for the CPUs at one instant; the recorder is at 0).
    loop : bool
        A loop node (computes one sample per tick); the recorder is not.
    """

    name: str
    package: str
    executable: str
    release_offset_us: float = 0.0
    loop: bool = True


@dataclass(frozen=True)
class Reader:
    """A node that reads a loop topic, in the given graph modes."""

    node: str
    modes: tuple[str, ...] = MODES
    #: real time: taken on arrival (to time it) instead of when the reader's sample is due
    eager: bool = False


@dataclass(frozen=True)
class Link:
    """A loop topic: its type, its publisher and its readers."""

    topic: str
    msg_type: str
    publisher: str
    readers: tuple[Reader, ...]
    content: str

    @property
    def type_name(self) -> str:
        """The message class name (``RoadPreview``)."""
        return self.msg_type.rsplit("/", 1)[-1]

    def readers_in(self, mode: str) -> tuple[str, ...]:
        """The nodes that read this topic in graph mode ``mode``."""
        return tuple(r.node for r in self.readers if mode in r.modes)


RECORDER = NodeSpec("sim_clock", "hil_runtime", "sim_clock", 0.0, loop=False)
#: The loop nodes, in the order they compute within a real-time period. In this order the
#: smallest slack of a hop (the time between a sample's release and the release of the sample
#: that uses it) is plant -> controller: 1000 + 250 - 700 = 550 us (tests/test_wiring.py).
NODES: tuple[NodeSpec, ...] = (
    NodeSpec("road_preview", "quarter_car_sim", "road_preview", 100.0),
    NodeSpec("controller", "suspension_controller", "controller", 250.0),
    NodeSpec("actuator_valve", "quarter_car_sim", "actuator_valve", 400.0),
    NodeSpec("bridge", "test_rig_bridge", "bridge", 550.0),
    NodeSpec("plant", "quarter_car_sim", "plant", 700.0),
)
NODE_NAMES: tuple[str, ...] = tuple(n.name for n in NODES)

LOOP: tuple[Link, ...] = (
    Link(
        "road/preview",
        "airspring_msgs/msg/RoadPreview",
        "road_preview",
        (Reader("plant"), Reader("controller")),
        "z_R, dz_R, ddz_R now, z_R, dz_R of the next sample (the plant's step), optionally "
        "`preview_ticks` samples ahead",
    ),
    Link(
        "quarter_car/state",
        "airspring_msgs/msg/QuarterCarState",
        "plant",
        (Reader("controller"),),
        "z_B, dz_B, ddz_B, z_W, dz_W, z = z_W - z_B, dz, F_W, strut force",
    ),
    Link(
        "actuator/command",
        "airspring_msgs/msg/ActuatorCommand",
        "controller",
        (Reader("actuator_valve"),),
        "u_Act, before/after saturation, status (OK / WATCHDOG / INVALID_INPUT)",
    ),
    Link(
        "actuator/state",
        "airspring_msgs/msg/ActuatorState",
        "actuator_valve",
        (Reader("plant", ("sim",)), Reader("bridge")),
        "dF_Act, y_Act, r_p1, r_p2, A_L, saturation, status",
    ),
    Link(
        "rig/command",
        "airspring_msgs/msg/RigCommand",
        "plant",
        (Reader("bridge"),),
        "compression set-point",
    ),
    Link(
        "rig/feedback",
        "airspring_msgs/msg/RigFeedback",
        "bridge",
        (Reader("plant", ("hil",), eager=True),),
        "measured compression, measured axial force F, F_0, status, fault code",
    ),
)
LINKS: dict[str, Link] = {link.topic: link for link in LOOP}


class WiringError(ValueError):
    """A node or topic that the wiring does not know."""


def link(topic: str) -> Link:
    """The loop topic ``topic``."""
    try:
        return LINKS[topic]
    except KeyError:
        raise WiringError(f"unknown loop topic {topic!r}; loop topics: {sorted(LINKS)}") from None


def node(name: str) -> NodeSpec:
    """The node called ``name`` (a loop node or the recorder)."""
    for spec in (*NODES, RECORDER):
        if spec.name == name:
            return spec
    raise WiringError(f"unknown node {name!r}; nodes: {[*NODE_NAMES, RECORDER.name]}")


def inputs_of(name: str, mode: str) -> tuple[Link, ...]:
    """The loop topics node ``name`` reads in graph mode ``mode``, in wiring order."""
    return tuple(lk for lk in LOOP if name in lk.readers_in(mode))


def outputs_of(name: str) -> tuple[Link, ...]:
    """The loop topics node ``name`` publishes."""
    return tuple(lk for lk in LOOP if lk.publisher == name)


def expected_subscribers(mode: str) -> dict[str, int]:
    """Subscribers each loop topic and /clock must have matched before a run starts.

    Every reader of the topic in ``mode`` plus the recorder; /clock is read by every loop node.
    """
    if mode not in MODES:
        raise WiringError(f"unknown graph mode {mode!r}; modes: {MODES}")
    out = {lk.topic: len(lk.readers_in(mode)) + 1 for lk in LOOP}
    out["/clock"] = len(NODES)
    return out


def hops(mode: str) -> tuple[tuple[str, str, str], ...]:
    """``(publisher, topic, reader)`` of every loop hop in ``mode``."""
    return tuple((lk.publisher, lk.topic, r) for lk in LOOP for r in lk.readers_in(mode))
