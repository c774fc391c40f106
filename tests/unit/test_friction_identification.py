"""Friction identification on the plant: constant-velocity runs recover Table 2 (Eq. (4)) within 2 % per axis."""

import numpy as np
import pytest

from compensator_node.identify import IdentificationSettings
from compensator_node.stribeck_fit import StribeckParams
from hybridpos.config import load_config
from hybridpos.identification import Driver, _friction_pass, _friction_runs

TABLE_2 = StribeckParams(650.0, 360.2932, 0.1637, 1.0555, 608.2003)
SETTINGS = IdentificationSettings()


def test_a_friction_pass_fits_the_travel_and_its_pairs_add_up_to_the_hold() -> None:
    usable_m, a = 0.208, 20.0  # z: 0.8 of the travel inside the margins
    acceleration, hold, pairs = _friction_pass(0.8, usable_m, a, SETTINGS)
    ramp_s = 1.875 * 0.8 / acceleration
    assert ramp_s == pytest.approx(SETTINGS.friction_ramp_s)  # the shortest ramp, not the acceleration cap
    assert 0.8 * (ramp_s + hold) <= usable_m + 1e-12
    assert hold * pairs == pytest.approx(SETTINGS.friction_hold_s) and pairs == 3
    assert _friction_pass(0.01, usable_m, a, SETTINGS)[2] == 1  # slow: one pair holds it all
    assert _friction_pass(1.0, usable_m, a, SETTINGS) is None  # not even friction_min_pass_s fits


def _recovered(axis: int) -> np.ndarray:
    from sim_node.plant import Plant

    config = load_config()  # sensor noise on (the configured seed), flexible structure: as `identify` runs
    drive = config.plant.drives.axes()[axis]
    a_max = SETTINGS.current_fraction * (drive.motor_constant_n_a * drive.current_limit_a - 650.0)
    a_max /= config.plant.axis_masses_kg()[axis]
    low, high = config.travel.bounds()[axis]
    fitted = _friction_runs(Driver(Plant(config), config.timing.control_period_s), axis,
                            low + SETTINGS.travel_margin_m, high - SETTINGS.travel_margin_m,
                            drive.motor_constant_n_a, 650.0, min(a_max, SETTINGS.friction_acceleration_m_s2),
                            SETTINGS)
    return fitted.as_array() / TABLE_2.as_array() - 1.0


def test_friction_runs_on_z_recover_table_2_within_2_percent() -> None:
    # z has the shortest travel (top speed 0.83 m/s, three passes there): measured worst 0.40 % (δ)
    assert np.abs(_recovered(2)).max() < 0.02


@pytest.mark.slow
@pytest.mark.parametrize("axis", [0, 1])
def test_friction_runs_on_x_and_y_recover_table_2_within_2_percent(axis: int) -> None:
    # measured worst: x 1.05 % (δ; the heavy axis rings most), y 0.17 %
    assert np.abs(_recovered(axis)).max() < 0.02
