"""Stribeck friction (seed Eq. (4), Table 2) reproduces Table 1, in the formula and in the MuJoCo plant."""

import mujoco
import numpy as np
import pytest

from hybridpos.config import load_config
from hybridpos.pva import Pva, PvaSegment
from sim_node.friction import StribeckDrop, stribeck_force_n
from sim_node.mjcf import GantryModel
from sim_node.plant import Plant

M_MIN = 1.0 / 60.0
TABLE_1 = [(13.0, 567.6), (32.5, 698.2), (65.0, 1019.4)]  # m/min -> N (seed Table 1)


def test_eq4_with_table_2_reproduces_table_1() -> None:
    f = load_config().plant.friction.x
    for v_m_min, force_n in TABLE_1:
        assert stribeck_force_n(v_m_min * M_MIN, f) == pytest.approx(force_n, rel=5e-3)
        assert stribeck_force_n(-v_m_min * M_MIN, f) == pytest.approx(-force_n, rel=5e-3)
    assert float(stribeck_force_n(1e-9, f)) == pytest.approx(650.0, rel=1e-4)  # the limit v -> 0+


def test_split_parts_sum_to_eq4() -> None:
    f = load_config().plant.friction.y
    v = np.array([-1.0, -0.1637, -1e-3, 0.0, 2e-4, 0.05, 0.8])
    coulomb_viscous = f.static_n * np.sign(v) + f.viscous_n_s_m * v
    drop = StribeckDrop((f,) * len(v)).force_n(v)
    np.testing.assert_allclose(coulomb_viscous - drop, stribeck_force_n(v, f), rtol=1e-12, atol=1e-9)
    assert StribeckDrop((f,) * len(v)).forces_n(v.tolist()) == pytest.approx(drop.tolist(), rel=1e-12)


def _cruise(speed_m_s: float, t_s: float, ramp_s: float) -> Pva:
    """Smooth start (cubic velocity ramp over ramp_s) to a constant speed along +x from the start at x = 0."""
    u = min(t_s / ramp_s, 1.0)
    if u < 1.0:
        p = speed_m_s * ramp_s * (u**3 - u**4 / 2)
        v, a = speed_m_s * (3 * u**2 - 2 * u**3), speed_m_s / ramp_s * (6 * u - 6 * u**2)
    else:
        p, v, a = speed_m_s * (ramp_s / 2 + t_s - ramp_s), speed_m_s, 0.0
    return Pva(np.array([p, 0.0, 0.0]), np.array([v, 0.0, 0.0]), np.array([a, 0.0, 0.0]))


@pytest.mark.parametrize(("v_m_min", "force_n"), TABLE_1)
def test_plant_drive_force_at_constant_speed_matches_table_1(v_m_min: float, force_n: float) -> None:
    # rigid structure: the guide friction is the same, and no lightly damped bridge mode has to ring out
    plant = Plant(load_config(overrides={"plant": {"structure": "rigid"}, "sensors": {"noise_enabled": False}}))
    speed, period = v_m_min * M_MIN, 1e-3
    forces = []
    for k in range(300):
        plant.step(
            PvaSegment(
                k * 1_000_000, period, _cruise(speed, k * period, 0.1), _cruise(speed, (k + 1) * period, 0.1)
            )
        )
        if k >= 200:  # 100 ms after the ramp: loops settled
            forces.append(plant.drives.current_a[0] * plant.config.plant.drives.x.motor_constant_n_a)
    assert np.mean(forces) == pytest.approx(force_n, rel=5e-3)


def test_breakaway_in_slow_force_ramp_is_table_1_zero_row() -> None:
    """Drives off, motor force ramped at 200 N/s: the largest friction force before sliding is F_S = 650 N."""
    config = load_config(overrides={"plant": {"structure": "rigid"}})
    gantry = GantryModel(config.plant, 1e-4)
    model, data = gantry.model, gantry.data
    drop = StribeckDrop(config.plant.friction.axes())
    km, dof = config.plant.drives.x.motor_constant_n_a, int(gantry.drive_dof[0])
    friction, speed = [], []
    for i in range(10_000):
        data.ctrl[0] = (550.0 + 200.0 * i * 1e-4) / km
        data.qfrc_applied[gantry.drive_dof] = drop.forces_n(data.qvel[gantry.drive_dof].tolist())
        mujoco.mj_step(model, data)
        friction.append(-(data.qfrc_constraint[dof] + data.qfrc_passive[dof] + data.qfrc_applied[dof]))
        speed.append(data.qvel[dof])
    assert max(friction) == pytest.approx(650.0, rel=5e-3)
    assert max(speed[:4000]) < 1e-4  # below 630 N the axis creeps (regularisation) at < 0.1 mm/s
    assert speed[-1] > 0.01  # above F_S it slides away
