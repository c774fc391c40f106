"""A varied machine (plant_actual) in the ROS graph: the bag equals the batch engine's, only the machine sees it."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from rosbags.typesys import Stores, get_typestore

from compensator_node.strategy import StrategySettings
from hybridpos import cdrread, contract, engine, rosengine
from hybridpos import replay as replay_module
from hybridpos.bagexport import write_bag
from hybridpos.bagio import load_recording, open_bag
from hybridpos.bagwriter import CONFIG_ATTACHMENT
from hybridpos.config import PROGRAM_DIR, load_config
from hybridpos.replay import replay
from hybridpos.rosengine import RosRun, run_ros, write_node_configs

PROGRAM = PROGRAM_DIR / "corner_r5.ngc"
SETTINGS = StrategySettings("frequency_split")
VARIED = {"plant_actual": {"bridge": {"horizontal": {"frequency_hz": 22.62}}, "z_slide": {"mass_kg": 60.0}}}
STORE = get_typestore(Stores.ROS2_JAZZY)


@pytest.fixture(scope="module")
def varied():  # type: ignore[no-untyped-def]
    return load_config(overrides=VARIED)


NODE_CONFIGS: dict[str, str] = {}  # node -> the configuration file it was given (read during the run)


@pytest.fixture(scope="module")
def ros_run(tmp_path_factory: pytest.TempPathFactory, varied) -> RosRun:  # type: ignore[no-untyped-def]
    def spy(config, directory):  # type: ignore[no-untyped-def]
        files = write_node_configs(config, directory)
        NODE_CONFIGS.update({node: path.read_text() for node, path in files.items()})
        return files

    with pytest.MonkeyPatch.context() as patch:  # the run's folder is gone when run_ros returns
        patch.setattr(rosengine, "write_node_configs", spy)
        return run_ros(PROGRAM, SETTINGS, varied, bag_path=tmp_path_factory.mktemp("ros") / "varied.mcap")


def test_controller_side_of_the_graph_got_the_nominal_configuration(ros_run: RosRun, varied) -> None:  # type: ignore[no-untyped-def]
    for node in (contract.TRAJECTORY, contract.COMPENSATOR):
        assert NODE_CONFIGS[node] == load_config().to_yaml()
    for node in (contract.SIM, contract.SCANNER):
        assert NODE_CONFIGS[node] == varied.to_yaml()
    assert open_bag(ros_run.bag_path).attachments[CONFIG_ATTACHMENT].data.decode() == varied.to_yaml()


def test_batch_bag_of_the_varied_machine_equals_the_ros_bag(ros_run: RosRun, tmp_path: Path, varied) -> None:  # type: ignore[no-untyped-def]
    batch_bag = tmp_path / "batch.mcap"
    write_bag(engine.run(PROGRAM, SETTINGS, varied).recording, batch_bag, program_file=PROGRAM, config=varied)
    ros, batch = open_bag(ros_run.bag_path), open_bag(batch_bag)
    assert {k: v for k, v in ros.metadata.items() if k != "engine"} == {
        k: v for k, v in batch.metadata.items() if k != "engine"}
    assert ros.metadata["config_hash"] == load_config().config_hash()
    assert ros.attachments[CONFIG_ATTACHMENT].data == batch.attachments[CONFIG_ATTACHMENT].data
    for name in ros.topics:
        if name == contract.DIAGNOSTICS.name:  # rate-limited on wall time by the nodes: not reproducible
            continue
        r, b = ros.messages[name], batch.messages[name]
        by_stamp = dict(zip(r.log_time_ns, r.data))
        assert sorted(by_stamp) == b.log_time_ns, name
        for stamp, data in zip(b.log_time_ns, b.data):
            assert STORE.serialize_cdr(STORE.deserialize_cdr(by_stamp[stamp], r.type_name), r.type_name) == data
    nominal = engine.run(PROGRAM, SETTINGS, load_config()).recording
    recorded = load_recording(ros_run.bag_path)
    assert np.max(np.abs(recorded.tcp_true.points_m - nominal.tcp_true.points_m)) > 1e-6


class _KeptFolder:
    """Stands in for tempfile.TemporaryDirectory: the replay's folder stays, to be read after it."""

    def __init__(self, folder: Path) -> None:
        folder.mkdir()
        self.name = str(folder)

    def __enter__(self) -> str:
        return self.name

    def __exit__(self, *exc: object) -> None:
        return None


def test_replayed_compensator_gets_the_nominal_configuration(ros_run: RosRun, tmp_path: Path,
                                                             monkeypatch: pytest.MonkeyPatch) -> None:
    kept = SimpleNamespace(TemporaryDirectory=lambda **_: _KeptFolder(tmp_path / "replay_folder"))
    monkeypatch.setattr(replay_module, "tempfile", kept)
    result = replay(ros_run.bag_path, contract.COMPENSATOR, out_path=tmp_path / "replay.mcap")
    args = open_bag(result.out_path).metadata["replay_ros_args"].split()
    config_file = Path(next(a for a in args if a.startswith("config_file:=")).split(":=", 1)[1])
    assert config_file.read_text() == load_config().to_yaml()
    topic = contract.SCANNER_COMMAND
    recorded = cdrread.joint_trajectory(open_bag(ros_run.bag_path).messages[topic.name].data, contract.SCANNER_JOINTS)
    replayed = cdrread.joint_trajectory(open_bag(result.out_path).messages[contract.replay_name(topic)].data,
                                        contract.SCANNER_JOINTS)
    np.testing.assert_array_equal(recorded["p1"], replayed["p1"])
