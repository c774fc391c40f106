"""Identification excitation: consistent PVA samples, velocity keeps its sign, peak acceleration as asked."""

import numpy as np
import pytest

from compensator_node.excitation import axis_excitation, constant_velocity_run, step_height_for, step_times

T = 1e-3


def _profile(seed: int | None = 1, rise_s: float = 0.006, peak_m_s2: float = 30.0):
    step = step_height_for(peak_m_s2, rise_s)
    return axis_excitation(T, -1.0, 0.25, step, rise_s, 0.3, 0.3, 2.0, (0.02, 0.15), seed)


@pytest.mark.parametrize("seed", [1, None])
def test_samples_are_consistent_derivatives(seed: int | None) -> None:
    """p_k+1 − p_k = T (v_k + v_k+1)/2 + T² (a_k − a_k+1)/12 up to O(T⁴ jerk jumps)."""
    prof = _profile(seed, rise_s=0.03, peak_m_s2=5.0)
    p, v, a = prof.p_m, prof.v_m_s, prof.a_m_s2
    hermite = T * (v[1:] + v[:-1]) / 2 + T * T * (a[:-1] - a[1:]) / 12
    assert np.abs(np.diff(p) - hermite).max() < 1e-7  # steps of 0.8 mm
    jerk = np.abs(np.diff(a)).max() / T  # the smoothstep's jerk jumps at its ends bound the trapezoid error
    assert np.abs(np.diff(v) - T * (a[1:] + a[:-1]) / 2).max() < T * T * jerk / 4


def test_velocity_keeps_its_sign_and_peak_acceleration_is_as_asked() -> None:
    prof = _profile()
    moving = prof.v_m_s[prof.excitation]
    assert moving.min() > 0.0
    assert np.abs(prof.a_m_s2[prof.excitation]).max() == pytest.approx(30.0, rel=1e-3)


def test_profile_starts_and_ends_at_rest() -> None:
    prof = _profile()
    for i in (0, -1):
        assert prof.v_m_s[i] == 0.0 and prof.a_m_s2[i] == 0.0
    assert prof.p_m[0] == -1.0


def test_prbs_dwell_times_are_random_within_bounds_and_validation_dwell_is_equal() -> None:
    random = np.diff(step_times(5.0, (0.02, 0.15), seed=3))
    equal = np.diff(step_times(5.0, (0.02, 0.15), seed=None))
    assert random.min() >= 0.02 and random.max() <= 0.15 and random.std() > 0.02
    assert np.allclose(equal, 0.085)


def test_steps_that_would_reverse_the_velocity_are_refused() -> None:
    with pytest.raises(ValueError, match="reverse"):
        axis_excitation(T, 0.0, 0.01, 1e-3, 0.006, 0.3, 0.3, 1.0, (0.02, 0.15), 1)


def test_constant_velocity_run_holds_the_speed() -> None:
    prof = constant_velocity_run(T, 0.5, -0.2, 4.0, 0.25, 0.05)
    assert np.allclose(prof.v_m_s[prof.excitation], -0.2)
    assert np.abs(prof.a_m_s2).max() == pytest.approx(4.0, rel=1e-2)
