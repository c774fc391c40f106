"""`hybridpos run --foxglove`: a Foxglove WebSocket client sees the running graph (hybridpos.live_view)."""

from __future__ import annotations

import asyncio
import json
import socket
import struct
import threading
import time
from pathlib import Path

import pytest
import websockets
from rosbags.typesys import Stores, get_typestore

from compensator_node.strategy import StrategySettings
from hybridpos import contract
from hybridpos.config import PROGRAM_DIR, load_config
from hybridpos.rosengine import run_ros

PROGRAM = PROGRAM_DIR / "corner_r5.ngc"
SUBPROTOCOL = "foxglove.sdk.v1"  # what foxglove-sdk's server speaks (and the Foxglove app offers)
CONNECT_DEADLINE_S = 60.0
OP_MESSAGE, OP_TIME = 1, 2  # binary opcodes of the protocol: message data, server time


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


async def watch(port: int, running: threading.Thread) -> tuple[dict, list[dict], dict[int, list[bytes]], list[int]]:
    """Connect (retrying until the live view is up), subscribe to every channel, collect until the run ends."""
    deadline = time.monotonic() + CONNECT_DEADLINE_S
    while True:
        try:
            ws = await websockets.connect(f"ws://127.0.0.1:{port}", subprotocols=[SUBPROTOCOL], open_timeout=2)
            break
        except OSError:
            assert running.is_alive() and time.monotonic() < deadline, "the live view did not come up"
            await asyncio.sleep(0.1)
    messages: dict[int, list[bytes]] = {}
    times: list[int] = []
    async with ws:
        info = json.loads(await ws.recv())
        advertise = json.loads(await ws.recv())
        channels = advertise["channels"]
        await ws.send(json.dumps({"op": "subscribe", "subscriptions": [
            {"id": c["id"], "channelId": c["id"]} for c in channels]}))  # subscription id = channel id
        while running.is_alive():
            try:
                frame = await asyncio.wait_for(ws.recv(), 0.2)
            except TimeoutError:
                continue
            except websockets.ConnectionClosed:  # the run ended: the launcher stopped the live view
                break
            if frame[0] == OP_MESSAGE:
                (subscription,) = struct.unpack_from("<I", frame, 1)
                messages.setdefault(subscription, []).append(frame[13:])
            elif frame[0] == OP_TIME:
                times.append(struct.unpack_from("<Q", frame, 1)[0])
    return info, channels, messages, times


@pytest.mark.parametrize("namespace", [
    pytest.param("", marks=pytest.mark.slow),  # the namespaced case is the same code with the remaps on
    "m1",
])
def test_a_foxglove_client_sees_every_contract_channel_and_the_running_graph(tmp_path: Path, namespace: str) -> None:
    """Under a namespace the channels keep the machine's own names (the layout file works for any machine) and
    the TF frames carry the namespace as prefix, as in the graph."""
    port = free_port()
    errors: list[BaseException] = []
    prefix = f"{namespace}/" if namespace else ""

    def run() -> None:
        try:
            run_ros(PROGRAM, StrategySettings("frequency_split"), load_config(), bag_path=None,
                    live_view=("127.0.0.1", port), namespace=namespace)
        except BaseException as exc:  # reported by the test below
            errors.append(exc)

    running = threading.Thread(target=run)
    running.start()
    info, channels, messages, times = asyncio.run(watch(port, running))
    running.join()
    assert not errors, errors
    assert "time" in info["capabilities"]
    store = get_typestore(Stores.ROS2_JAZZY)
    by_topic = {c["topic"]: c for c in channels}
    assert set(by_topic) == {t.name for t in contract.TOPICS}
    for topic in contract.TOPICS:
        channel = by_topic[topic.name]
        assert (channel["encoding"], channel["schemaName"], channel["schemaEncoding"]) == ("cdr", topic.type_name,
                                                                                          "ros2msg")
    got = {topic: [store.deserialize_cdr(d, by_topic[topic]["schemaName"]) for d in messages.get(c["id"], [])]
           for topic, c in by_topic.items()}
    assert got[contract.ROBOT_DESCRIPTION.name][0].data.startswith("<?xml")  # latched: sent on subscribing
    assert {tf.child_frame_id for tf in got[contract.TF_STATIC.name][0].transforms} == {prefix + f for f in (
        "head", "tcp")}
    assert {tf.child_frame_id for tf in got[contract.TF.name][-1].transforms} == {prefix + f for f in (
        "bridge", "bridge_bend", "y_slide", "z_slide")}
    for topic in (contract.TCP_ERROR, contract.SETPOINT, contract.JOINT_STATES):
        assert len(got[topic.name]) > 10, topic.name
    assert times and times == sorted(times)  # the server's time is the graph's /clock
