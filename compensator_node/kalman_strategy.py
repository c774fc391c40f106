"""`kalman_acc` and `kalman_current` (DESIGN §5): the axes get the path, the scanner gets −(TCP error estimate).

One steady-state Kalman estimator per axis (compensator_node.kalman) on the identified model of
compensator_node.identify (inputs u_k = (a*, v*)(t_k+1); outputs in error coordinates, means removed):
  measurements y_lin = scale − p*(t_k) and either y_acc = specific force − a*(t_k) (− g on z) or
  y_cur = current − F_fit(v_scale)/K_M (the fitted Stribeck current, zero below one scale count per cycle:
  stribeck_fit.friction_current_a), each minus its identified mean;
  disturbances: a quasi-static force as d metres moving carriage and TCP together (columns on y_lin, y_err),
  and a bias β on the second measurement;
  noise: R from the configured sensor noise (scale: σ² + q²/12; accelerometer: density² / (2T);
  current: σ² + q²/12), Q from `KalmanTuning` (input-like model noise, force and bias increments per cycle),
  tuned by hand on the batch engine (noise on) over the mousehole and the corners: see `KalmanTuning`.
Each cycle gives ê_k|k, ê_k+1|k, ê_k+2|k (+ the identified mean of y_err); the scanner's two-point PVA is
−ê at t_k and t_k+1 with velocities and accelerations from central differences of (ê_k−1, …, ê_k+2).
Every estimator starts settled at the first stamp (`AxisFilter.start`; the machine stands at rest before it,
DESIGN §5): steady-state covariance, model state at rest, disturbances explaining the first measurement.
Faults (DESIGN §10): before each update compensator_node.fault_monitor tests both measurements of every axis
(non-finite, flat line, jump, low band, innovation) and names the rows the update may use; a row it leaves out is
bridged by the update without it (the steady-state gain of the reduced H); when a row is excluded or re-admitted,
or a live tuning takes effect (`retune`), the estimate fades to its new source over 20 ms (compensator_node.fade);
the cycles whose samples already showed the fault are re-run from the state before them without the row (the last
`REPLAY_CYCLES` cycles are kept); `take_events` hands over the fault reports. Any estimator with `innovation(y)`,
`innovation_covariance`, `step(y, u, rows)`, `state` and `set_state` gets this (fixed, scheduled).
The strategy never sees tcp_true.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, fields

import numpy as np

from compensator_node.fade import Fade
from compensator_node.fault_monitor import FaultEvent, FaultMonitor, MonitorSettings
from compensator_node.kalman import AugmentedSystem, NoiseModel, SteadyStateEstimator, augment
from compensator_node.statespace import StateSpaceModel
from compensator_node.strategy import SensorFrame, StrategySettings
from compensator_node.stribeck_fit import StribeckParams, friction_current_a, standstill_speed_m_s
from hybridpos import contract
from hybridpos.config import MachineConfig
from hybridpos.pva import Pva, PvaSegment

SECOND_SIGNAL = {"acc": "accelerometer", "current": "drive_current"}
MONITOR_SETTINGS = MonitorSettings()
REPLAY_CYCLES = 64  # > the monitor's flat run and window; a longer onset (the low band's rise) re-runs these


@dataclass(frozen=True)
class KalmanTuning:
    """Process noise per cycle (the Q of the method in the module doc): the `kalman_*` strategy settings, whose
    defaults are the values measured best.

    kalman_acc, batch engine, reference plant, max contour error mousehole / corners r2 r5 r10 r20 at 21 m/min /
    r18 at 50 m/min: (σ_u, q_d, q_β) = (5e-4, 2e-7, 1e-4) gave 11.9 / 6.7 6.5 5.9 6.3 / 11.1 µm; σ_u = 2e-4:
    12.8 / 13.6 … / 18.3 µm; (2e-3, 2e-7, 1e-4): mousehole 49 µm; (1e-3, 5e-8, 1e-4): mousehole 51 µm.
    kalman_current, mousehole / corner r2 / r18 at 50 m/min with q_β (current) = 0.005 A: 64.8 / 109 / 113 µm;
    0.05 A: 118 / 214 / 218 µm; 0.001 A: 83 / 139 / 133 µm (at rest in stiction the current says little).
    kalman_current has its own (σ_u, q_d) (models of the variable-projection PEM, mousehole / corner r2 /
    r18 at 50 m/min): the shared (5e-4, 2e-7) gave 65.6 / 110 / 111 µm, (2e-4, 5e-7) 43.7 / 85 / 92 µm
    (sensor seeds 1, 2: 43.7, 43.3 µm); σ_u = 1e-4 / 1.5e-4 / 3e-4 with q_d = 2e-7: 62.6 / 56.3 / 48.6 µm; with
    (2e-4, 5e-7) R of the current ×0.3 / ×3: not better (72 / 80 µm at the shared values).
    """

    kalman_acc_input_std_m_s2: float  # model error, as noise on the commanded acceleration
    kalman_acc_force_step_std_m: float  # increments of the quasi-static force displacement d
    kalman_acc_bias_step_std_m_s2: float
    kalman_current_input_std_m_s2: float
    kalman_current_force_step_std_m: float
    kalman_current_bias_step_std_a: float

    @classmethod
    def of(cls, settings: StrategySettings) -> KalmanTuning:
        """The tuning in `settings`."""
        return cls(**{f.name: getattr(settings, f.name) for f in fields(cls)})

    @classmethod
    def names(cls, signal: str) -> tuple[str, str, str]:
        """The settings (σ_u, q_d, q_β) of the strategies on `signal` ("acc" or "current")."""
        input_std, force_step, bias_step = (f.name for f in fields(cls) if f.name.startswith(f"kalman_{signal}_"))
        return input_std, force_step, bias_step

    def noise(self, signal: str) -> tuple[float, float, float]:
        """(σ_u, q_d, q_β) of the strategies on `signal` ("acc" or "current")."""
        input_std, force_step, bias_step = (getattr(self, name) for name in self.names(signal))
        return input_std, force_step, bias_step


DEFAULT_TUNING = KalmanTuning.of(StrategySettings())


def measurement_std(config: MachineConfig, signal: str) -> tuple[float, float]:
    """(scale, second measurement) noise standard deviations per sample from the sensor configuration."""
    s, T = config.sensors, config.timing.control_period_s
    scale = np.hypot(s.scale_noise_std_m, s.scale_resolution_m / np.sqrt(12)) if s.noise_enabled else 0.0
    if signal == "acc":
        second = s.accelerometer_noise_density_m_s2_rthz / np.sqrt(2 * T) if s.noise_enabled else 0.0
    else:
        second = np.hypot(s.current_noise_std_a, s.current_resolution_a / np.sqrt(12)) if s.noise_enabled else 0.0
    # a floor keeps R positive definite with noise switched off
    return max(float(scale), 1e-9), max(float(second), 1e-4 if signal == "acc" else 1e-3)


class AxisFilter:
    """The steady-state estimator of one axis on its identified model, with the model's means."""

    def __init__(self, model: StateSpaceModel, signal: str, config: MachineConfig, tuning: KalmanTuning) -> None:
        self.model, self.signal, self.config = model, signal, config
        self.estimator = SteadyStateEstimator(self._system(tuning))
        means = np.asarray(model.metadata["output_means"], dtype=float)
        self.meas_mean, self.err_mean = means[:2], float(means[2])
        self.u_mean = np.asarray(model.metadata["input_mean"], dtype=float)
        self.started = False
        self.previous: float | None = None

    def _system(self, tuning: KalmanTuning) -> AugmentedSystem:
        model = self.model
        names = model.output_names
        d_cols = np.zeros(len(names))
        d_cols[[model.output_index("lin"), model.output_index("err")]] = 1.0
        noise = NoiseModel(measurement_std(self.config, self.signal), *tuning.noise(self.signal))
        return augment(model, names[:2], "err", np.zeros(model.order), noise, d_cols, names[1])

    def retune(self, tuning: KalmanTuning) -> None:
        """The steady-state estimator of `tuning` from the next step on, from the current state."""
        self.estimator = SteadyStateEstimator(self._system(tuning), self.estimator.state)

    def start(self, y: np.ndarray, u_rest: np.ndarray) -> None:
        """Start settled (the machine stands at rest before the first stamp): the model state at rest under the
        input u_rest that held before it, x = (I − A)⁻¹ B (u_rest − ū), and the disturbances (d, β) solving
        H_d (d, β) = y − ȳ − C_meas x, so the first measurement is explained; the covariance is the steady one.

        At rest the input deviation from the identification's mean (made at ±v0) is not zero; a model state of 0
        starts a transient that decays only with the slowest model pole (measured: 378 µm in the first 3 ms of a
        mousehole cut from t = 0 with kalman_acc, against 9 µm for the same cut after a rapid)."""
        s = self.estimator.system
        n = s.model_order
        x = np.linalg.solve(np.eye(n) - s.F[:n, :n], s.G[:n] @ (u_rest - self.u_mean))
        z = self.estimator.state
        z[:n] = x
        z[n:] = np.linalg.solve(s.H[:, n:], y - self.meas_mean - s.H[:, :n] @ x)
        self.estimator.set_state(z)
        self.started = True


