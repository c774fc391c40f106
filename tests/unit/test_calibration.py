"""Calibration (hybridpos.calibration): the reference machine shows the paper's uncompensated 2.5 mm within
calibrate()'s own tolerance, and calibrate() converges to a target on a short program."""

import pytest

from hybridpos.calibration import TARGET_ERROR_M, calibrate, uncompensated_error_m
from hybridpos.config import PROGRAM_DIR, load_config
from hybridpos.errors import RunFailed

REL_TOL = 0.02  # calibrate()'s default tolerance, the one the reference machine was calibrated to
CORNER = PROGRAM_DIR / "corner_r5.ngc"  # 1 s of motion instead of the mousehole's 2.6 s
QUIET = {"sensors": {"noise_enabled": False}}


def test_calibrated_mousehole_error_is_the_papers_and_independent_of_the_physics_period() -> None:
    """Uncompensated mousehole at 21 m/min: 2.5 mm ± 2 % (seed §2.5; README: 2.47 mm); halving Δt changes it
    by < 2 %."""
    error = uncompensated_error_m(load_config())
    error_half = uncompensated_error_m(load_config(overrides={"timing": {"physics_period_s": 5e-5}}))
    assert error == pytest.approx(TARGET_ERROR_M, rel=REL_TOL)
    assert f"{error * 1e3:.2f} mm" == "2.47 mm"  # the README's figure, to its digits
    assert error_half == pytest.approx(error, rel=0.02)


def test_calibrate_reaches_its_target_within_its_tolerance_on_a_short_program() -> None:
    """On the r5 corner the reference bridge (23.318 Hz) gives 2.71 mm; 2.2 mm needs a stiffer bridge (measured:
    3 runs, 25.09 Hz)."""
    config = load_config(overrides=QUIET)
    bridge = config.plant.bridge
    result = calibrate(config, target_m=2.2e-3, program=CORNER)
    assert result.error_m == pytest.approx(2.2e-3, rel=REL_TOL)
    assert result.history[0][0] == bridge.horizontal.frequency_hz and result.history[0][1] > 2.2e-3 * (1 + REL_TOL)
    assert result.history[-1] == (result.horizontal_hz, result.error_m)  # the frequency that gave the error
    assert result.horizontal_hz > bridge.horizontal.frequency_hz and len(result.history) <= 5
    assert result.vertical_hz / result.horizontal_hz == pytest.approx(
        bridge.vertical.frequency_hz / bridge.horizontal.frequency_hz, rel=1e-12)


def test_calibrate_that_cannot_reach_its_target_fails_with_every_run_listed() -> None:
    with pytest.raises(RunFailed, match=r"did not reach 0.1 mm ± 2% in 1 runs: 23.318 Hz -> 2.708 mm"):
        calibrate(load_config(overrides=QUIET), target_m=0.1e-3, max_runs=1, program=CORNER)
