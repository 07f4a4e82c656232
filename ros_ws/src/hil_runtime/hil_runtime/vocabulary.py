"""The toolkit's vocabulary, each word defined once (pure, no rclpy).

Clock mode, wiring, rig backend and rig server are string enums: a member equals its value
(``ClockMode.REALTIME == "realtime"``), so scenarios, ROS parameters, command-line options and
the JSON files keep their plain words, and the code names them by member. (The controller's
kind, ``ControllerKind``, is here too: the scenario checks the named scenarios' laws with it
without importing the controller.)

Stored values stay ``str`` (``ClockMode(...).value``): YAML's safe dumper, which writes the
run's scenario and the nodes' params files, represents only plain strings.
"""

from __future__ import annotations

from enum import StrEnum


class ClockMode(StrEnum):
    """How the loop is paced."""

    #: every node computes a sample once its inputs have come; the record equals the
    #: offline reference, at whatever speed the machine gives
    LOCKSTEP = "lockstep"
    #: every node computes on the wall clock's 1 ms grid; a late input is a stale one
    REALTIME = "realtime"


class Wiring(StrEnum):
    """How the loop's nodes are put into processes (the scenario's ``compose``)."""

    #: the five nodes and the recorder in one process (airspring_compose)
    COMPOSED = "composed"
    #: one process per node, as ``ros2 run`` starts each
    MULTI_PROCESS = "multi-process"

    @classmethod
    def of(cls, compose: bool) -> Wiring:
        """The wiring of a scenario's ``compose``."""
        return cls.COMPOSED if compose else cls.MULTI_PROCESS


class RigBackend(StrEnum):
    """Where the bridge's rig is (the bridge's ``rig_backend``)."""

    #: the rig model in the bridge's own process
    VIRTUAL = "virtual"
    #: a rig controller over the rig link (UDP)
    UDP = "udp"


class RigServer(StrEnum):
    """Which rig server the orchestrator starts for a ``udp`` rig without a ``rig_port``."""

    #: test_rig_bridge's emulator (``ros2 run test_rig_bridge rig_emulator``)
    PYTHON = "python"
    #: rig_link_c's example server (``rig_link_c/build/rig_server``)
    C = "c"


class ControllerKind(StrEnum):
    """The controller node's law (its parameter ``controller``)."""

    PASSIVE = "passive"
    SKYHOOK = "skyhook"
    PREVIEW = "preview"
    STATIC = "static"
    STATE_SPACE = "state_space"
    #: the actuator test: u_Act is a test signal (quarter_car_sim.excitation), no feedback
    EXCITATION = "excitation"
    #: a lab's own law (suspension_controller.plugin), named by the parameter ``plugin``
    PLUGIN = "plugin"


def values(enum: type[StrEnum]) -> tuple[str, ...]:
    """The words of ``enum``, in its order (for ``choices`` and error messages)."""
    return tuple(m.value for m in enum)
