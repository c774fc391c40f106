"""Replay refuses bags that cannot drive the node (exit 2) and ends when the node stops answering (exit 1).

The bags come from the batch engine (the same topics, stamps and payloads as a ROS bag, see test_replay).
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import pytest

from compensator_node.strategy import StrategySettings
from hybridpos import cli, contract, engine
from hybridpos import replay as replay_module
from hybridpos.bagexport import write_bag
from hybridpos.bagio import open_bag
from hybridpos.bagwriter import BagWriter
from hybridpos.config import PROGRAM_DIR, load_config

PROGRAM = PROGRAM_DIR / "corner_r5.ngc"


@pytest.fixture(scope="module")
def batch_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    config = load_config()
    bag = tmp_path_factory.mktemp("batch") / "corner.mcap"
    write_bag(engine.run(PROGRAM, StrategySettings("frequency_split"), config).recording, bag, program_file=PROGRAM,
              config=config)
    return bag


def copy_bag(src: Path, dst: Path, *, drop: tuple[contract.Topic, ...] = (), metadata: dict[str, str] | None = None,
             ) -> Path:
    info = open_bag(src)
    topics = [t for t in contract.TOPICS if t not in drop]
    with BagWriter(dst, topics=topics, metadata={**info.metadata, **(metadata or {})}) as bag:
        for a in info.attachments.values():
            bag.attach(a.name, a.data, a.media_type)
        for t in topics:
            for data in info.messages[t.name].data:
                bag.write(t.name, data, 0)
    return dst


@pytest.fixture
def made_folders(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> list[Path]:
    """The temporary folders made during the test (they must be gone at its end); ROS's log directory in the
    test's folder."""
    made: list[Path] = []
    make = tempfile.TemporaryDirectory

    def recorded(*args, **kwargs):  # type: ignore[no-untyped-def]
        folder = make(*args, **kwargs)
        made.append(Path(folder.name))
        return folder

    monkeypatch.setattr(tempfile, "TemporaryDirectory", recorded)
    monkeypatch.setenv("ROS_LOG_DIR", str(tmp_path / "ros_log"))
    return made


def replay_cli(bag: Path, tmp_path: Path, *extra: str) -> int:
    return cli.main(["replay", str(bag), "--node", contract.COMPENSATOR, "--out", str(tmp_path / "out.mcap"), *extra])


def test_a_bag_without_the_nodes_inputs_is_refused_naming_them(batch_bag: Path, tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    bag = copy_bag(batch_bag, tmp_path / "partial.mcap", drop=(contract.ACCELEROMETER, contract.DRIVE_CURRENT))
    assert replay_cli(bag, tmp_path) == 2
    err = capsys.readouterr().err
    assert "compensator_node needs /machine/accelerometer (sensor_msgs/msg/Imu), /machine/drive_current" in err
    assert "/trajectory/setpoint" not in err and not (tmp_path / "out.mcap").exists()


def test_a_bag_of_another_contract_version_is_refused(batch_bag: Path, tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    bag = copy_bag(batch_bag, tmp_path / "old.mcap", metadata={"contract_version": "0"})
    assert replay_cli(bag, tmp_path) == 2
    assert f"recorded with contract version 0, this hybridpos speaks version {contract.CONTRACT_VERSION}" in (
        capsys.readouterr().err)


def test_a_node_that_stops_answering_ends_the_replay_with_the_stamp(batch_bag: Path, tmp_path: Path,  # type: ignore[no-untyped-def]
                                                                    made_folders: list[Path], capsys) -> None:
    # the node's own last cycle is 50 ms (the user's parameter wins over the restored stop time)
    assert replay_cli(batch_bag, tmp_path, "--timeout-s", "1", "--ros-args", "-p", "stop_time_s:=0.05") == 1
    err = capsys.readouterr().err
    assert "compensator_node stopped answering at stamp 51000000 ns (0.051000 s)" in err
    assert "(it answered up to stamp 50000000 ns)" in err
    log = Path(err.split("log: ")[1].split()[0])  # the node's log, kept in ROS's log directory
    assert log.parent.parent == tmp_path / "ros_log" and log.name == "compensator_node.log" and log.stat().st_size
    assert made_folders and not any(f.exists() for f in made_folders)  # the replay's own folder is gone
    info = open_bag(tmp_path / "out.mcap")  # the bag is closed, with what the node answered
    assert not info.cut and info.topics["/replay/machine/command"].count == 51


def test_a_failure_naming_the_work_folder_keeps_its_class_and_attributes(batch_bag: Path, tmp_path: Path,
                                                                         made_folders: list[Path],
                                                                         monkeypatch: pytest.MonkeyPatch) -> None:
    """The message is changed to name the kept copy of the node's log; the error stays the one raised (a
    StoppedRun takes the result beside its message)."""
    result = object()

    def stopped(*args: object) -> None:
        work = args[-1]
        (work / "compensator_node.log").write_text("the node's last words\n")  # type: ignore[operator]
        raise engine.StoppedRun(f"stopped; log: {work}/compensator_node.log", result)  # type: ignore[arg-type]

    monkeypatch.setattr(replay_module, "_replay", stopped)
    with pytest.raises(engine.StoppedRun) as raised:
        replay_module.replay(batch_bag, contract.COMPENSATOR, out_path=tmp_path / "out.mcap")
    assert raised.value.result is result
    log = Path(str(raised.value).split("log: ")[1])
    assert log.parent.parent == tmp_path / "ros_log" and log.read_text() == "the node's last words\n"
    assert made_folders and not any(f.exists() for f in made_folders)


def test_open_loop_replay_records_every_answer(batch_bag: Path, tmp_path: Path, made_folders: list[Path],  # type: ignore[no-untyped-def]
                                               capsys) -> None:
    assert replay_cli(batch_bag, tmp_path, "--rate", "2") == 0
    assert made_folders and not any(f.exists() for f in made_folders)  # the replay's folder is removed
    info = open_bag(tmp_path / "out.mcap")
    cycles = info.topics[contract.SETPOINT.name].count
    assert info.metadata["replay_mode"] == "open_loop_x2"
    assert info.topics["/replay/scanner/command"].count == cycles
