"""Live settings (strategy.LIVE_SETTINGS) changed at a cycle boundary: registry.retune keeps the strategy's state
going, refuses what StrategySettings refuses, and the batch engine applies it at the cycle it is given."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from compensator_node.precompensation import Precompensated
from compensator_node.registry import make_strategy, retune
from compensator_node.strategy import LIVE_SETTINGS, SETTING_SPECS, SensorFrame, StrategySettings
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
    assert LIVE_SETTINGS == ("filter_order", "cutoff_frequency_hz", "max_hold_cycles", "scanner_precompensation")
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
