"""Bad input gives a short message naming the thing and exit 2, never a traceback (DESIGN §7)."""

from __future__ import annotations

from pathlib import Path

import pytest

from hybridpos.cli import main


def _run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str]:
    code = main(list(argv))
    return code, capsys.readouterr().err


def test_unknown_program_path(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    code, err = _run(capsys, "run", str(tmp_path / "nope.ngc"), "--no-bag")
    assert code == 2
    assert "nope.ngc: no such program file" in err and "Traceback" not in err


def test_invalid_scenario(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    scenario = tmp_path / "bad.yaml"
    scenario.write_text("timing:\n  control_period_s: -1\n")
    code, err = _run(capsys, "run", "ros2_ws/programs/corner_r5.ngc", "--no-bag", "--scenario", str(scenario))
    assert code == 2
    assert "'timing.control_period_s' = -1 is out of range" in err


def test_invalid_program(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    program = tmp_path / "bad.ngc"
    program.write_text("G21 G90\nG1 X10 Y0\n")
    code, err = _run(capsys, "run", str(program), "--engine", "batch", "--no-bag")
    assert code == 2
    assert "bad.ngc:2:" in err and "without F" in err


def test_unreadable_bag(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    bag = tmp_path / "junk.mcap"
    bag.write_bytes(b"this is not an mcap file")
    for command in ("inspect", "score"):
        code, err = _run(capsys, command, str(bag))
        assert code == 2, command
        assert "junk.mcap" in err and "Traceback" not in err


@pytest.mark.parametrize(("args", "message"), [
    (["--engine", "batch", "--foxglove"], "--foxglove serves the running ROS graph"),
    (["--foxglove", "70000"], "--foxglove 70000: not a TCP port"),
])
def test_the_live_view_needs_the_ros_graph_and_a_port(capsys: pytest.CaptureFixture[str], args: list[str],
                                                      message: str) -> None:
    code, err = _run(capsys, "run", "ros2_ws/programs/corner_r5.ngc", "--no-bag", *args)
    assert code == 2 and message in err and "Traceback" not in err


@pytest.mark.parametrize(("args", "message"), [
    (["--namespace", "1st"], "--namespace '1st': not a ROS namespace"),
    (["--namespace", "m1//a"], "--namespace 'm1//a': not a ROS namespace"),
    (["--engine", "batch", "--namespace", "m1"], "--namespace: for the ROS graph's nodes"),
    (["--engine", "batch", "--ros-args", "-p", "x:=1"], "--ros-args: for the ROS graph's nodes"),
    (["--params-file", "no_such.yaml"], "--params-file no_such.yaml: no such file"),
    (["--domain-id", "300"], "--domain-id 300: a ROS domain id is 0-232"),
])
def test_ros_pass_through_options_are_checked_before_the_run(capsys: pytest.CaptureFixture[str], args: list[str],
                                                             message: str) -> None:
    code, err = _run(capsys, "run", "ros2_ws/programs/corner_r5.ngc", "--no-bag", *args)
    assert code == 2 and message in err and "Traceback" not in err
