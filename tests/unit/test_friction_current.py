"""The friction current of kalman_current and of identification: zero below one scale count per cycle, where
Eq. (4)'s sign(v) of a round-off velocity (~1e-19 m/s on a z axis at rest) put ±F_S / K_M into the residual and
the focus shifter followed it (kalman_current on the reference machine: 44.75 µm focus error on the mousehole,
62.85 µm on corner r5, while z stands still)."""

from __future__ import annotations

import numpy as np

from compensator_node.strategy import StrategySettings
from compensator_node.stribeck_fit import StribeckParams, friction_current_a, standstill_speed_m_s, stribeck_force_n
from hybridpos.config import PROGRAM_DIR, load_config
from hybridpos.engine import run
from hybridpos.model_cache import ensure_models
from hybridpos.scoring import score_recording

TABLE_2 = StribeckParams(650.0, 360.2932, 0.1637, 1.0555, 608.2003)  # the paper's Table 2 (x)


def test_below_one_scale_count_per_cycle_the_friction_current_is_zero() -> None:
    still = standstill_speed_m_s(1e-8, 1e-3)
    assert still == 1e-5
    v = np.array([0.0, 1e-19, -1e-19, -0.99e-5, 1e-5, -2e-5, 0.3])
    got = friction_current_a(v, TABLE_2, 250.0, still)
    np.testing.assert_array_equal(got[:4], 0.0)
    np.testing.assert_array_equal(got[4:], stribeck_force_n(v[4:], TABLE_2) / 250.0)
    assert float(friction_current_a(1e-19, TABLE_2, 250.0, 0.0)) == 650.0 / 250.0  # what sign(v) alone gave


def test_kalman_current_keeps_the_focus_where_z_stands_still() -> None:
    config = load_config()
    ensure_models(config, "kalman_current")
    score = score_recording(run(PROGRAM_DIR / "corner_r5.ngc", StrategySettings("kalman_current"), config).recording)
    assert score.focus.max_m < 1e-6  # measured 0.14 µm (62.85 µm before)
    assert score.contour.max_m < 90e-6  # measured 83.0 µm (89.0 before)
