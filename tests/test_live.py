"""The live view (run_scenario --live): a WebSocket client, as Foxglove would be, connects,
subscribes, decodes loop topics whose values equal the bag's, and presses the e-stop; a client
channel on any other topic is refused. And the layout names only fields that exist."""

from __future__ import annotations

import contextlib
import json
import struct
from pathlib import Path

import numpy as np
import pytest

from hil_runtime import wiring
from hil_tools.bags.bagio import loop_codecs, read_topics
from hil_tools.run.live import decimation, header_stamp_ns

ROOT = Path(__file__).resolve().parents[1]


def test_decimation_is_by_stamp_and_checked() -> None:
    assert decimation(100.0) == 10 and decimation(1000.0) == 1 and decimation(30.0) == 33
    with pytest.raises(ValueError):
        decimation(0.0)
    data = b"\x00\x01\x00\x00" + struct.pack("<iI", 12, 345_000_000) + b"\x00" * 8
    assert header_stamp_ns(data) == 12_345_000_000


def test_layout_plots_fields_the_messages_have() -> None:
    codecs = loop_codecs()
    layout = json.loads((ROOT / "config" / "foxglove_fig10.json").read_text())
    paths = [p["value"] for cfg in layout["configById"].values() for p in cfg.get("paths", [])]
    assert paths
    for path in paths:
        topic, field = path.lstrip("/").split(".", 1)
        assert field in codecs[topic].scalars, path
    assert layout["configById"]["Publish!estop"]["topicName"] == "/rig/estop"


@pytest.mark.graph
def test_a_websocket_client_sees_the_bags_values_and_presses_the_estop(tmp_path: Path) -> None:
    from graphutil import run_in_thread, wait_progress
    from wsclient import WsClient

    from hil_tools.run.orchestrator import Run
    from hil_tools.run.scenario import apply_overrides, named

    # composed: the view is fed by the recorder and sets parameters through the nodes' services
    # in either wiring; composed, the graph starts in half the time
    sc = apply_overrides(
        named("stochastic-passive-hil"), ["duration_s=120", "transient_s=0", "compose=true"]
    )
    run = Run(sc, tmp_path / "r", progress=False, live=(0, 100.0))
    th, box = run_in_thread(run)
    wait_progress(run)
    assert run.live_port
    client = WsClient("127.0.0.1", run.live_port)
    try:
        expected = {f"/{lk.topic}" for lk in wiring.LOOP} | {"/diagnostics", "/events"}

        def advertised() -> bool:
            return expected <= {ch["topic"] for ch in client.channels.values()}

        client.pump(10.0, until=lambda: bool(client.server_info) and advertised())
        assert client.server_info, "no serverInfo from the live view in 10 s"
        assert advertised(), (
            "the live view advertised only "
            f"{sorted(ch['topic'] for ch in client.channels.values())} in 10 s"
        )
        assert client.server_info["name"] == "airspring-hil"
        by_topic = {ch["topic"]: ch for ch in client.channels.values()}
        for lk in wiring.LOOP:
            ch = by_topic[f"/{lk.topic}"]
            assert (ch["encoding"], ch["schemaEncoding"], ch["schemaName"]) == (
                "cdr",
                "ros2msg",
                lk.msg_type,
            )
        assert {"/diagnostics", "/events"} <= set(by_topic)
        watched = ("quarter_car/state", "actuator/state", "rig/feedback")
        client.send_json(
            {
                "op": "subscribe",
                "subscriptions": [
                    {"id": i + 1, "channelId": by_topic[f"/{t}"]["id"]}
                    for i, t in enumerate(watched)
                ],
            }
        )
        got = client.pump(5.0, want=300)
        # a stranger's channel is refused, then the e-stop pressed (JSON, as Foxglove's
        # Publish panel sends it)
        client.send_json(
            {
                "op": "advertise",
                "channels": [
                    {
                        "id": 7,
                        "topic": "/rig/estop",
                        "encoding": "json",
                        "schemaName": "std_msgs/msg/Bool",
                    },
                    {
                        "id": 8,
                        "topic": "/rig/command",
                        "encoding": "json",
                        "schemaName": "airspring_msgs/msg/RigCommand",
                    },
                ],
            }
        )
        client.pump(0.5)
        # the Parameters panel: the tunable gains, got and set through the node
        client.send_json({"op": "getParameters", "parameterNames": [], "id": "g1"})
        client.send_json(
            {
                "op": "setParameters",
                "parameters": [
                    {"name": "/controller.k_dz_b", "value": -1200.0},
                    {"name": "/bridge.travel_limit_m", "value": 0.001},  # not tunable
                ],
                "id": "s1",
            }
        )

        def answered() -> bool:
            ids = {r.get("id") for r in client.replies if r.get("op") == "parameterValues"}
            return {"g1", "s1"} <= ids

        client.pump(10.0, until=answered)  # bounded: _check_parameters names what is missing
        client.send_binary(b"\x01" + struct.pack("<I", 8) + b'{"z_set": 0.02}')
        client.send_binary(b"\x01" + struct.pack("<I", 7) + b'{"data": true}')
        # the e-stop ends the run (issue 34): the view may close before the second is over
        with contextlib.suppress(ConnectionError):
            client.pump(1.0)
    finally:
        client.close()
        run._on_signal(2, None)  # the operator's Ctrl-C: the run stops, the bag is closed
        th.join(timeout=180)  # type: ignore[attr-defined]
    _check_parameters(client.replies)
    _check_against_the_bag(run.out, got, watched)
    res = box["result"]  # type: ignore[index]
    assert res is not None
    # the e-stop, or the Ctrl-C after it, whichever came first: never completed
    assert res.status != "completed", res.reason


