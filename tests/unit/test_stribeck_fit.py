"""Stribeck curve of Eq. (4) and its fit by differential evolution from constant-velocity friction forces."""

import numpy as np
import pytest

from compensator_node.stribeck_fit import StribeckParams, fit_stribeck, stribeck_force_n

TABLE_2 = StribeckParams(650.0, 360.2932, 0.1637, 1.0555, 608.2003)
SPEEDS_M_S = np.geomspace(0.002, 1.0, 20)


@pytest.mark.parametrize(("speed_m_min", "force_n"), [(13.0, 567.6), (32.5, 698.2), (65.0, 1019.4)])
def test_formula_reproduces_table_1(speed_m_min: float, force_n: float) -> None:
    assert float(stribeck_force_n(speed_m_min / 60.0, TABLE_2)) == pytest.approx(force_n, abs=0.05)


def test_breakaway_is_the_limit_at_zero_speed_and_the_curve_is_odd() -> None:
    assert float(stribeck_force_n(1e-9, TABLE_2)) == pytest.approx(650.0, abs=1e-3)
    assert float(stribeck_force_n(0.0, TABLE_2)) == 0.0
    assert float(stribeck_force_n(-0.3, TABLE_2)) == -float(stribeck_force_n(0.3, TABLE_2))


@pytest.mark.parametrize("relative_noise", [0.0, 5e-4])
def test_fit_recovers_table_2_within_2_percent(relative_noise: float) -> None:
    rng = np.random.default_rng(3)
    force = stribeck_force_n(SPEEDS_M_S, TABLE_2) * (1.0 + rng.normal(0.0, relative_noise, SPEEDS_M_S.size))
    fitted = fit_stribeck(SPEEDS_M_S, force, max_force_n=2000.0, max_speed_m_s=2.0)
    assert np.abs(fitted.as_array() / TABLE_2.as_array() - 1.0).max() < 0.02


def test_fit_refuses_non_positive_data() -> None:
    with pytest.raises(ValueError, match="positive"):
        fit_stribeck(np.array([-0.1, 0.2]), np.array([500.0, 600.0]), 2000.0, 2.0)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_fit_on_the_z_axis_speed_range_finds_the_drop_from_any_seed(seed: int) -> None:
    # z's travel limits the friction runs to 0.003 … 0.83 m/s; with F_k free up to the force bound the search
    # ended at F_k = 2600 N, δ = 3, σ = 0 here
    speeds = np.geomspace(0.003, 0.83, 10)
    fitted = fit_stribeck(speeds, stribeck_force_n(speeds, TABLE_2), max_force_n=2600.0, max_speed_m_s=1.66,
                          seed=seed)
    assert np.abs(fitted.as_array() / TABLE_2.as_array() - 1.0).max() < 1e-3
