"""A batch run written as a bag reads back as the same Recording, in every reader, as a ROS bag would."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore

from compensator_node.strategy import StrategySettings
from hybridpos import cli, contract, engine
from hybridpos.bagexport import fine_times_s, write_bag
from hybridpos.bagio import load_recording, open_bag, stamp_gaps
from hybridpos.config import PROGRAM_DIR, load_config
from hybridpos.recording import FineSeries, PvaSeries, Recording, VectorSeries
from hybridpos.scoring import score_recording
from sim_node.plant import Plant

PROGRAM = PROGRAM_DIR / "corner_r5.ngc"


@pytest.fixture(scope="module")
def config():  # type: ignore[no-untyped-def]
    return load_config()


@pytest.fixture(scope="module")
def batch(config) -> Recording:  # type: ignore[no-untyped-def]
    return engine.run(PROGRAM, StrategySettings("frequency_split"), config).recording


@pytest.fixture(scope="module")
def bag(batch: Recording, config, tmp_path_factory: pytest.TempPathFactory) -> Path:  # type: ignore[no-untyped-def]
    path = tmp_path_factory.mktemp("batch") / "corner.mcap"
    write_bag(batch, path, program_file=PROGRAM, config=config)
    return path


def assert_series_equal(a: object, b: object) -> None:
    """Bit-identical arrays (views as int64 make −0.0 ≠ 0.0 and compare NaNs too)."""
    for name in a.__dataclass_fields__:  # type: ignore[attr-defined]
        x, y = np.asarray(getattr(a, name)), np.asarray(getattr(b, name))
        assert x.shape == y.shape and x.dtype == y.dtype, name
        np.testing.assert_array_equal(x.view(np.int64), y.view(np.int64), err_msg=name)


def test_fine_times_are_the_plants_own(config) -> None:  # type: ignore[no-untyped-def]
    np.testing.assert_array_equal(fine_times_s(config.timing), Plant(config).initial_output().tcp_time_s)


def test_batch_bag_loads_back_bit_identical_to_the_recording(batch: Recording, bag: Path) -> None:
    loaded = load_recording(bag)
    assert not loaded.cut
    for field, value in vars(batch).items():
        if isinstance(value, (PvaSeries, VectorSeries, FineSeries)):
            assert_series_equal(value, getattr(loaded, field))
    assert (loaded.config_yaml, loaded.program_name, loaded.program_text) == (
        batch.config_yaml, PROGRAM.name, PROGRAM.read_text())
    assert score_recording(loaded).to_dict() == score_recording(batch).to_dict()


def test_batch_bag_has_every_contract_topic_once_per_cycle_and_the_ros_metadata(batch: Recording, bag: Path,
                                                                               config) -> None:  # type: ignore[no-untyped-def]
    info = open_bag(bag)
    cycles = len(batch.setpoint.stamps_ns)
    assert set(info.topics) == {t.name for t in contract.TOPICS}
    for topic in contract.PER_CYCLE_TOPICS:
        assert info.topics[topic.name].count == cycles, topic.name
        assert stamp_gaps(info.topics[topic.name].stamps_ns, batch.control_period_ns) == []
    assert info.topics[contract.PATH.name].count == 1 and info.topics[contract.DIAGNOSTICS.name].count == 0
    status = load_recording(bag).extra["status"]
    assert [s.values["laser_on"] for s in status] == ["false", "true", "true", "true", "false"]
    assert status[-1].values["done"] == "true" and status[0].stamp_ns == 0
    assert set(info.metadata) >= {"contract_version", "engine", "strategy", "filter_order", "cutoff_frequency_hz",
                                  "program", "config_hash", "program_name"}
    assert info.metadata["engine"] == "batch" and info.metadata["config_hash"] == config.config_hash()


def test_rosbags_decodes_every_message_of_a_batch_bag(bag: Path) -> None:
    store = get_typestore(Stores.ROS2_JAZZY)
    with Reader(bag) as reader:
        decoded = [(conn.topic, store.deserialize_cdr(raw, conn.msgtype)) for conn, _t, raw in reader.messages()]
    assert len(decoded) == sum(t.count for t in open_bag(bag).topics.values())
    scale = [m for topic, m in decoded if topic == contract.LINEAR_SCALE.name]
    assert list(scale[10].name) == list(contract.AXES) and len(scale[10].position) == 3


def test_a_recording_whose_fine_samples_are_off_the_physics_grid_is_refused(batch: Recording, config,
                                                                             tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    shifted = FineSeries(batch.tcp_true.times_ns + 1, batch.tcp_true.points_m)
    bad = Recording(**{**vars(batch), "tcp_true": shifted})
    with pytest.raises(ValueError, match="fine samples are not 10 per cycle"):
        write_bag(bad, tmp_path / "bad.mcap", program_file=PROGRAM, config=config)


def test_run_engine_batch_with_bag_writes_a_bag_that_score_reads(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    bag = tmp_path / "run.mcap"
    assert cli.main(["run", str(PROGRAM), "--strategy", "frequency_split", "--engine", "batch", "--bag",
                     str(bag), "--json"]) == 0
    out = capsys.readouterr().out
    assert f"bag: {bag}" in out
    from_run = json.loads(out[out.index("{"):])
    assert cli.main(["score", str(bag), "--json"]) == 0
    assert json.loads(capsys.readouterr().out) == from_run
    assert cli.main(["inspect", str(bag), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert not report["cut"] and all(not t.get("gaps") for t in report["topics"])
