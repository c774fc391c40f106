"""What a failed graph run says: what the bag holds (read from it, never assumed), where the logs were kept, the
failing process' log tail; and the launcher's stop signals."""

from __future__ import annotations

import os
import signal
from pathlib import Path

import pytest

from hybridpos.bagwriter import BagWriter
from hybridpos.launcher import StopSignal, exit_description, stop_signals
from hybridpos.run_failure import failure_report
from tests.unit import bag_synth

CYCLES = 300


@pytest.fixture
def logs(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A run's log folder (as in its temporary folder) with ROS's log directory under tmp_path."""
    monkeypatch.setenv("ROS_LOG_DIR", str(tmp_path / "ros_log"))
    folder = tmp_path / "run" / "logs"
    folder.mkdir(parents=True)
    (folder / "compensator_node.log").write_text("".join(f"line {i}\n" for i in range(30)))
    (folder / "recorder.log").write_text("")
    return folder


def _bag(path: Path, cycles: int = CYCLES) -> bytes:
    with BagWriter(path, chunk_size=16 * 1024) as bag:
        for topic, data in bag_synth.cycles(cycles):
            bag.write(topic, data, 0)
    return path.read_bytes()


def _kept(message: str) -> Path:
    return Path(message.split("The logs are kept in ")[1].split(".\n")[0].rstrip("."))


def test_a_closed_bag_is_reported_closed_with_its_last_complete_cycle(tmp_path: Path, logs: Path) -> None:
    bag = tmp_path / "run.mcap"
    _bag(bag)
    message = failure_report("compensator_node exited with code -9 (killed by SIGKILL) before the run ended",
                             logs / "compensator_node.log", logs, bag)
    last = (CYCLES - 1) * bag_synth.PERIOD_NS
    assert message.startswith("compensator_node exited with code -9 (killed by SIGKILL) before the run ended; "
                              "every process was stopped. ")
    assert f"The bag {bag} is closed; it holds every cycle up to stamp {last} ns (0.299 s)." in message
    assert "cut" not in message


def test_a_cut_bag_is_reported_cut_up_to_its_last_complete_chunk(tmp_path: Path, logs: Path) -> None:
    bag = tmp_path / "run.mcap"
    data = _bag(bag)
    bag.write_bytes(data[: len(data) // 2])
    message = failure_report("recorder exited with code 1 before the run ended", logs / "recorder.log", logs, bag)
    assert f"The bag {bag} was cut (" in message and "closed" not in message
    from hybridpos.bagio import open_bag

    last = open_bag(bag).last_complete_stamp_ns
    assert last is not None and 0 < last < (CYCLES - 1) * bag_synth.PERIOD_NS
    assert f"it holds every cycle up to stamp {last} ns" in message and f"`hybridpos inspect {bag}`" in message


def test_a_bag_that_was_never_written_is_reported_unreadable(tmp_path: Path, logs: Path) -> None:
    message = failure_report("interrupted (SIGTERM)", None, logs, tmp_path / "none.mcap")
    assert "The bag cannot be read (" in message and "no such file" in message


def test_the_logs_are_kept_in_ros_log_dir_and_the_tail_is_shown(tmp_path: Path, logs: Path) -> None:
    message = failure_report("compensator_node exited with code 1 before the run ended",
                             logs / "compensator_node.log", logs, None)
    kept = _kept(message)
    assert kept.parent == tmp_path / "ros_log" and kept.name.startswith("hybridpos-run-")
    assert (kept / "compensator_node.log").read_text() == (logs / "compensator_node.log").read_text()
    assert message.endswith("Last lines of compensator_node.log:\n" + "\n".join(f"    line {i}" for i in range(18, 30)))
    again = _kept(failure_report("x", None, logs, None))
    assert again != kept  # two failures in the same second keep two folders


def test_an_empty_log_says_so_and_unkeepable_logs_are_reported(tmp_path: Path, logs: Path,
                                                                monkeypatch: pytest.MonkeyPatch) -> None:
    (tmp_path / "a_file").write_text("")
    monkeypatch.setenv("ROS_LOG_DIR", str(tmp_path / "a_file"))
    message = failure_report("recorder exited with code -9 (killed by SIGKILL) before the run ended",
                             logs / "recorder.log", logs, None)
    assert "The logs could not be kept (" in message and message.endswith("\nrecorder.log is empty.")


def test_exit_descriptions_name_the_signal() -> None:
    assert exit_description(1) == "exited with code 1"
    assert exit_description(-9) == "exited with code -9 (killed by SIGKILL)"
    assert exit_description(-15) == "exited with code -15 (killed by SIGTERM)"


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM, signal.SIGHUP])
def test_a_stop_signal_raises_once_then_is_held(sig: signal.Signals) -> None:
    before = signal.getsignal(sig)
    with pytest.raises(StopSignal) as info, stop_signals() as hold:
        try:
            os.kill(os.getpid(), sig)
        finally:
            hold()
            os.kill(os.getpid(), sig)  # ignored while stopping
    assert info.value.signal_name == sig.name and isinstance(info.value, KeyboardInterrupt)
    assert signal.getsignal(sig) is before
