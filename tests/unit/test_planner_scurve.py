"""S-curve ramps: closed forms checked against ruckig (time-optimal jerk-limited profiles) and the limits."""

from __future__ import annotations

import pytest
import ruckig

from trajectory_node import scurve

A, J = 20.0, 2000.0


def _ruckig_duration(*, v0: float, v1: float, distance: float | None, vmax: float) -> float:
    inp = ruckig.InputParameter(1)
    inp.current_position, inp.current_velocity, inp.current_acceleration = [0.0], [v0], [0.0]
    inp.target_velocity, inp.target_acceleration = [v1], [0.0]
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [vmax], [A], [J]
    if distance is None:
        inp.control_interface = ruckig.ControlInterface.Velocity
    else:
        inp.target_position = [distance]
    traj = ruckig.Trajectory(1)
    assert ruckig.Ruckig(1).calculate(inp, traj) == ruckig.Result.Working
    return traj.duration


@pytest.mark.parametrize("v0, v1", [(0.0, 0.35), (0.0, 50 / 60), (0.35, 0.05), (0.1, 0.15), (0.8, 0.0)])
def test_speed_change_is_as_fast_as_ruckig(v0: float, v1: float) -> None:
    expected = _ruckig_duration(v0=v0, v1=v1, distance=None, vmax=10.0)
    assert scurve.ramp_duration(v0, v1, A, J) == pytest.approx(expected, rel=1e-9, abs=1e-12)


@pytest.mark.parametrize("length_m, vmax", [(0.2, 0.35), (0.01, 0.35), (0.002, 0.35), (0.15, 50 / 60), (1e-5, 1.0)])
def test_rest_to_rest_profile_takes_ruckigs_time(length_m: float, vmax: float) -> None:
    u = scurve.peak_speed(0.0, 0.0, length_m, vmax, A, J)
    ramp = scurve.ramp_duration(0.0, u, A, J)
    cruise = (length_m - 2 * scurve.ramp_distance(0.0, u, A, J)) / u
    assert cruise >= -1e-12
    expected = _ruckig_duration(v0=0.0, v1=0.0, distance=length_m, vmax=vmax)
    assert 2 * ramp + cruise == pytest.approx(expected, rel=1e-7)


def _integrate(v0: float, phases: list[tuple[float, float]]) -> tuple[float, float, float, float]:
    s, v, a, peak = 0.0, v0, 0.0, 0.0
    for d, j in phases:
        s += d * (v + d * (a / 2 + d * j / 6))
        v += d * (a + d * j / 2)
        a += d * j
        peak = max(peak, abs(a))
    return s, v, a, peak


@pytest.mark.parametrize("v0, v1", [(0.0, 0.35), (0.35, 0.0), (0.2, 0.21), (0.0, 1.0)])
def test_phases_reach_the_target_speed_at_zero_acceleration_within_the_limits(v0: float, v1: float) -> None:
    phases = scurve.ramp_phases(v0, v1, A, J)
    s, v, a, peak = _integrate(v0, phases)
    assert v == pytest.approx(v1, abs=1e-12) and a == pytest.approx(0.0, abs=1e-9)
    assert peak <= A * (1 + 1e-12)
    assert all(abs(j) in (0.0, J) for _, j in phases)
    assert s == pytest.approx(scurve.ramp_distance(v0, v1, A, J), rel=1e-12)


@pytest.mark.parametrize("w, length_m", [(0.0, 1e-4), (0.0, 0.05), (0.3, 1e-3), (0.3, 0.2), (2.0, 1e-6)])
def test_reach_speed_inverts_the_ramp_distance(w: float, length_m: float) -> None:
    u = scurve.reach_speed(w, length_m, A, J)
    assert scurve.ramp_distance(w, u, A, J) == pytest.approx(length_m, rel=1e-9)


def test_peak_speed_with_unequal_boundary_speeds_uses_the_whole_length() -> None:
    u = scurve.peak_speed(0.1, 0.3, 0.01, 1.0, A, J)
    total = scurve.ramp_distance(0.1, u, A, J) + scurve.ramp_distance(u, 0.3, A, J)
    assert total == pytest.approx(0.01, rel=1e-9) and u > 0.3
    assert scurve.peak_speed(0.1, 0.3, 10.0, 1.0, A, J) == 1.0
