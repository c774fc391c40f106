"""Adaptive Kalman strategies: the mode family, the frequency tracker, the bank against the fixed strategy."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import cont2discrete

from compensator_node import adaptive
from compensator_node.adaptive import KalmanAccAdaptive, ModeScaleTracker, bank_offsets, make_adaptive
from compensator_node.identify import dc_gain
from compensator_node.kalman_strategy import KalmanAcc
from compensator_node.mode_family import RESIDUE_EXPONENT, continuous_poles, moved_model, structural_modes
from compensator_node.registry import STRATEGY_NAMES, validate
from compensator_node.statespace import StateSpaceModel
from compensator_node.strategy import SensorFrame, SettingsError, StrategySettings
from compensator_node.synthetic import two_mass_drive
from hybridpos.config import load_config
from hybridpos.contract import GRAVITY_M_S2
from hybridpos.pva import Pva, PvaSegment

CONFIG = load_config()
T = CONFIG.timing.control_period_s


def _model(damper_n_s_m: float = 2.0e3) -> StateSpaceModel:
    """(a*, v*) → (lin, acc, err) stand-in with one lightly damped mode (two_mass_drive: ≈ 45 Hz)."""
    base = two_mass_drive(period_s=T, damper_n_s_m=damper_n_s_m).model
    meta = {"output_means": [0.0, 0.0, 0.0], "input_mean": [0.0, 0.0]}
    return StateSpaceModel(base.A, np.hstack([base.B * 1e-3, base.B * 1e-2]), base.C, np.zeros((3, 2)), T,
                           ("a_cmd", "v_cmd"), ("lin", "acc", "err"), meta)


def test_the_family_moves_the_structural_mode_and_keeps_the_rest() -> None:
    model = _model()
    (f0, z0), = structural_modes(model)
    assert 30.0 < f0 < 60.0 and z0 < 0.1
    assert moved_model(model, 1.0) is model
    moved = moved_model(model, 0.97)
    (f1, z1), = structural_modes(moved)
    assert f1 == pytest.approx(0.97 * f0, rel=1e-9) and z1 == pytest.approx(z0, rel=1e-9)
    others = [s for s in continuous_poles(model)[1] if abs(s.imag) == 0.0 or abs(s) / (2 * np.pi) > 100]
    for s in others:
        assert np.min(np.abs(continuous_poles(moved)[1] - s)) < 1e-6 * max(1.0, abs(s))
    np.testing.assert_allclose(dc_gain(moved, "v_cmd"), dc_gain(model, "v_cmd"), rtol=1e-9, atol=1e-12)
    assert moved.metadata["frequency_scale"] == 0.97


def _base_excited(frequency_hz: float, damping_ratio: float = 0.05) -> StateSpaceModel:
    """A mode carried by a commanded motion: q̈ + 2ζω q̇ + ω² q = −a*, outputs (lin = 0, acc = q̈, err = q)."""
    w = 2 * np.pi * frequency_hz
    a = np.array([[0.0, 1.0], [-w * w, -2 * damping_ratio * w]])
    b = np.array([[0.0, 0.0], [-1.0, 0.0]])
    c = np.array([[0.0, 0.0], a[1], [1.0, 0.0]])
    d = np.array([[0.0, 0.0], [-1.0, 0.0], [0.0, 0.0]])
    A, B, C, D, _ = cont2discrete((a, b, c, d), T, method="zoh")
    meta = {"output_means": [0.0, 0.0, 0.0], "input_mean": [0.0, 0.0]}
    return StateSpaceModel(A, B, C, D, T, ("a_cmd", "v_cmd"), ("lin", "acc", "err"), meta)


@pytest.mark.parametrize("scale", [0.95, 0.97, 1.03, 1.05])
def test_a_member_is_the_mode_of_a_softer_or_stiffer_structure_with_its_input_residue_rule(scale: float) -> None:
    """On a base-excited mode the member at scale f answers a motion as the mode with ω × f does, its
    displacement × f^(RESIDUE_EXPONENT + 1): the base-excited residue goes with 1/ω, the family's with
    f^RESIDUE_EXPONENT (mode_family: what the reference machine's coupled mode measured)."""
    frequencies_hz = np.array([3.0, 10.0, 14.0, 16.0, 18.0, 25.0, 60.0])
    moved = moved_model(_base_excited(16.0), scale).frequency_response(frequencies_hz)[:, 2, 0]
    truth = _base_excited(16.0 * scale).frequency_response(frequencies_hz)[:, 2, 0]
    np.testing.assert_allclose(moved, truth * scale ** (RESIDUE_EXPONENT + 1.0), rtol=2e-2)


def test_bank_offsets_span_the_range_in_steps_and_refuse_a_step_beyond_it() -> None:
    np.testing.assert_allclose(bank_offsets(8.0, 2.0), [-0.08, -0.06, -0.04, -0.02, 0.0, 0.02, 0.04, 0.06, 0.08])
    assert bank_offsets(1.0, 1.0).tolist() == [-0.01, 0.0, 0.01]
    with pytest.raises(SettingsError, match="'adaptive_step_percent' = 5 must be > 0 and <= 'adaptive_range_percent'"):
        make_adaptive(StrategySettings("kalman_acc_adaptive", adaptive_range_percent=2.0, adaptive_step_percent=5.0),
                      CONFIG, {a: _model() for a in range(3)}, KalmanAccAdaptive)


def test_the_tracker_finds_the_minimum_between_members_and_rests_on_the_prior() -> None:
    offsets = bank_offsets(8.0, 2.0)
    tracker = ModeScaleTracker(offsets, 20.0, T, 0.03)
    assert tracker.offset == 0.0
    rng = np.random.default_rng(1)
    for k in range(2000):  # members 1 % apart from the truth −2.7 % see residuals ∝ their mismatch at the mode
        signal = np.sin(2 * np.pi * 20.0 * k * T)
        tracker.update(3000.0 * (offsets + 0.027) * signal + 0.1 * rng.standard_normal(len(offsets)))
    assert tracker.offset == pytest.approx(-0.027, abs=1e-3)
    w = tracker.weights()
    assert w.sum() == pytest.approx(1.0) and np.count_nonzero(w) == 2 and w[3] > w[2] > 0  # −2 % and −4 %
    quiet = ModeScaleTracker(offsets, 20.0, T, 0.03)
    for _ in range(200):
        quiet.update(np.zeros(len(offsets)))
    assert quiet.offset == 0.0  # nothing excites the mode: the identified frequency
    unexplained = ModeScaleTracker(offsets, 20.0, T, 0.03)
    for k in range(2000):  # every member as wrong as the identified one, one a little less: not trusted
        signal = np.sin(2 * np.pi * 20.0 * k * T)
        unexplained.update(30.0 * (1.0 + 0.5 * (offsets != -0.04)) * signal)
    assert unexplained.confidence == 0.0 and unexplained.offset == 0.0


def _ramp_lag(memory_s: float) -> tuple[float, float]:
    """(mean, largest) δ̂ − δ over the second half of a −3 % ramp in 0.6 s seen by members 1 % apart."""
    offsets = bank_offsets(8.0, 1.0)
    tracker, rng, lag = ModeScaleTracker(offsets, 16.0, T, memory_s), np.random.default_rng(1), []
    for k in range(900):
        truth = -0.03 * min(max((k * T - 0.3) / 0.6, 0.0), 1.0)
        signal = np.sin(2 * np.pi * 16.0 * k * T)
        tracker.update(3000.0 * (offsets - truth) * signal + 0.1 * rng.standard_normal(len(offsets)))
        if k * T > 0.6:
            lag.append(tracker.offset - truth)
    return float(np.mean(lag)), float(np.max(np.abs(lag)))


def test_the_tracker_follows_a_drifting_mode_without_the_lag_of_its_memory(monkeypatch: pytest.MonkeyPatch) -> None:
    mean, largest = _ramp_lag(0.04)
    assert abs(mean) < 0.001 and largest < 0.0025  # measured 0.05 % / 0.18 %
    monkeypatch.setattr(adaptive, "TREND_GAIN", 0.0)
    assert _ramp_lag(0.04)[0] > 0.0025  # the memory alone lags ≈ 0.3 % behind


def _frames(cycles: int):
    """A smooth x, z motion and sensor frames consistent with it."""
    w, rng = 2 * np.pi * 3.0, np.random.default_rng(3)
    mask = np.array([1.0, 0.0, 1.0])

    def pva(t: float) -> Pva:
        return Pva(0.01 * np.sin(w * t) * mask, 0.01 * w * np.cos(w * t) * mask, -0.01 * w * w * np.sin(w * t) * mask)
    for k in range(cycles):
        sp = PvaSegment(k * 1_000_000, T, pva(k * T), pva((k + 1) * T))
        sf = sp.start.a + 0.01 * rng.standard_normal(3) + np.array([0.0, 0.0, GRAVITY_M_S2])
        yield sp, SensorFrame(k * 1_000_000, sp.start.p + 1e-7 * rng.standard_normal(3), sp.start.v, sf, np.zeros(3))


def test_without_a_structural_mode_the_adaptive_strategy_is_the_fixed_one() -> None:
    stiff = _model(damper_n_s_m=2.0e5)  # ζ > 0.3: no structural mode, one member per axis
    assert structural_modes(stiff) == []
    models = {a: stiff for a in range(3)}
    fixed, adaptive = KalmanAcc(CONFIG, models), KalmanAccAdaptive(CONFIG, models)
    for sp, frame in _frames(300):
        np.testing.assert_allclose(adaptive.step(sp, frame)[1].start.p, fixed.step(sp, frame)[1].start.p,
                                   rtol=0, atol=1e-12)
    assert adaptive.frequency_offsets == {}


def test_with_a_structural_mode_every_axis_runs_a_bank_and_reports_its_frequency() -> None:
    adaptive = KalmanAccAdaptive(CONFIG, {a: _model() for a in range(3)}, offsets=tuple(bank_offsets(4.0, 2.0)))
    outputs = [adaptive.step(sp, frame)[1].start.p for sp, frame in _frames(200)]
    assert np.isfinite(outputs).all()
    assert set(adaptive.frequency_offsets) == {0, 1, 2}
    assert all(-0.04 <= d <= 0.04 for d in adaptive.frequency_offsets.values())


def test_adaptive_and_shaper_strategies_are_registered_with_validated_settings() -> None:
    assert {"kalman_acc_adaptive", "kalman_current_adaptive", "input_shaper_zv", "input_shaper_ei"} <= set(
        STRATEGY_NAMES)
    validate(StrategySettings("kalman_acc_adaptive", adaptive_memory_s=0.05), CONFIG)
    with pytest.raises(SettingsError, match=r"'adaptive_memory_s' = -0.001 is out of range \[0, 10\] s"):
        StrategySettings("kalman_acc_adaptive", adaptive_memory_s=-0.001)