def second_row_scales(config: MachineConfig, signal: str) -> dict[int, tuple[float, float]]:
    """Per axis (g, saturation) of the second measurement for the fault monitor: the accelerometer reads a*
    (1, ∞); the current m a*/K_M up to its limit (m/K_M, 95 % of the limit)."""
    if signal == "acc":
        return {a: (1.0, np.inf) for a in range(3)}
    masses, drives = config.plant.axis_masses_kg(), config.plant.drives.axes()
    return {a: (masses[a] / d.motor_constant_n_a, 0.95 * d.current_limit_a) for a, d in enumerate(drives)}


class KalmanEstimation:
    """Shared body of `kalman_acc` and `kalman_current`; `models` maps axis index → model."""

    name = ""
    signal = ""

    def __init__(self, config: MachineConfig, models: dict[int, StateSpaceModel], max_hold_cycles: int = 5,
                 tuning: KalmanTuning = DEFAULT_TUNING, monitor: MonitorSettings = MONITOR_SETTINGS) -> None:
        self.config, self.period_s = config, config.timing.control_period_s
        self._axes, self.tuning = sorted(models), tuning
        self._filters = {a: AxisFilter(models[a], self.signal, config, tuning) for a in self._axes}
        self._stribeck = {a: (StribeckParams(**models[a].metadata["stribeck"]),
                              float(models[a].metadata["motor_constant_n_a"]))
                          for a in self._axes if self.signal == "current"}
        self._standstill_m_s = standstill_speed_m_s(config.sensors.scale_resolution_m, self.period_s)
        scales = second_row_scales(config, self.signal)
        self.monitor = FaultMonitor(SECOND_SIGNAL[self.signal], {a: scales[a] for a in self._axes}, self.period_s,
                                    max_hold_cycles, monitor)
        self._fades = {a: Fade(self.period_s) for a in self._axes}
        self._excluded = {a: (False, False) for a in self._axes}
        # per axis, the last cycles as (prior state, y − ȳ, u, rows used): re-run when a fault is found late
        self._history: dict[int, deque[tuple[np.ndarray, np.ndarray, np.ndarray, tuple[int, ...]]]] = {
            a: deque(maxlen=REPLAY_CYCLES) for a in self._axes}
        self._row_names = ("linear_scale", SECOND_SIGNAL[self.signal])
        self._retuned = False  # a new tuning from this step on: the estimates fade to it as to a new source
        self.status = "ok"

    def retune(self, settings: StrategySettings) -> None:
        """The live settings of the estimators, `max_hold_cycles` and the tuning, from the next cycle on (a new
        tuning: every estimator's steady-state gain recomputed, its state going on)."""
        self.monitor.max_hold_cycles = settings.max_hold_cycles
        tuning = KalmanTuning.of(settings)
        if tuning != self.tuning:
            self.tuning, self._retuned = tuning, True
            for f in self._filters.values():
                f.retune(tuning)

    def take_events(self) -> list[FaultEvent]:
        """The fault reports of the monitor since the last call."""
        events, self.monitor.events = self.monitor.events, []
        return events

    def health(self) -> dict[str, float]:
        return self.monitor.health()

    def _readings(self, axis: int, setpoint: PvaSegment, sensors: SensorFrame) -> tuple[np.ndarray, np.ndarray]:
        """(raw readings, their known parts) of the two rows: y = raw − known. The friction current uses the
        scale's velocity, or the commanded one while the scale is out of the estimate."""
        scale = float(sensors.scale_position_m[axis])
        if self.signal == "acc":
            g = contract.GRAVITY_M_S2 if axis == 2 else 0.0
            return (np.array([scale, sensors.specific_force_m_s2[axis]]),
                    np.array([setpoint.start.p[axis], setpoint.start.a[axis] + g]))
        params, km = self._stribeck[axis]
        v = float(sensors.scale_velocity_m_s[axis])
        if not np.isfinite(v) or self._excluded[axis][0]:
            v = float(setpoint.start.v[axis])
        friction_a = float(friction_current_a(v, params, km, self._standstill_m_s))
        return np.array([scale, sensors.drive_current_a[axis]]), np.array([setpoint.start.p[axis], friction_a])

    def _rerun(self, axis: int, cycles: int, excluded: tuple[bool, bool]) -> None:
        """Re-run the last `cycles` updates of `axis` from the state before them, without the excluded rows."""
        history = self._history[axis]
        cycles = min(cycles, len(history))
        if cycles == 0:
            return
        estimator = self._filters[axis].estimator
        past = list(history)[-cycles:]
        estimator.set_state(past[0][0])
        for i, (_, y, u, rows) in enumerate(past):
            history[len(history) - cycles + i] = (estimator.state, y, u, rows)
            estimator.step(y, u, tuple(r for r in rows if not excluded[r]))

    def _checked_rows(self, axis: int, readings: np.ndarray, y: np.ndarray, setpoint: PvaSegment,
                      sensors: SensorFrame) -> tuple[int, ...]:
        """The measurement rows the fault monitor lets into this cycle's update of `axis`."""
        f = self._filters[axis]
        nu, S = f.estimator.innovation(y - f.meas_mean), f.estimator.innovation_covariance
        speed = abs(float(sensors.scale_velocity_m_s[axis]))
        return self.monitor.check(axis, sensors.stamp_ns, (float(readings[0]), float(readings[1])),
                                  (float(nu[0]), float(nu[1])), (float(S[0, 0]), float(S[1, 1])),
                                  float(setpoint.start.p[axis]), float(setpoint.start.a[axis]),
                                  speed if np.isfinite(speed) else 0.0, (float(y[0]), float(y[1])))

    def step(self, setpoint: PvaSegment, sensors: SensorFrame) -> tuple[PvaSegment, PvaSegment]:
        T = self.period_s
        e = np.zeros((4, 3))  # rows: ê_k−1, ê_k, ê_k+1, ê_k+2
        left_out = []
        for axis in self._axes:
            f = self._filters[axis]
            readings, known = self._readings(axis, setpoint, sensors)
            y = readings - known
            u = np.array([setpoint.end.a[axis], setpoint.end.v[axis]]) - f.u_mean
            if not f.started and np.isfinite(y).all():
                f.start(y, np.array([setpoint.start.a[axis], setpoint.start.v[axis]]))
            rows = self._checked_rows(axis, readings, y, setpoint, sensors) if f.started else ()
            excluded = self.monitor.excluded(axis)
            self._rerun(axis, self.monitor.onset_cycles(axis, sensors.stamp_ns), excluded)
            self._history[axis].append((f.estimator.state, y - f.meas_mean, u, rows))
            out = f.estimator.step(y - f.meas_mean, u, rows)
            switched, self._excluded[axis] = excluded != self._excluded[axis] or self._retuned, excluded
            e[1:, axis] = self._fades[axis].apply(np.array(out) + f.err_mean, switched)
            e[0, axis] = e[1, axis] if f.previous is None else f.previous
            f.previous = e[1, axis]
            left_out += [f"{name} {contract.AXES[axis]}" for i, name in enumerate(self._row_names) if i not in rows]
        self._retuned = False
        self.status = "ok" if not left_out else f"estimating without {', '.join(left_out)}"
        v0, v1 = (e[2] - e[0]) / (2 * T), (e[3] - e[1]) / (2 * T)
        a0, a1 = (e[2] - 2 * e[1] + e[0]) / T**2, (e[3] - 2 * e[2] + e[1]) / T**2
        scanner = PvaSegment(setpoint.t0_ns, setpoint.duration_s, Pva(-e[1], -v0, -a0), Pva(-e[2], -v1, -a1))
        return setpoint, scanner


class KalmanAcc(KalmanEstimation):
    name, signal = "kalman_acc", "acc"


class KalmanCurrent(KalmanEstimation):
    name, signal = "kalman_current", "current"

