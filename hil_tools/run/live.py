"""The live view of a run: its topics served to Foxglove over the Foxglove WebSocket protocol
(``scripts/run_scenario ... --live [PORT]``; the orchestrator starts this process on the run's
domain).

* Every loop topic, ``diagnostics`` and ``events``, as CDR with its ROS 2 schema (``ros2msg``,
  the definitions the bag embeds), so Foxglove decodes them as it decodes the bag.
* Loop topics are decimated to ``--rate`` Hz (default 100) **by message stamp**: a sample is
  passed on when its tick is a multiple of ``1000 / rate``, whatever its time of arrival, so the
  view shows the same samples in lockstep and real time, at any speed. Diagnostics and events
  are passed on in full.
* Log time of each message = its header stamp (sim time), as in the bag.
* A client may publish on ``rig/estop`` (std_msgs/msg/Bool; CDR or JSON): the rig's emergency
  stop, as a button in Foxglove. Any other client channel is refused: nothing it sends reaches
  the graph, and the refusal is logged and counted.
* Parameters (Foxglove's Parameters panel): the loop nodes' tunable parameters as
  ``/node.parameter``, got and set through the nodes' own parameter services (the node
  validates, applies at its next sample and records the change, as for ``ros2 param set``);
  no other parameter is offered or changed.
* It adds no reader to the graph: the recorder, which receives every message anyway, forwards
  a copy of what it records (loop topics only every ``1000 / rate`` samples) as UDP datagrams
  on localhost (``sim_clock``'s ``live_port``, ``LiveForward``), non-blocking; the loop's
  publishers pay nothing for the view. It never writes a loop topic.

The orchestrator starts it before the recorder and passes the recorder its UDP port.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import struct
import sys
import threading
import time
from pathlib import Path
from typing import Any

#: the topics a client may publish on, with their type
CLIENT_TOPICS = {"rig/estop": "std_msgs/msg/Bool"}
#: the non-loop topics served in full
AUX = (
    ("diagnostics", "diagnostic_msgs/msg/DiagnosticArray"),
    ("events", "diagnostic_msgs/msg/DiagnosticStatus"),
)


def header_stamp_ns(data: bytes) -> int:
    """The header stamp of a serialized message that starts with ``std_msgs/Header`` (after the
    4-byte CDR encapsulation: sec int32, nanosec uint32)."""
    sec, nsec = struct.unpack_from("<iI", data, 4)
    return int(sec) * 1_000_000_000 + int(nsec)


def decimation(rate_hz: float) -> int:
    """Every how many samples a loop topic is passed on at ``rate_hz`` (1 kHz loop)."""
    if not 0 < rate_hz <= 1000:
        raise ValueError(f"--rate must be in (0, 1000] Hz, got {rate_hz}")
    return max(1, round(1000.0 / rate_hz))


def _listener(estop: Any, node: Any = None) -> Any:
    """A ``foxglove.websocket.ServerListener`` for :class:`_Listener` (the SDK's base class
    provides the callbacks the view does not use)."""
    from foxglove.websocket import ServerListener

    class Listener(_Listener, ServerListener):
        pass

    return Listener(estop, node)


class _Listener:
    """Client publications: ``rig/estop`` only (the e-stop button), everything else refused.
    Parameters: the loop nodes' tunable ones, as ``/node.parameter`` (Foxglove's Parameters
    panel), got and set through the nodes' own parameter services, so the node validates and
    applies a change exactly as for ``ros2 param set``."""

    def __init__(self, estop: Any, node: Any = None) -> None:
        self.estop = estop
        self.node = node
        self._clients: dict[str, Any] = {}
        self._param_lock = threading.Lock()
        self.allowed: dict[tuple[int, int], str] = {}  # (client id, channel id) -> encoding
        self.refused = 0
        self.pressed = 0
        self.lock = threading.Lock()

    def on_client_advertise(self, client: Any, channel: Any) -> None:
        topic = channel.topic.lstrip("/")
        with self.lock:
            if CLIENT_TOPICS.get(topic) == channel.schema_name or (
                topic in CLIENT_TOPICS and channel.encoding == "json"
            ):
                self.allowed[(client.id, channel.id)] = channel.encoding
            else:
                self.refused += 1
                print(f"live: refused a client channel on {channel.topic!r}", file=sys.stderr)

    # ------------------------------------------------------------------ parameters
    def _client(self, target: str) -> Any:
        from rclpy.parameter_client import AsyncParameterClient

        if target not in self._clients:
            self._clients[target] = AsyncParameterClient(self.node, target)
        return self._clients[target]

    def _call(self, future: Any) -> Any:
        import rclpy

        rclpy.spin_until_future_complete(self.node, future, timeout_sec=3.0)
        return future.result() if future.done() else None

    def _get(self, wanted: dict[str, list[str]]) -> list[Any]:
        from foxglove.websocket import Parameter as FgParameter

        from hil_tools.run.ros_values import param_value

        out = []
        for target, names in wanted.items():
            res = self._call(self._client(target).get_parameters(names))
            if res is None:
                continue
            for name, v in zip(names, res.values, strict=True):
                if v.type:
                    out.append(FgParameter(f"{target}.{name}", value=param_value(v)))
        return out

    def on_get_parameters(
        self, client: Any, param_names: list[str], request_id: str | None = None
    ) -> list[Any]:
        with self._param_lock:
            return self._get(_tunable(param_names))

    def on_set_parameters(
        self, client: Any, parameters: list[Any], request_id: str | None = None
    ) -> list[Any]:
        from rclpy.parameter import Parameter

        with self._param_lock:
            wanted = _tunable([p.name for p in parameters])
            by_target: dict[str, list[Any]] = {}
            for p in parameters:
                target, _, name = p.name.partition(".")
                if name in wanted.get(target, []):
                    value = p.get_value()
                    by_target.setdefault(target, []).append(Parameter(name, value=value))
            for target, params in by_target.items():
                res = self._call(self._client(target).set_parameters(params))
                for r in res.results if res is not None else []:
                    if not r.successful:
                        print(f"live: parameter change refused: {r.reason}", file=sys.stderr)
            return self._get(wanted)

    def on_client_unadvertise(self, client: Any, client_channel_id: int) -> None:
        with self.lock:
            self.allowed.pop((client.id, client_channel_id), None)

    def on_message_data(self, client: Any, client_channel_id: int, data: bytes) -> None:
        from rclpy.serialization import deserialize_message
        from std_msgs.msg import Bool

        with self.lock:
            encoding = self.allowed.get((client.id, client_channel_id))
            if encoding is None:
                self.refused += 1
                return
        try:
            if encoding == "json":
                value = bool(json.loads(bytes(data))["data"])
            else:
                value = bool(deserialize_message(bytes(data), Bool).data)
        except (ValueError, KeyError, TypeError) as exc:
            print(f"live: undecodable e-stop message dropped: {exc}", file=sys.stderr)
            return
        self.estop.publish(Bool(data=value))
        self.pressed += 1
        print(f"live: e-stop {'pressed' if value else 'released'} from Foxglove", flush=True)


def _tunable(names: list[str]) -> dict[str, list[str]]:
    """``/node.parameter`` names of the loop nodes' tunable parameters, by node (all of them
    when ``names`` is empty); any other name is left out."""
    from airspring_graph import spec
    from hil_runtime import wiring

    tunable = {
        f"/{n}": [p.name for p in spec.table(n).params if p.tunable] for n in wiring.NODE_NAMES
    }
    if not names:
        return {t: ps for t, ps in tunable.items() if ps}
    out: dict[str, list[str]] = {}
    for full in names:
        target, _, name = full.partition(".")
        if name in tunable.get(target, []):
            out.setdefault(target, []).append(name)
    return out


def _channels(rate_hz: float) -> tuple[dict[str, Any], dict[str, str]]:
    import foxglove

    from hil_runtime.cdr import LOOP_TOPICS, jazzy_typestore

    ts = jazzy_typestore()
    types = dict(LOOP_TOPICS) | dict(AUX)
    chans = {}
    for topic, msgtype in types.items():
        text, _ = ts.generate_msgdef(msgtype, ros_version=2)
        chans[topic] = foxglove.Channel(
            f"/{topic}",
            message_encoding="cdr",
            schema=foxglove.Schema(name=msgtype, encoding="ros2msg", data=text.encode()),
            metadata={"decimated_to_hz": str(rate_hz)} if topic in dict(LOOP_TOPICS) else None,
        )
    return chans, types


def _stop_on_signals() -> dict[str, bool]:
    """``{"v": False}``, set to True by SIGINT or SIGTERM."""
    import signal

    stop = {"v": False}

    def on_signal(_signum: int, _frame: Any) -> None:
        stop["v"] = True

    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, on_signal)
    return stop


def _idle() -> None:
    """The view runs only when the CPUs have nothing else to do (SCHED_IDLE, before any thread
    is made, so the server's threads inherit it): never before a node of the loop, nor before
    the normally scheduled processes around it."""
    with contextlib.suppress(AttributeError, OSError):
        os.sched_setscheduler(0, os.SCHED_IDLE, os.sched_param(0))


def _forward(udp: Any, by_index: list[Any], stamped: list[bool], stop: dict[str, bool]) -> int:
    """The recorder's datagrams to their Foxglove channels until ``stop``; returns how many."""
    received = 0
    while not stop["v"]:
        try:
            data = udp.recv(1 << 16)
        except TimeoutError:
            continue
        except InterruptedError:
            continue
        if not data or data[0] >= len(by_index):
            continue
        i, msg = data[0], data[1:]
        received += 1
        chan = by_index[i]
        if chan.has_sinks():
            chan.log(msg, log_time=header_stamp_ns(msg) if stamped[i] else time.time_ns())
    return received


def serve(host: str, port: int, rate_hz: float, ready: Path | None = None) -> int:
    """Serve until SIGINT/SIGTERM: the recorder's datagrams (``LiveForward``) to Foxglove."""
    import socket

    import foxglove
    import rclpy
    from foxglove.websocket import Capability
    from rclpy.signals import SignalHandlerOptions
    from std_msgs.msg import Bool

    from hil_runtime.live_forward import LIVE_TOPICS
    from hil_runtime.qos import EVENT_QOS

    decimation(rate_hz)
    _idle()
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("live_view")
    listener = _listener(node.create_publisher(Bool, "rig/estop", EVENT_QOS), node)
    chans, _types = _channels(rate_hz)
    by_index = [chans[t] for t in LIVE_TOPICS]
    stamped = [i < len(LIVE_TOPICS) - len(AUX) for i in range(len(LIVE_TOPICS))]
    udp = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    udp.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
    udp.bind(("127.0.0.1", 0))
    udp.settimeout(0.2)
    server = foxglove.start_server(
        name="airspring-hil",
        host=host,
        port=port,
        capabilities=[Capability.ClientPublish, Capability.Parameters],
        supported_encodings=["cdr", "json"],
        server_listener=listener,
    )
    stop = _stop_on_signals()
    print(f"live: Foxglove WebSocket server on ws://{host}:{server.port}", flush=True)
    if ready is not None:
        ready.write_text(f"{server.port} {udp.getsockname()[1]}", encoding="utf-8")
    received = 0
    try:
        received = _forward(udp, by_index, stamped, stop)
    finally:
        server.stop()
        udp.close()
        node.destroy_node()
        rclpy.try_shutdown()
        print(
            f"live: stopped; {received} messages from the recorder, e-stop presses "
            f"{listener.pressed}, refused client messages {listener.refused}",
            flush=True,
        )
    return 0


def parser() -> argparse.ArgumentParser:
    """The command line of ``python -m hil_tools.run.live`` (the orchestrator starts it)."""
    ap = argparse.ArgumentParser(prog="live", description=(__doc__ or "").split("\n\n")[0])
    ap.add_argument("--host", default="127.0.0.1", help="address to serve on (localhost)")
    ap.add_argument("--port", type=int, default=8765, help="port (0: any free one)")
    ap.add_argument("--rate", type=float, default=100.0, help="loop topics' rate [Hz]")
    ap.add_argument("--ready", type=Path, help="write the port here once serving")
    return ap


def main(argv: list[str] | None = None) -> int:
    ap = parser()
    args = ap.parse_args(argv)
    try:
        decimation(args.rate)
    except ValueError as exc:
        ap.error(str(exc))
    return serve(args.host, args.port, args.rate, args.ready)


if __name__ == "__main__":
    raise SystemExit(main())
