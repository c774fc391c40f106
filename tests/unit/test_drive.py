"""Cascade drives: a small step on each axis of the rigid machine (friction and feed-forward off) matches the
linear closed loop of a rigid axis with the same gains (overshoot, 2 % settling time within 5 %).

Two references: the continuous loop, which the plant converges to as the physics period shrinks (X
overshoot −5.2 % off at 1e-4 s, −0.5 % at 1e-5 s: first order in Δt, from MuJoCo's semi-implicit Euler),
checked at 1e-5 s; and at the default period the sampled-data loop (controller once per step, the current
loop's mean force held over the step, the rigid mass stepped v += a Δt, p += v Δt as MuJoCo's Euler does).
"""

import math

import numpy as np
import pytest
from scipy import signal

from hybridpos.config import AxisDrive, load_config
from hybridpos.pva import Pva, PvaSegment
from sim_node.plant import Plant

STEP_M = 10e-6
N_CYCLES = 300
NO_FRICTION = {"static_n": 0.0, "kinetic_n": 0.0, "viscous_n_s_m": 0.0}
NO_FEEDFORWARD = {"velocity_feedforward": 0.0, "acceleration_feedforward": 0.0}


def _overshoot_and_settling(t_s: np.ndarray, p_m: np.ndarray) -> tuple[float, float]:
    error = np.abs(p_m - STEP_M)
    outside = np.nonzero(error > 0.02 * STEP_M)[0]
    return (p_m.max() - STEP_M) / STEP_M, float(t_s[outside[-1] + 1])


def _rigid_axis_closed_loop(d: AxisDrive, mass_kg: float) -> signal.StateSpace:
    """States p, v, I (N), i (A); input p*: the cascade of sim_node.drives in continuous time."""
    kv, kvp, km = d.position_gain_1_s, d.velocity_gain_n_s_m, d.motor_constant_n_a
    wc, ki = 2 * math.pi * d.current_bandwidth_hz, kvp / d.integral_time_s
    a = np.array(
        [
            [0.0, 1.0, 0.0, 0.0],
            [0.0, 0.0, 0.0, km / mass_kg],
            [-ki * kv, -ki, 0.0, 0.0],
            [-wc * kvp * kv / km, -wc * kvp / km, wc / km, -wc],
        ]
    )
    b = np.array([[0.0], [0.0], [ki * kv], [wc * kvp * kv / km]])
    return signal.StateSpace(a, b, np.array([[1.0, 0.0, 0.0, 0.0]]), np.zeros((1, 1)))


def _sampled_rigid_axis(d: AxisDrive, mass_kg: float, dt_s: float, target_m: np.ndarray) -> np.ndarray:
    """The digital loop: per step e_v, I and i_ref from (p, v) at the step start; the current loop's mean
    force over the step drives the rigid mass (semi-implicit Euler). target_m: p* at every step start."""
    kv, kvp, km = d.position_gain_1_s, d.velocity_gain_n_s_m, d.motor_constant_n_a
    wdt = 2 * math.pi * d.current_bandwidth_hz * dt_s
    end, mean = 1 - math.exp(-wdt), 1 - (1 - math.exp(-wdt)) / wdt
    p = v = integral = current = 0.0
    out = []
    for p_star in target_m:
        e_v = kv * (p_star - p) - v
        integral += kvp / d.integral_time_s * e_v * dt_s
        i_ref = (kvp * e_v + integral) / km
        force = km * (current + mean * (i_ref - current))
        current += end * (i_ref - current)
        v += force / mass_kg * dt_s
        p += v * dt_s
        out.append(p)
    return np.array(out)


def _quintic_step(t_s: np.ndarray, period_s: float) -> np.ndarray:
    u = np.clip(t_s / period_s, 0.0, 1.0)
    return STEP_M * (10 * u**3 - 15 * u**4 + 6 * u**5)


def _plant_step_response(axis: int, physics_period_s: float) -> tuple[np.ndarray, np.ndarray, object]:
    base = load_config().plant
    # position loop at half the velocity loop's bandwidth K_vp/m: a well-damped step with a few % overshoot
    drives = {
        a: {**NO_FEEDFORWARD, "position_gain_1_s": d.velocity_gain_n_s_m / m / 2}
        for a, d, m in zip("xyz", base.drives.axes(), base.axis_masses_kg())
    }
    overrides = {
        "plant": {"structure": "rigid", "friction": {a: NO_FRICTION for a in "xyz"}, "drives": drives},
        "sensors": {"noise_enabled": False},
        "timing": {"physics_period_s": physics_period_s},
    }
    config = load_config(overrides=overrides)
    plant = Plant(config)
    period = config.timing.control_period_s
    target = np.zeros(3)
    target[axis] = STEP_M
    positions = [0.0]
    for k in range(N_CYCLES):
        start = Pva.rest(np.zeros(3)) if k == 0 else Pva.rest(target)
        plant.step(PvaSegment(k * 1_000_000, period, start, Pva.rest(target)))
        positions.append(plant.data.qpos[plant.gantry.drive_qpos[axis]])
    return period * np.arange(N_CYCLES + 1), np.array(positions), config


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_small_step_matches_continuous_closed_loop_at_fine_period(axis: int) -> None:
    t_cycles, positions, config = _plant_step_response(axis, 1e-5)
    t_fine = np.arange(0.0, N_CYCLES * 1e-3, 1e-5)
    drive, mass = config.plant.drives.axes()[axis], config.plant.axis_masses_kg()[axis]
    _, p_ref, _ = signal.lsim(_rigid_axis_closed_loop(drive, mass), _quintic_step(t_fine, 1e-3), t_fine)
    overshoot, settling = _overshoot_and_settling(t_cycles, positions)
    overshoot_ref, settling_ref = _overshoot_and_settling(t_fine[::100], p_ref[::100])
    assert overshoot_ref > 0.02  # the comparison has something to compare
    assert overshoot == pytest.approx(overshoot_ref, rel=0.05)
    assert settling == pytest.approx(settling_ref, rel=0.05)


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_small_step_matches_sampled_closed_loop_at_default_period(axis: int) -> None:
    dt = load_config().timing.physics_period_s
    t_cycles, positions, config = _plant_step_response(axis, dt)
    drive, mass = config.plant.drives.axes()[axis], config.plant.axis_masses_kg()[axis]
    p_ref = _sampled_rigid_axis(drive, mass, dt, _quintic_step(dt * np.arange(N_CYCLES * 10), 1e-3))
    overshoot, settling = _overshoot_and_settling(t_cycles, positions)
    overshoot_ref, settling_ref = _overshoot_and_settling(t_cycles, np.concatenate([[0.0], p_ref[9::10]]))
    assert overshoot_ref > 0.02
    assert overshoot == pytest.approx(overshoot_ref, rel=0.05)
    assert settling == pytest.approx(settling_ref, rel=0.05)


def test_current_limit_and_integral_clamp() -> None:
    """A command far from the machine: within a few cycles the current and the integral sit at the limit."""
    config = load_config()
    plant = Plant(config)
    far = Pva(np.array([0.5, 0.5, 0.1]), np.zeros(3), np.zeros(3))
    period = config.timing.control_period_s
    for k in range(5):
        plant.step(PvaSegment(k * config.timing.control_period_ns, period, far, far))
    np.testing.assert_allclose(plant.drives.current_a, plant.drives.current_limit_a, rtol=1e-9)
    np.testing.assert_allclose(plant.drives.integral_a, plant.drives.current_limit_a, rtol=1e-12)
