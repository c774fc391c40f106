"""A program that takes the trajectory node longer to read than `lockstep_timeout_s`: the first setpoint gets
`startup_timeout_s` (a 50 MB program's run used to die on the first setpoint's lockstep timeout)."""

from __future__ import annotations

from pathlib import Path

import pytest
from mcap.reader import make_reader

from compensator_node.strategy import StrategySettings
from hybridpos import contract
from hybridpos.bagio import load_recording
from hybridpos.config import PROGRAM_DIR, load_config
from hybridpos.rosengine import run_ros

LOCKSTEP_TIMEOUT_S = 2.0  # the other cycles keep a margin on a loaded machine
SLOW_LINES = 500_000  # zero-length rapids first: each is read and noted, none moves; seconds per pass


def _first_receipt_ns(bag: Path, topic: str) -> int:
    with bag.open("rb") as f:
        for _, _, message in make_reader(f).iter_messages(topics=[topic], log_time_order=False):
            return int(message.publish_time)  # the wall time at which the recorder received it
    raise AssertionError(f"no {topic} in {bag}")


@pytest.mark.slow  # reads 500 000 lines first: 35 s
def test_a_slowly_read_program_runs_past_the_first_setpoint(tmp_path: Path) -> None:
    config = load_config(overrides={"timing": {"lockstep_timeout_s": LOCKSTEP_TIMEOUT_S}})
    program = tmp_path / "slow_corner.ngc"
    program.write_text("G0 X0 Y0 Z0\n" * SLOW_LINES + (PROGRAM_DIR / "corner_r5.ngc").read_text())
    bag = tmp_path / "run.mcap"
    run = run_ros(program, StrategySettings("none"), config, bag_path=bag)  # RunFailed if a node gave up
    setpoint_ns = _first_receipt_ns(bag, contract.SETPOINT.name)
    waited_s = (setpoint_ns - _first_receipt_ns(bag, contract.LINEAR_SCALE.name)) / 1e9
    assert waited_s > LOCKSTEP_TIMEOUT_S  # the consumers had t_0 of the sensors and waited that long for the setpoint
    recording = load_recording(bag)
    assert len(recording.setpoint.stamps_ns) == run.cycles  # and the run went on to its end
