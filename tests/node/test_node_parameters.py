"""Node parameters are checked before rclpy sees them: the same message as the CLI, one line, exit 2."""

from __future__ import annotations

import subprocess

import pytest
from rclpy.parameter import Parameter

from compensator_node.node import CompensatorNode
from hybridpos.errors import BadInputError
from hybridpos.launcher import DomainLease, console_script, private_environment
from scanner_node.node import ScannerNode


@pytest.mark.parametrize(("value", "message"), [
    (0.005, "'cutoff_frequency_hz' = 0.005 is out of range [0.01, ∞] Hz"),
    (600.0, "'cutoff_frequency_hz' = 600 is out of range [0.01, 500) Hz"),
    ("fast", "'cutoff_frequency_hz' must be a number, got 'fast'"),
])
def test_the_compensator_refuses_a_cutoff_with_the_settings_message(ros_context: object, value: object,
                                                                      message: str) -> None:
    with pytest.raises(BadInputError) as err:
        CompensatorNode(context=ros_context, parameter_overrides=[
            Parameter("strategy", value="frequency_split"), Parameter("cutoff_frequency_hz", value=value)])
    assert message in str(err.value)


def test_an_integer_is_accepted_for_a_float_parameter(ros_context: object) -> None:
    node = CompensatorNode(context=ros_context, parameter_overrides=[
        Parameter("strategy", value="frequency_split"), Parameter("cutoff_frequency_hz", value=5),
        Parameter("stop_time_s", value=8)])
    assert node.settings.cutoff_frequency_hz == 5.0 and node.last_cycle == 8000
    assert node.get_parameter("cutoff_frequency_hz").value == 5.0
    node.destroy_node()


def test_a_bad_common_parameter_names_itself(ros_context: object) -> None:
    with pytest.raises(BadInputError, match=r"parameter 'extra_subscribers' = 99 is out of range \[0, 16\]"):
        ScannerNode(context=ros_context, parameter_overrides=[Parameter("extra_subscribers", value=99)])


def test_a_node_by_hand_answers_a_bad_value_with_one_line_and_exit_2() -> None:
    lease = DomainLease()
    try:
        done = subprocess.run([console_script("compensator_node"), "--ros-args", "-p", "strategy:=frequency_split",
                               "-p", "cutoff_frequency_hz:=0.005"], env=private_environment(lease.domain_id),
                              capture_output=True, text=True, timeout=60)
    finally:
        lease.release()
    assert done.returncode == 2
    assert done.stderr.strip() == ("compensator_node: error: parameter 'cutoff_frequency_hz' = 0.005 is out of range "
                                   "[0.01, ∞] Hz")


def test_only_the_live_settings_can_be_set_at_run_time(ros_context: object) -> None:
    """A live setting is accepted (an integer for a float too) and waits for the next cycle; every other
    parameter is read-only."""
    node = CompensatorNode(context=ros_context, parameter_overrides=[Parameter("strategy", value="frequency_split")])
    (live,) = node.set_parameters([Parameter("cutoff_frequency_hz", value=5)])
    assert live.successful and node.get_parameter("cutoff_frequency_hz").value == 5.0
    assert node.settings.cutoff_frequency_hz == 3.0  # until the next cycle boundary
    for name, value in (("strategy", "none"), ("stop_time_s", 1.0), ("config_file", "x.yaml")):
        (result,) = node.set_parameters([Parameter(name, value=value)])
        assert not result.successful and "read-only" in result.reason
    node.destroy_node()


@pytest.mark.parametrize(("name", "value", "message"), [
    ("cutoff_frequency_hz", 600.0, "'cutoff_frequency_hz' = 600 is out of range [0.01, 500) Hz"),
    ("kalman_acc_input_std_m_s2", 5.0, "'kalman_acc_input_std_m_s2' = 5.0 is out of range [1e-07, 1] m/s²"),
    ("filter_order", 3, "'filter_order' = 3 is out of range [1, 2]"),
])
def test_a_live_value_beyond_its_declared_range_is_refused_in_the_settings_words(
        ros_context: object, name: str, value: object, message: str) -> None:
    """rclpy alone would answer with its own descriptor wording before any callback runs."""
    node = CompensatorNode(context=ros_context, parameter_overrides=[Parameter("strategy", value="frequency_split")])
    (single,) = node.set_parameters([Parameter(name, value=value)])
    atomic = node.set_parameters_atomically([Parameter("max_hold_cycles", value=7), Parameter(name, value=value)])
    for result in (single, atomic):
        assert not result.successful and message in result.reason, result.reason
    assert node.get_parameter("max_hold_cycles").value == 5  # nothing of a refused set is taken
    (accepted,) = node.set_parameters([Parameter("kalman_acc_input_std_m_s2", value=1e-3)])
    assert accepted.successful and node.get_parameter("kalman_acc_input_std_m_s2").value == 1e-3
    node.destroy_node()
