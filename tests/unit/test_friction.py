"""Stribeck friction (seed Eq. (4), Table 2) reproduces Table 1, in the formula and in the MuJoCo plant."""

import numpy as np
import pytest

from hybridpos.config import load_config
from sim_node.friction import StribeckDrop, stribeck_force_n
from sim_node.friction_measure import M_MIN, breakaway_ramp, drive_force_at_constant_speed_n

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


@pytest.mark.parametrize(("v_m_min", "force_n"), TABLE_1)
def test_plant_drive_force_at_constant_speed_matches_table_1(v_m_min: float, force_n: float) -> None:
    assert drive_force_at_constant_speed_n(v_m_min * M_MIN) == pytest.approx(force_n, rel=5e-3)


def test_breakaway_in_slow_force_ramp_is_table_1_zero_row() -> None:
    """Drives off, motor force ramped at 200 N/s: the largest friction force before sliding is F_S = 650 N."""
    ramp = breakaway_ramp(load_config(overrides={"plant": {"structure": "rigid"}}))
    assert ramp.breakaway_force_n == pytest.approx(650.0, rel=5e-3)
    assert max(ramp.speed_m_s[:4000]) < 1e-4  # below 630 N the axis creeps (regularisation) at < 0.1 mm/s
    assert ramp.speed_m_s[-1] > 0.01  # above F_S it slides away