def _check_parameters(replies: list[dict[str, object]]) -> None:
    by_id = {r.get("id"): r for r in replies if r.get("op") == "parameterValues"}
    assert {"g1", "s1"} <= set(by_id), (
        f"getParameters/setParameters not answered in 10 s: {replies}"
    )
    got_params = {p["name"]: p["value"] for p in by_id["g1"]["parameters"]}  # type: ignore[index, union-attr]
    assert got_params["/controller.k_dz_b"] == 0.0  # passive: the static gain is 0
    assert "/controller.controller" not in got_params  # only tunable parameters are served
    set_params = {p["name"]: p["value"] for p in by_id["s1"]["parameters"]}  # type: ignore[index, union-attr]
    assert set_params["/controller.k_dz_b"] == -1200.0


def _check_against_the_bag(
    out: Path, got: list[tuple[int, int, bytes]], watched: tuple[str, ...]
) -> None:
    """Every decoded value equals the bag's at its tick; the e-stop and the refused channel in
    the view's log; the parameter change applied by the node; the rig stopped."""
    codecs = loop_codecs()
    bag = read_topics(out)
    keys = {str(e["key"]) for e in bag.events}
    assert any(k.startswith("param_set:k_dz_b@") for k in keys)  # applied by the node
    per_topic = {t: [m for m in got if m[0] == i + 1] for i, t in enumerate(watched)}
    for topic, msgs in per_topic.items():
        assert len(msgs) >= 10, (topic, len(msgs))
        cols = bag.topics[topic]
        index = {int(k): j for j, k in enumerate(cols["tick"])}
        codec = codecs[topic]
        for _sub, log_time, payload in msgs:
            m = codec.decode(payload)
            assert m.tick % 10 == 0 and log_time == m.tick * 1_000_000  # by stamp, 100 Hz
            j = index[int(m.tick)]
            for f in codec.scalars:
                if f != "tick":
                    assert np.asarray(getattr(m, f)) == cols[f][j], (topic, f)
    log = (out / "logs" / "live.log").read_text()
    assert "refused a client channel on '/rig/command'" in log
    assert "e-stop pressed from Foxglove" in log
    status = np.asarray(bag.topics["rig/feedback"]["status"])[
        np.argsort(bag.topics["rig/feedback"]["tick"])
    ]
    assert status[0] == 0 and status[-1] != 0  # the e-stop reached the rig
    foreign = json.loads((out / "timing.json").read_text()).get("foreign_writers") or {}
    assert "rig/command" not in foreign
