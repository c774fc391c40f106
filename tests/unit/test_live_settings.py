"""Live settings (strategy.LIVE_SETTINGS) changed at a cycle boundary: registry.retune keeps the strategy's state
going, refuses what StrategySettings refuses, and the batch engine applies it at the cycle it is given."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from compensator_node.adaptive import KalmanAccAdaptive, KalmanCurrentAdaptive
from compensator_node.kalman_strategy import DEFAULT_TUNING, KalmanAcc, KalmanCurrent, KalmanEstimation, KalmanTuning
from compensator_node.precompensation import Precompensated
from compensator_node.registry import make_strategy, retune
from compensator_node.scheduled import KalmanAccScheduled
from compensator_node.statespace import StateSpaceModel
from compensator_node.strategy import LIVE_SETTINGS, SETTING_SPECS, SensorFrame, StrategySettings
from compensator_node.stribeck_fit import StribeckParams
from compensator_node.synthetic import two_mass_drive
from hybridpos import engine
from hybridpos.config import PROGRAM_DIR, load_config
from hybridpos.errors import BadInputError
from hybridpos.pva import Pva, PvaSegment

T = 1e-3
FRAME = SensorFrame(0, np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3))
SPLIT = StrategySettings("frequency_split")


def _path(k: int) -> PvaSegment:
    """A sine along x (10 mm, 5 Hz): velocity and acceleration all along."""
    def at(t: float) -> Pva:
        w = 2 * np.pi * 5.0
        x = np.array([0.01, 0.0, 0.0])
        return Pva(x * np.sin(w * t), x * w * np.cos(w * t), -x * w * w * np.sin(w * t))

    return PvaSegment(k * 1_000_000, T, at(k * T), at((k + 1) * T))


def _axes(strategy: object, ks: range) -> list[PvaSegment]:
    return [strategy.step(_path(k), FRAME)[0] for k in ks]  # type: ignore[attr-defined]


def test_the_live_settings_are_the_ones_marked_live() -> None:
    assert ("filter_order", "cutoff_frequency_hz", "max_hold_cycles", "scanner_precompensation",
                             *(f.name for f in dataclasses.fields(KalmanTuning))) == LIVE_SETTINGS
    assert all(SETTING_SPECS[n].live for n in LIVE_SETTINGS)


def test_retuning_to_the_same_settings_changes_nothing() -> None:
    config = load_config()
    for order in (1, 2):
        settings = dataclasses.replace(SPLIT, filter_order=order)
        a, b = make_strategy(settings, config), make_strategy(settings, config)
        _axes(a, range(50)), _axes(b, range(50))
        b = retune(b, settings, config)
        for x, y in zip(_axes(a, range(50, 80)), _axes(b, range(50, 80))):
            np.testing.assert_array_equal(x.end.p, y.end.p)
            np.testing.assert_array_equal(x.end.v, y.end.v)


@pytest.mark.parametrize(("order", "new_order"), [(1, 1), (1, 2), (2, 2), (2, 1)])
def test_a_new_cutoff_or_order_goes_on_from_the_axis_position(order: int, new_order: int) -> None:
    """The axis command is continuous in position at the boundary (and in velocity into a second-order filter,
    whose state holds the velocity); after it the filter is the new one (a different command)."""
    config = load_config()
    strategy = make_strategy(dataclasses.replace(SPLIT, filter_order=order), config)
    before = _axes(strategy, range(60))[-1]
    strategy = retune(strategy, dataclasses.replace(SPLIT, filter_order=new_order, cutoff_frequency_hz=8.0), config)
    after = _axes(strategy, range(60, 61))[0]
    np.testing.assert_allclose(after.start.p, before.end.p, rtol=0, atol=1e-15)
    if new_order == 2:
        np.testing.assert_allclose(after.start.v, before.end.v, rtol=0, atol=1e-15)
    untouched = make_strategy(dataclasses.replace(SPLIT, filter_order=order), config)
    assert not np.allclose(_axes(untouched, range(61))[-1].end.p, after.end.p, rtol=0, atol=1e-9)


def test_precompensation_is_put_on_and_taken_off_the_running_strategy() -> None:
    config = load_config(overrides={"scanner": {"mode": "dynamic"}})
    strategy = make_strategy(SPLIT, config)
    on = retune(strategy, dataclasses.replace(SPLIT, scanner_precompensation=True), config)
    assert isinstance(on, Precompensated) and on.inner is strategy
    assert retune(on, SPLIT, config) is strategy


@pytest.mark.parametrize(("change", "message"), [
    ({"cutoff_frequency_hz": 500.0}, r"'cutoff_frequency_hz' = 500 is out of range \[0.01, 500\) Hz"),
    ({"scanner_precompensation": True}, "scanner.mode is 'ideal'"),
])
def test_retune_refuses_what_a_run_would_refuse(change: dict[str, object], message: str) -> None:
    config = load_config()
    with pytest.raises(BadInputError, match=message):
        retune(make_strategy(SPLIT, config), dataclasses.replace(SPLIT, **change), config)


def test_the_batch_engine_applies_a_change_from_its_cycle_on() -> None:
    config, program, k = load_config(), PROGRAM_DIR / "corner_r5.ngc", 300
    plain = engine.run(program, SPLIT, config).recording.machine_command
    changed = engine.run(program, SPLIT, config,
                         changes={k: dataclasses.replace(SPLIT, cutoff_frequency_hz=6.0)}).recording.machine_command
    np.testing.assert_array_equal(plain.p1[:k], changed.p1[:k])
    assert not np.array_equal(plain.p1[k], changed.p1[k])


def _model(signal: str) -> StateSpaceModel:
    """(a*, v*) → (lin, acc or current, err) stand-in with one lightly damped mode (synthetic.two_mass_drive)."""
    base = two_mass_drive(period_s=T).model
    meta = {"output_means": [0.0, 0.0, 0.0], "input_mean": [0.0, 0.0], "motor_constant_n_a": 50.0,
            "stribeck": StribeckParams(20.0, 15.0, 0.01, 1.0, 50.0).as_dict()}
    second = "acc" if signal == "acc" else "current"
    return StateSpaceModel(base.A, np.hstack([base.B * 1e-3, base.B * 1e-2]), base.C, np.zeros((3, 2)), T,
                           ("a_cmd", "v_cmd"), ("lin", second, "err"), meta)


def _kalman(kind: type[KalmanEstimation], tuning: KalmanTuning) -> KalmanEstimation:
    signal = "acc" if kind in (KalmanAcc, KalmanAccAdaptive, KalmanAccScheduled) else "current"
    models = {a: _model(signal) for a in range(3)}
    if kind is KalmanAccScheduled:
        return KalmanAccScheduled(load_config(), {0.0: models, 0.5: models}, tuning=tuning)
    return kind(load_config(), models, tuning=tuning)  # type: ignore[call-arg]


def _frame(k: int) -> SensorFrame:
    """The sensors of a machine that follows the sine with a small ringing error."""
    path, ring = _path(k).start, 1e-5 * np.sin(2 * np.pi * 40.0 * k * T)
    return SensorFrame(k * 1_000_000, path.p + ring, path.v, path.a + 10.0 * ring, 0.02 * path.a)


def _scanner(strategy: KalmanEstimation, ks: range) -> list[PvaSegment]:
    return [strategy.step(_path(k), _frame(k))[1] for k in ks]


def _starts(commands: list[PvaSegment]) -> np.ndarray:
    return np.array([c.start.p for c in commands])


KALMAN = (KalmanAcc, KalmanCurrent, KalmanAccScheduled, KalmanAccAdaptive, KalmanCurrentAdaptive)


@pytest.mark.parametrize("kind", KALMAN)
def test_a_new_kalman_tuning_gives_the_gains_of_that_tuning_from_the_running_state(
        kind: type[KalmanEstimation]) -> None:
    """After the retune the estimator is the one built with the new tuning (the same steady-state gains), its
    state going on; retuned to the same values, nothing changes."""
    signal = "acc" if kind in (KalmanAcc, KalmanAccScheduled, KalmanAccAdaptive) else "current"
    new = dataclasses.replace(StrategySettings(kind.name), **{f"kalman_{signal}_input_std_m_s2": 5e-3})
    running, untouched, same = (_kalman(kind, DEFAULT_TUNING) for _ in range(3))
    last, _, _ = (_scanner(strategy, range(100))[-1] for strategy in (running, untouched, same))
    state = {a: f.estimator.state for a, f in running._filters.items()}
    running.retune(new)
    same.retune(StrategySettings(kind.name))
    built = _kalman(kind, KalmanTuning.of(new))
    for a, f in running._filters.items():
        np.testing.assert_array_equal(f.estimator.state, state[a])
        members = getattr(f.estimator, "filters", [f])  # a bank: every member
        for mine, theirs in zip(members, getattr(built._filters[a].estimator, "filters", [built._filters[a]])):
            np.testing.assert_array_equal(mine.estimator.gain, theirs.estimator.gain)
    after, before = _scanner(running, range(100, 160)), _scanner(untouched, range(100, 160))
    np.testing.assert_array_equal(_starts(_scanner(same, range(100, 160))), _starts(before))
    assert not np.allclose(_starts(after), _starts(before), rtol=0, atol=1e-9)
    np.testing.assert_array_equal(after[0].start.p, last.end.p)  # bumpless: faded from the last command's end


@pytest.mark.parametrize("name", [f.name for f in dataclasses.fields(KalmanTuning)])
def test_a_kalman_tuning_out_of_its_range_is_refused_with_its_range(name: str) -> None:
    with pytest.raises(BadInputError, match=rf"'{name}' = 0.0 is out of range \["):
        StrategySettings("kalman_acc", **{name: 0.0})
