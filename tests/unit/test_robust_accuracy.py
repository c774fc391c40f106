"""Slow: issue 12's required bounds on the batch engine with the cached nominal models (sensor noise on).
The full Targets table with stretch bounds is `hybridpos bench accuracy` (hybridpos.bench.accuracy_robust)."""

from __future__ import annotations

import pytest

from hybridpos.config import load_config
from hybridpos.model_cache import ensure_models
from hybridpos.study.cases import Case
from hybridpos.study.robustness import Variation, with_scenario
from hybridpos.study.runner import run_on_one_plant

pytestmark = pytest.mark.slow
UM = 1e-6


@pytest.fixture(scope="module")
def config():  # type: ignore[no-untyped-def]
    config = load_config()
    for strategy in ("kalman_acc", "kalman_current"):
        ensure_models(config, strategy)
    return config


@pytest.mark.parametrize(("program", "radius", "at_mm"), [("mousehole", None, (80.0, 0.0)),
                                                          ("corner", 5.0, (100.0, 0.0))])
def test_a_cut_from_t0_is_within_1_5x_of_the_same_cut_after_a_rapid(config, program, radius, at_mm) -> None:  # type: ignore[no-untyped-def]
    after_rapid, = run_on_one_plant([Case("t", program, "kalman_acc", radius_mm=radius)], config)
    from_t0, = run_on_one_plant([Case("t", program, "kalman_acc", radius_mm=radius, at_mm=at_mm)], config)
    assert from_t0.max_m <= 1.5 * after_rapid.max_m  # measured 8.96 vs 8.88 µm, 6.65 vs 6.37 µm


def _mousehole(config, variation: Variation, strategies: tuple[str, ...]) -> dict[str, float]:  # type: ignore[no-untyped-def]
    machine = with_scenario(config, variation.scenario(config, (0.285, 0.865)))
    results = run_on_one_plant([Case("t", "mousehole", s) for s in strategies], machine)
    return {r.case.strategy: r.max_m for r in results}


def test_the_adaptive_strategy_keeps_nominal_accuracy_and_holds_a_mode_3_percent_off(config) -> None:  # type: ignore[no-untyped-def]
    assert _mousehole(config, Variation("", 0), ("kalman_acc_adaptive",))["kalman_acc_adaptive"] <= 10 * UM  # 8.5
    for percent in (-3, 3):
        errors = _mousehole(config, Variation("first_mode", percent), ("kalman_acc", "kalman_acc_adaptive"))
        assert errors["kalman_acc_adaptive"] <= 20 * UM < errors["kalman_acc"]  # 9.7 / 8.3 µm; fixed 170 / 90


def test_the_adaptive_current_variant_stays_within_twice_its_nominal_error(config) -> None:  # type: ignore[no-untyped-def]
    nominal = _mousehole(config, Variation("", 0), ("kalman_current_adaptive",))["kalman_current_adaptive"]
    for percent in (-3, 3):
        varied = _mousehole(config, Variation("first_mode", percent), ("kalman_current_adaptive",))
        assert varied["kalman_current_adaptive"] <= 2.0 * nominal  # 44.1 / 80.5 vs 43.7 µm
