"""kalman_acc / kalman_current strategies: wiring of the per-axis estimators into axis + scanner commands."""


import numpy as np

from compensator_node.kalman_strategy import KalmanAcc, KalmanCurrent
from compensator_node.statespace import StateSpaceModel
from compensator_node.strategy import SensorFrame
from compensator_node.stribeck_fit import StribeckParams, friction_current_a, standstill_speed_m_s
from compensator_node.synthetic import two_mass_drive
from hybridpos.config import load_config
from hybridpos.contract import GRAVITY_M_S2
from hybridpos.pva import Pva, PvaSegment
from tests.unit.wiring import MONITOR_OFF

CONFIG = load_config()
T = CONFIG.timing.control_period_s
BASE = two_mass_drive(period_s=T).model
STRIBECK = {"breakaway_force_n": 650.0, "kinetic_force_n": 360.2932, "stribeck_velocity_m_s": 0.1637,
            "form_factor": 1.0555, "viscosity_n_s_m": 608.2003}


def _model(second: str) -> StateSpaceModel:
    """A stable model with inputs (a*, v*) and outputs (lin, second, err) standing in for an identified one."""
    meta = {"output_means": [1e-6, 0.01, 2e-6], "input_mean": [0.1, 0.05], "stribeck": STRIBECK,
            "motor_constant_n_a": 250.0}
    return StateSpaceModel(BASE.A, np.hstack([BASE.B * 1e-3, BASE.B * 1e-2]), BASE.C, np.zeros((3, 2)), T,
                           ("a_cmd", "v_cmd"), ("lin", second, "err"), meta)


def _setpoint(k: int) -> PvaSegment:
    """A smooth 3-axis path; the strategy must pass it to the axes unchanged."""
    def pva(t: float) -> Pva:
        w = 2 * np.pi * 3.0
        return Pva(0.01 * np.sin(w * t) * np.ones(3), 0.01 * w * np.cos(w * t) * np.ones(3),
                   -0.01 * w * w * np.sin(w * t) * np.ones(3))
    return PvaSegment(k * 1_000_000, T, pva(k * T), pva((k + 1) * T))


def _drive(strategy, model: StateSpaceModel, cycles: int, offset_m: float, bias: float):
    """True system = the model (in deviations from its means), with a constant displacement offset on lin/err and
    a bias on the second output.

    The drive current carries the friction current F(v)/K_M of the scale velocity (zero at standstill, as
    compensator_node.stribeck_fit defines it) on top of the second output."""
    standstill = standstill_speed_m_s(CONFIG.sensors.scale_resolution_m, T)
    x = np.zeros((3, model.order))
    out = []
    for k in range(cycles):
        sp = _setpoint(k)
        y = x @ model.C.T + np.asarray(model.metadata["output_means"])  # (3 axes, 3 outputs)
        scale = sp.start.p + y[:, 0] + offset_m
        second = y[:, 1] + bias
        sf = sp.start.a + second + np.array([0.0, 0.0, GRAVITY_M_S2])
        current = second + friction_current_a(sp.start.v, StribeckParams(**STRIBECK), 250.0, standstill)
        frame = SensorFrame(k * 1_000_000, scale, sp.start.v, sf, current)
        axes, scanner = strategy.step(sp, frame)
        assert axes is sp
        u = np.column_stack([sp.end.a, sp.end.v]) - np.asarray(model.metadata["input_mean"])
        x = x @ model.A.T + u @ model.B.T
        err_next = (x @ model.C.T)[:, 2] + model.metadata["output_means"][2] + offset_m
        out.append((scanner, y[:, 2] + offset_m, err_next))
    return out


def test_scanner_gets_minus_the_error_estimate_now_and_for_the_next_cycle() -> None:
    model = _model("acc")
    strategy = KalmanAcc(CONFIG, {a: model for a in range(3)}, monitor=MONITOR_OFF)
    runs = _drive(strategy, model, 3000, offset_m=5e-6, bias=0.02)
    for scanner, err_now, err_next in runs[-500:]:
        np.testing.assert_allclose(-scanner.start.p, err_now, atol=1e-9)
        np.testing.assert_allclose(-scanner.end.p, err_next, atol=1e-9)


def test_scanner_velocity_is_the_central_difference_of_the_estimates() -> None:
    model = _model("acc")
    runs = _drive(KalmanAcc(CONFIG, {a: model for a in range(3)}, monitor=MONITOR_OFF), model, 2000, 0.0, 0.0)
    (s0, *_), (s1, *_), (s2, *_) = runs[-3:]
    np.testing.assert_allclose(s1.start.v, (s2.start.p - s0.start.p) / (2 * T), rtol=1e-9, atol=1e-12)


def test_current_strategy_subtracts_the_stribeck_current() -> None:
    """The friction current changes sign with v (twice per period here); subtracted, the estimate stays exact."""
    model = _model("cur")
    strategy = KalmanCurrent(CONFIG, {a: model for a in range(3)}, monitor=MONITOR_OFF)
    runs = _drive(strategy, model, 3000, offset_m=5e-6, bias=0.3)
    for scanner, err_now, err_next in runs[-500:]:
        np.testing.assert_allclose(-scanner.start.p, err_now, atol=1e-9)
        np.testing.assert_allclose(-scanner.end.p, err_next, atol=1e-9)


def test_non_finite_measurement_is_bridged_then_left_out_and_the_commands_stay_finite() -> None:
    """DESIGN §10: bridged for max_hold_cycles (WARN), then out of the estimate (ERROR), never an exception."""
    model = _model("acc")
    strategy = KalmanAcc(CONFIG, {a: model for a in range(3)}, max_hold_cycles=3)
    sp = _setpoint(0)
    good = SensorFrame(0, sp.start.p, sp.start.v, sp.start.a + np.array([0, 0, GRAVITY_M_S2]), np.zeros(3))
    strategy.step(sp, good)
    for k in range(1, 6):
        sp = _setpoint(k)
        bad = SensorFrame(k * 1_000_000, sp.start.p, sp.start.v, sp.start.a + np.array([np.nan, 0, GRAVITY_M_S2]),
                          np.zeros(3))
        _, scanner = strategy.step(sp, bad)
        assert np.isfinite(scanner.start.p).all() and np.isfinite(scanner.end.p).all()
        assert strategy.status == "estimating without accelerometer x"
    events = [(e.stamp_ns, e.signal, e.axis, e.kind, e.level) for e in strategy.take_events()]
    assert events == [(1_000_000, "accelerometer", "x", "nan", 1), (4_000_000, "accelerometer", "x", "nan", 2)]
