"""Bag reading benchmark (`hybridpos bench bagread`): is hybridpos.cdrread worth keeping?

The scorer's bulk read is `load_recording` of a run's bag: every per-cycle contract topic decoded into arrays.
On the bag of a batch-engine run (the mousehole by default), written by bagexport and read once by
`open_bag` (mcap's StreamReader), the same columns are decoded three ways:
- cdrread: the messages of a topic that share one byte layout read at once as numpy columns;
- rosbags: `Typestore.deserialize_cdr` per message (rosbags >= 0.11), fields copied into the columns;
- mcap-ros2-support: the decoder of `mcap_ros2.decoder.DecoderFactory` per message, the same copy.
All three must give identical arrays (checked); the libraries' time to the message objects alone (before the
copy) is reported too. Each figure is the best of `repeats` runs (the machine is
shared). cdrread stays only while it is >= 3x faster than the faster library (the `verdict` line).
"""

from __future__ import annotations

import tempfile
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from compensator_node.strategy import StrategySettings
from hybridpos import cdrread, contract, engine
from hybridpos.bagexport import write_bag
from hybridpos.bagio import BagInfo, open_bag
from hybridpos.config import PROGRAM_DIR, load_config
from hybridpos.errors import BadInputError

DEFAULT_PROGRAM = PROGRAM_DIR / "mousehole.ngc"
REQUIRED_SPEEDUP = 3.0
JOINTS = {contract.SCANNER_COMMAND.name: contract.SCANNER_JOINTS}


def _joints(topic: contract.Topic) -> tuple[str, ...]:
    return JOINTS.get(topic.name, contract.AXES)


def _ns(t: Any) -> int:
    """builtin_interfaces Time or Duration in ns."""
    return int(t.sec) * contract.NS_PER_S + int(t.nanosec)


def _rows(values: Sequence[Sequence[float]], n: int) -> np.ndarray:
    """(K, n) floats; NaN for messages whose field is empty (as cdrread)."""
    return np.array([v if len(v) else [np.nan] * n for v in values], dtype=float).reshape(-1, n)


