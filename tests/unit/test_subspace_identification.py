"""PO-MOESP identifies the two-mass drive (known A, B, C) from noisy data."""

import numpy as np
import pytest

from compensator_node.subspace import Moesp, nrmse_fit_percent
from compensator_node.synthetic import two_mass_drive

TRUE = two_mass_drive().model
BAND_HZ = np.array([2.0, 5.0, 10.0, 14.2, 20.0, 50.4, 80.0, 150.0])


def _data(samples: int = 6000, noise: float = 0.01) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Random ±1 mm position steps held 10 cycles; output noise `noise` × the output's std."""
    rng = np.random.default_rng(1)
    u = np.repeat(rng.choice([-1e-3, 1e-3], size=samples // 10), 10)[:, None]
    y = TRUE.simulate(u)
    return u, y, y + rng.normal(0.0, 1.0, y.shape) * y.std(axis=0) * noise


@pytest.fixture(scope="module")
def moesp() -> Moesp:
    u, _, y = _data()
    return Moesp(u, y, block_rows=20)


def test_singular_values_show_order_four(moesp: Moesp) -> None:
    sv = moesp.singular_values
    assert moesp.suggested_order(max_order=10) == 4
    assert sv[3] / sv[4] > 100.0


def test_identified_modes_match_the_true_frequencies(moesp: Moesp) -> None:
    model = moesp.model(4, TRUE.period_s, TRUE.input_names, TRUE.output_names)
    assert model.natural_frequencies_hz() == pytest.approx(TRUE.natural_frequencies_hz(), rel=2e-4)


def test_identified_frequency_response_matches_within_half_a_percent_of_its_peak(moesp: Moesp) -> None:
    model = moesp.model(4, TRUE.period_s, TRUE.input_names, TRUE.output_names)
    g_true, g_id = TRUE.frequency_response(BAND_HZ), model.frequency_response(BAND_HZ)
    peak = np.abs(g_true).max(axis=0)
    assert np.all(np.abs(g_id - g_true) / peak < 5e-3)


def test_fit_on_a_different_signal_exceeds_99_percent(moesp: Moesp) -> None:
    model = moesp.model(4, TRUE.period_s, TRUE.input_names, TRUE.output_names)
    t = np.arange(4000) * TRUE.period_s
    u = (1e-3 * np.sin(2 * np.pi * (2.0 + 20.0 * t) * t))[:, None]  # chirp 2 → 162 Hz
    assert np.all(nrmse_fit_percent(TRUE.simulate(u), model.simulate(u)) > 99.0)


def test_too_few_samples_for_the_block_rows_is_refused() -> None:
    u, y, _ = _data(samples=100)
    with pytest.raises(ValueError, match="too few"):
        Moesp(u, y, block_rows=20)


def test_nrmse_fit_is_100_for_a_perfect_predictor_and_100_minus_the_relative_error_for_a_scaled_one() -> None:
    """ŷ = ȳ + s (y − ȳ) misses by (1 − s)(y − ȳ): NRMSE |1 − s|, fit 100 (1 − |1 − s|), whatever the mean."""
    t = np.arange(2000) * 1e-3
    y = np.column_stack([np.sin(2 * np.pi * 5 * t), 0.3 + np.cos(2 * np.pi * 11 * t) + 0.1 * t])
    assert nrmse_fit_percent(y, y) == pytest.approx([100.0, 100.0], abs=1e-12)
    for s, fit in ((0.8, 80.0), (1.25, 75.0), (0.0, 0.0)):
        assert nrmse_fit_percent(y, y.mean(axis=0) + s * (y - y.mean(axis=0))) == pytest.approx([fit, fit], abs=1e-9)
    # a plain scale s·y also scales the mean: NRMSE |1 − s| ‖y‖ / ‖y − ȳ‖ (1 for the zero-mean sine)
    ratio = np.linalg.norm(y, axis=0) / np.linalg.norm(y - y.mean(axis=0), axis=0)
    assert nrmse_fit_percent(y, 0.9 * y) == pytest.approx(100.0 * (1.0 - 0.1 * ratio), abs=1e-9)
    assert ratio[0] == pytest.approx(1.0, abs=1e-9) and ratio[1] > 1.05