def _columns(topic: contract.Topic, msgs: Sequence[Any]) -> dict[str, np.ndarray]:
    """The arrays cdrread gives for `topic`, copied from decoded message objects (field names as in ROS)."""
    stamps = np.array([_ns(m.header.stamp) for m in msgs], dtype=np.int64)
    kind = topic.type_name.split("/")[-1]
    if kind == "JointTrajectory":
        out = {"stamps_ns": stamps}
        for i in range(2):
            for f, field in (("p", "positions"), ("v", "velocities"), ("a", "accelerations")):
                out[f"{f}{i}"] = _rows([getattr(m.points[i], field) for m in msgs], len(_joints(topic)))
        out["t1_ns"] = np.array([_ns(m.points[1].time_from_start) for m in msgs], dtype=np.int64)
        return out
    if kind == "JointState":
        return {"stamps_ns": stamps, **{f: _rows([getattr(m, f) for m in msgs], len(_joints(topic)))
                                        for f in ("position", "velocity", "effort")}}
    if kind == "Imu":
        return {"stamps_ns": stamps, "values": np.array([(m.linear_acceleration.x, m.linear_acceleration.y,
                                                          m.linear_acceleration.z) for m in msgs])}
    if kind == "Vector3Stamped":
        return {"stamps_ns": stamps, "values": np.array([(m.vector.x, m.vector.y, m.vector.z) for m in msgs])}
    xyzt = [np.frombuffer(bytes(m.data), dtype="<f8").reshape(-1, m.point_step // 8) for m in msgs]
    times = np.concatenate([s + np.round(p[:, 3] * contract.NS_PER_S).astype(np.int64) for s, p in zip(stamps, xyzt)])
    return {"times_ns": times, "points_m": np.concatenate([p[:, :3] for p in xyzt])}


BULK = (contract.SETPOINT, contract.MACHINE_COMMAND, contract.SCANNER_COMMAND, contract.LINEAR_SCALE,
        contract.DRIVE_CURRENT, contract.ACCELEROMETER, contract.TCP_TRUE, contract.TCP_ACTUAL,
        contract.SCANNER_STATE, contract.TCP_ERROR)


def with_cdrread(info: BagInfo) -> dict[str, dict[str, np.ndarray]]:
    decode: dict[str, Callable[[list[bytes]], dict[str, np.ndarray]]] = {
        "JointTrajectory": lambda d, t: cdrread.joint_trajectory(d, _joints(t)),
        "JointState": lambda d, t: cdrread.joint_state(d, _joints(t)),
        "Imu": lambda d, t: cdrread.imu_linear_acceleration(d),
        "Vector3Stamped": lambda d, t: cdrread.vector3_stamped(d),
        "PointCloud2": lambda d, t: cdrread.point_cloud_xyzt(d),
    }
    return {t.name: decode[t.type_name.split("/")[-1]](info.messages[t.name].data, t) for t in BULK}


def rosbags_messages(info: BagInfo) -> dict[str, list[Any]]:
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    return {t.name: [store.deserialize_cdr(d, t.type_name) for d in info.messages[t.name].data] for t in BULK}


def mcap_ros2_messages(info: BagInfo) -> dict[str, list[Any]]:
    from mcap.records import Schema

    try:
        from mcap_ros2.decoder import DecoderFactory
    except ImportError:
        raise BadInputError("bench bagread needs mcap-ros2-support, which is not installed: "
                            "pip install 'hybridpos[test]' (make demo / make test install it)") from None

    factory, out = DecoderFactory(), {}
    for i, t in enumerate(BULK):  # the factory caches a decoder per schema id
        ch = info.messages[t.name]
        schema = Schema(id=i + 1, name=ch.type_name, encoding=ch.schema_encoding, data=ch.schema_text.encode())
        decode = factory.decoder_for("cdr", schema)
        assert decode is not None
        out[t.name] = [decode(d) for d in ch.data]
    return out


def _as_columns(messages: Callable[[BagInfo], dict[str, list[Any]]]) -> Callable[[BagInfo], Any]:
    return lambda info: {t.name: _columns(t, msgs) for t, msgs in zip(BULK, messages(info).values())}


def _best(run: Callable[[], Any], repeats: int) -> tuple[float, Any]:
    best, result = float("inf"), None
    for _ in range(repeats):
        started = time.perf_counter()
        result = run()
        best = min(best, time.perf_counter() - started)
    return best, result


def bench_bagread(program: Path = DEFAULT_PROGRAM, repeats: int = 3) -> dict[str, Any]:
    config = load_config()
    recording = engine.run(program, StrategySettings("frequency_split"), config).recording
    with tempfile.TemporaryDirectory() as tmp:
        bag = Path(tmp) / "run.mcap"
        write_bag(recording, bag, program_file=program, config=config)
        open_s, info = _best(lambda: open_bag(bag), repeats)
        size = bag.stat().st_size
    figures = {name: _best(lambda f=f: f(info), repeats) for name, f in
               (("cdrread", with_cdrread), ("rosbags", _as_columns(rosbags_messages)),
                ("mcap_ros2", _as_columns(mcap_ros2_messages)))}
    objects_only = {name: round(_best(lambda f=f: f(info), repeats)[0], 4)
                    for name, f in (("rosbags", rosbags_messages), ("mcap_ros2", mcap_ros2_messages))}
    reference = figures["cdrread"][1]
    for name, (_s, columns) in figures.items():
        for topic, arrays in reference.items():
            for key, value in arrays.items():
                np.testing.assert_array_equal(columns[topic][key], value, err_msg=f"{name} {topic} {key}")
    library_s = min(figures["rosbags"][0], figures["mcap_ros2"][0])
    speedup = library_s / figures["cdrread"][0]
    return {
        "program": program.name, "bag_bytes": size, "messages": sum(len(info.messages[t.name].data) for t in BULK),
        "open_bag_s": round(open_s, 4),
        "decode_s": {name: round(s, 4) for name, (s, _c) in figures.items()},
        "library_messages_only_s": objects_only,  # message objects, before any array is built
        "cdrread_speedup_vs_fastest_library": round(speedup, 1),
        "verdict": f"keep cdrread (>= {REQUIRED_SPEEDUP:g}x)" if speedup >= REQUIRED_SPEEDUP
        else f"decode with the library (cdrread < {REQUIRED_SPEEDUP:g}x)",
    }
