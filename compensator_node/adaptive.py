"""`kalman_acc_adaptive`, `kalman_current_adaptive` (DESIGN §5): the Kalman estimation of kalman_strategy on a
bank of models that differ in the frequency of the structural mode, weighted by how well each one explains the
sensors now. Only the compensator's inputs and the models identified on the nominal machine are used.

Bank (per axis with a structural mode, compensator_node.mode_family): the identified model moved to frequency
scales f_i = 1 + δ_i, δ_i on a grid of ±`adaptive_range_percent` in steps of `adaptive_step_percent` (the
identified model is the member at δ = 0); every member has kalman_strategy's steady-state estimator (same tuning,
settled start) and all run every cycle as one block-matrix product (compensator_node.kalman_bank). An axis without
a structural mode (reference y) keeps its one model.

Which member: each cycle a residual r_i per member, in units of its measurement's noise σ, band-passed around the
mode (2nd-order Butterworth band [f_m/2, 2 f_m]), enters a forgetting cost
    J_i ← λ J_i + (1 − λ) (r_i² + (δ_i / 1 %)²),   λ = exp(−T / adaptive_memory_s),
whose second term is a weak prior for the identified frequency (it decides only when nothing excites the mode).
The vertex (δ_v, J_v) of the parabola through the smallest J and its two neighbours locates the mode; on a drifting
mode (rate ρ) it lags by ≈ τ ρ, τ = `adaptive_memory_s`, so the same cost with memory 2τ is kept too (vertex δ_2,
lagging ≈ 2τ ρ) and the rate ρ̂, (δ_v − δ_2)/τ low-passed over 0.1 s (`DRIFT_MEMORY_S`), corrects it:
δ_d = δ_v + 1.5 τ ρ̂ (`TREND_GAIN`: the measured lag of δ_v on the ramp −3 % was ≈ 1.5 τ, the band-pass and the
cost's shape adding to τ; gain 1 / 1.5: ramp 23.4 / 19.3 µm at τ = 0.04 s, mousehole −5 % 19.3 / 20.0 µm;
on the raw rate without the 0.1 s low-pass the constant mismatches lose: τ 0.025 s, mousehole −3 % / −5 %
17.7 / 35.2 µm against 13.1 / 25.9 with it, family f^−0.3). δ_d is trusted only when it explains the data
clearly better than the identified model: δ̂ = c δ_d, c going from 1 to 0 as J_v / J(δ = 0) rises from 0.2 to
0.35. Why: a machine that differs in something the family does not move (damping) makes δ_v wander for a
moment (up to ±2 %) and the blend worse than the identified model (corner r5, bridge damping −30 %: 121 µm
against 54 µm fixed); measured J_v / J(0) there ≥ 0.37 (5th percentile while
|δ_v| > 0.5 %), on frequency mismatches ≤ 0.16 (95th percentile; mass +20 %: 0.014); with the gate the damping
cases are the fixed model's figures (gate measured with the B_m × f⁻² family; with this one, 0.1–0.25 or
0.3–0.5 changed none of ramp −3 %, r18 at 50 m/min −3 %, damping −30 %). The output is the hat-function blend
of the two members around δ̂. Grid step 1 % (`adaptive_step_percent`): with 2 % the blend of two members is
further from the member in between, and the family is sharp in frequency (B_m × f⁻¹, corner r5 at −3 %: f = 0.975 gives
28.6 µm, 0.97 17.3 µm): the ramp −3 % went from 25.8 to 28.2 µm (memory 0.03 s; mousehole −3 % / −5 %:
8.8 / 18.4 against 9.2 / 19.0 µm).
Residuals:
  acc      kinematic: r_i = â_i(t − τ) − sf(t), â_i the second difference of member i's TCP estimate p* + ê_i
           (posterior), τ the accelerometer lag the identified model holds (mode_family.accelerometer_lag_s, x:
           0.212 ms). The accelerometer measures the TCP's acceleration whatever the model, so the member whose
           error estimate moves as the accelerometer says is the right one. The members' own acc innovations do
           not tell it: on a plant with the mode 3 % low their rms is smallest for δ ≈ −1.5 % while the contour
           error is smallest at −3 % (f = 0.985: 0.158 m/s², 0.97: 0.229 m/s²; contour 89 vs 18 µm).
  current  no accelerometer: the innovation of the current, band-passed like acc's residual (mousehole nominal /
           mode −3 % / +3 %, memory 0.3 s: 43.7 / 45.0 / 78.8 µm; the linear scale's innovation, used with the
           B_m × f⁻² family, gives with this family 43.7 / 92.2 / 74.5 µm: it settles on δ̂ ≈ −2.1 % for −3 %,
           and a member 1.5 % short costs 160 µm; fixed kalman_current 43.7 / 304.6 / 204.8 µm).
Memory (`adaptive_memory_s`, 0 = these defaults), measured through the batch engine on the recorded plant
(family B_m × f^−0.25, drift correction on): ramp −3 % over the cut / r18 at 50 m/min −3 % / mousehole −3 % /
mousehole −5 % / corner r2 at −3 %:
  acc 0.04 s: 19.3 / 24.4 / 11.6 / 20.0 / 15.9 µm (gain 1.5); with gain 1: 0.025 s 21.5 / 23.9 / 13.3 / 26.2 /
      15.6; 0.03 s 22.0 / 24.1 / 12.3 / 23.4 / 15.4; 0.04 s 23.4 / 24.5 / 11.7 / 19.3 / 16.0. Without the drift
      correction (and the family B_m × f⁻¹) 0.025 s gave 24.6 / 34.7 / 9.7 / 21.0 / 22.8 and 0.04 s ramp 28.3:
      there the ramp wanted a short memory and the −5 % mousehole a long one; the correction lets the memory
      grow. Smoothing δ̂ (first order, 5 or 15 ms) did not help the ramp and cost the corners.
  current 0.3 s (0.1 s, family B_m × f⁻¹: 43.7 / 47.9 / 79.7 µm at nominal / −3 % / +3 %).
Band of the residual (family B_m × f⁻¹, no drift correction): [f_m/2, 2 f_m] gives ramp −3 % / r18 at 50 m/min
−3 % / mousehole −5 % / r2 −3 %: 24.9 / 34.8 / 22.2 / 23.7 µm; [0.7, 1.4] f_m 25.2 / 33.5 / 15.5 / 29.7;
[0.35, 3] f_m 21.8 / 34.1 / 23.1 / 29.3 (with f^−0.5 and the correction: [0.7, 1.4] ramp / r18 20.9 / 27.0,
[0.35, 3] 14.3 / 42.9, 1st order [f_m/2, 2 f_m] 15.1 / 46.6).
Faults (DESIGN §10): the bank is an estimator like the fixed one (compensator_node.kalman_bank), so
kalman_strategy's fault monitor and degradation act on it unchanged; while a measurement of an axis is left out
its weights are frozen (the residuals would follow the faulty sensor, a stuck accelerometer's or a NaN scale's).
Known limits (hybridpos.bench.accuracy_robust): the family has no damping parameter (bridge damping −30 %: 38 µm,
the fixed model's; mode_family says what was measured there). The r18 corner at 50 m/min at −3 % (24.4 µm) is
within 0.6 µm of its bound, and there the family limits it: its exact member f = 0.97 alone gives 24.5 µm. With
B_m × f^−0.5 that member gives 21.9 µm but the bank 27.1 µm: δ̂ swings to −3.2 % at the corner itself
(0.49–0.53 s), where 0.1 % of frequency costs ≈ 4 µm.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.signal import butter

from compensator_node.kalman_bank import BankAxisFilter
from compensator_node.kalman_strategy import (
    DEFAULT_TUNING,
    AxisFilter,
    KalmanEstimation,
    KalmanTuning,
    measurement_std,
)
from compensator_node.mode_family import accelerometer_lag_s, moved_model, structural_modes
from compensator_node.scheduled import schedule_weights
from compensator_node.statespace import StateSpaceModel
from compensator_node.strategy import SensorFrame, SettingsError, StrategySettings
from hybridpos import contract
from hybridpos.config import MachineConfig
from hybridpos.pva import PvaSegment

PRIOR_STEP = 0.01  # δ of one unit of the prior cost: 1 %
CONFIDENT_BELOW, CONFIDENT_ABOVE = 0.2, 0.35  # J_min / J(δ = 0): the bank is trusted fully below, not above
TREND_GAIN = 1.5  # δ̂ = δ_v + TREND_GAIN · memory · (drift rate): δ_v lags a ramp by ≈ 1.5 memories (module doc)
DRIFT_MEMORY_S = 0.1  # forgetting time of the drift rate estimate


def bank_offsets(range_percent: float, step_percent: float) -> np.ndarray:
    """δ_i: 0 and ±k·step up to ±range (fractions), ascending."""
    if not 0.0 < step_percent <= range_percent:
        raise SettingsError(f"'adaptive_step_percent' = {step_percent:g} must be > 0 and <= "
                            f"'adaptive_range_percent' = {range_percent:g}")
    k = int(np.floor(range_percent / step_percent + 1e-9))
    return np.arange(-k, k + 1) * step_percent / 100.0


class ModeScaleTracker:
    """The forgetting cost J over the members and the frequency estimate δ̂ from it (module doc)."""

    def __init__(self, offsets: np.ndarray, mode_hz: float, period_s: float, memory_s: float) -> None:
        self.offsets = offsets
        nyquist_hz = 0.5 / period_s
        band = (0.5 * mode_hz, min(2.0 * mode_hz, 0.9 * nyquist_hz))
        self._sos = butter(2, band, btype="bandpass", fs=1.0 / period_s, output="sos")
        self._zi = np.zeros((len(self._sos), 2, len(offsets)))
        self._sections = [(tuple(float(c) for c in section), zi) for section, zi in zip(self._sos, self._zi)]
        self._offsets = [float(d) for d in offsets]
        self._memory_s = memory_s
        self._forget = float(np.exp(-period_s / memory_s))
        self._forget_slow = float(np.exp(-period_s / (2.0 * memory_s)))
        self._forget_drift = float(np.exp(-period_s / DRIFT_MEMORY_S))
        self._prior = (offsets / PRIOR_STEP) ** 2
        self.cost = np.zeros(len(offsets))
        self._slow_cost = np.zeros(len(offsets))  # the same cost with twice the memory
        self.drift_per_s = 0.0  # dδ/dt estimate
        self._identified = int(np.argmin(np.abs(offsets)))
        self.confidence = 0.0
        self.offset = 0.0

    def update(self, residual: np.ndarray) -> None:
        """One cycle's normalised residuals (one per member) into J and δ̂."""
        x = residual
        for (b0, b1, b2, _, a1, a2), zi in self._sections:  # direct form II transposed per section
            y = b0 * x + zi[0]
            zi[0] = b1 * x - a1 * y + zi[1]
            zi[1] = b2 * x - a2 * y
            x = y
        e = x * x + self._prior
        self.cost *= self._forget
        self.cost += (1.0 - self._forget) * e
        self._slow_cost *= self._forget_slow
        self._slow_cost += (1.0 - self._forget_slow) * e
        J = self.cost.tolist()
        offset, cost = self._vertex(J)
        slow_offset = self._vertex(self._slow_cost.tolist())[0]
        # on a ramp of rate ρ the vertex of memory τ lags by ≈ τ ρ, that of 2τ by ≈ 2τ ρ
        rate = (offset - slow_offset) / self._memory_s
        self.drift_per_s = self._forget_drift * self.drift_per_s + (1.0 - self._forget_drift) * rate
        offset = min(max(offset + TREND_GAIN * self._memory_s * self.drift_per_s, self._offsets[0]),
                     self._offsets[-1])
        ratio = cost / J[self._identified] if J[self._identified] > 0.0 else 1.0
        self.confidence = min(max((CONFIDENT_ABOVE - ratio) / (CONFIDENT_ABOVE - CONFIDENT_BELOW), 0.0), 1.0)
        self.offset = self.confidence * offset

    def _vertex(self, J: list[float]) -> tuple[float, float]:
        """(δ, J) at the vertex of the parabola through the smallest cost and its neighbours."""
        d = self._offsets
        j = J.index(min(J))
        if j == 0 or j == len(J) - 1:
            return d[j], J[j]
        curvature = J[j + 1] - 2.0 * J[j] + J[j - 1]
        if curvature <= 0.0:
            return d[j], J[j]
        h = d[j + 1] - d[j]
        s = min(max(-0.5 * (J[j + 1] - J[j - 1]) / curvature, -0.5), 0.5)  # in steps h
        return d[j] + s * h, J[j] + 0.25 * s * (J[j + 1] - J[j - 1])

    def weights(self) -> np.ndarray:
        """Hat-function weights of the members at δ̂ (scheduled.schedule_weights on the offsets grid)."""
        d, x = self._offsets, self.offset
        w = np.zeros(len(d))
        if len(d) == 1:
            w[0] = 1.0
            return w
        j = min(max(int((x - d[0]) / (d[1] - d[0])), 0), len(d) - 2)
        s = min(max((x - d[j]) / (d[j + 1] - d[j]), 0.0), 1.0)
        w[j], w[j + 1] = 1.0 - s, s
        return w


class _AdaptiveAxisFilter(BankAxisFilter):
    """The bank of one axis' members (kalman_bank.BankAxisFilter), weights from the tracker."""

    def __init__(self, model: StateSpaceModel, signal: str, config: MachineConfig, tuning: KalmanTuning,
                 offsets: np.ndarray, memory_s: float) -> None:
        modes = structural_modes(model)
        self.offsets = offsets if modes else np.zeros(1)
        super().__init__([AxisFilter(moved_model(model, 1.0 + d), signal, config, tuning) for d in self.offsets])
        T = config.timing.control_period_s
        self.tracker = (ModeScaleTracker(self.offsets, modes[0][0], T, memory_s) if modes else None)
        self.lag_s = accelerometer_lag_s(model, modes[0][0]) if modes and signal == "acc" else 0.0
        self.estimator.weights = schedule_weights(0.0, self.offsets.tolist())
        self._tcp = np.zeros((4, len(self.offsets)))  # TCP estimates p* + ê_i at t_k−3 … t_k
        self._sf = np.zeros(2)  # accelerometer at t_k−1, t_k
        self._filled = 0

    def kinematic_residual(self, setpoint_m: float, specific_force_m_s2: float, period_s: float,
                           ) -> np.ndarray | None:
        """r_i at t_k−1 (module doc) once four cycles are in, after this cycle's step."""
        tcp = self._tcp
        tcp[:-1] = tcp[1:]
        tcp[-1] = setpoint_m + self.estimator.member_outputs[:, 0]
        self._sf[0], self._sf[1] = self._sf[1], specific_force_m_s2
        self._filled = min(self._filled + 1, 4)
        if self._filled < 4:
            return None
        a_prev = (tcp[3] - 2.0 * tcp[2] + tcp[1]) / period_s**2  # at t_k−1
        a_prev2 = (tcp[2] - 2.0 * tcp[1] + tcp[0]) / period_s**2  # at t_k−2
        s = self.lag_s / period_s
        return np.asarray((1.0 - s) * a_prev + s * a_prev2 - self._sf[0])


class KalmanAdaptive(KalmanEstimation):
    """Shared body of the adaptive strategies; `models` maps axis index → the nominal machine's model; a
    `memory_s` of 0 takes the class' measured `default_memory_s`."""

    default_memory_s = 0.04

    def __init__(self, config: MachineConfig, models: dict[int, StateSpaceModel], max_hold_cycles: int = 5,
                 tuning: KalmanTuning = DEFAULT_TUNING, offsets: Sequence[float] = tuple(bank_offsets(8.0, 1.0)),
                 memory_s: float = 0.0) -> None:
        super().__init__(config, models, max_hold_cycles, tuning)
        self._sigma = measurement_std(config, self.signal)
        memory_s = memory_s or self.default_memory_s
        self._banks = {a: _AdaptiveAxisFilter(models[a], self.signal, config, tuning, np.asarray(offsets, float),
                                              memory_s) for a in self._axes}
        self._filters = self._banks  # type: ignore[assignment]  # KalmanEstimation.step drives the banks

    @property
    def frequency_offsets(self) -> dict[int, float]:
        """δ̂ per axis with a structural mode (fraction: −0.03 = mode 3 % below the identified one)."""
        return {a: f.tracker.offset for a, f in self._banks.items() if f.tracker is not None}

    def step(self, setpoint: PvaSegment, sensors: SensorFrame) -> tuple[PvaSegment, PvaSegment]:
        out = super().step(setpoint, sensors)
        for axis, f in self._banks.items():
            if f.tracker is None or not f.started or any(self.monitor.excluded(axis)):
                continue  # a measurement left out (a sensor fault): the weights stay as they were
            residual = self._residual(axis, f, setpoint, sensors)
            if residual is not None and np.isfinite(residual).all():
                f.tracker.update(residual)
                f.estimator.weights = f.tracker.weights()
        return out

    def _residual(self, axis: int, f: _AdaptiveAxisFilter, setpoint: PvaSegment, sensors: SensorFrame,
                  ) -> np.ndarray | None:
        """Each member's residual in units of its measurement's noise σ (module doc)."""
        if self.signal == "acc":
            g = contract.GRAVITY_M_S2 if axis == 2 else 0.0
            r = f.kinematic_residual(float(setpoint.start.p[axis]), float(sensors.specific_force_m_s2[axis]) - g,
                                     self.period_s)
            return None if r is None else r / self._sigma[1]
        return f.estimator.innovations[:, 1] / self._sigma[1]


class KalmanAccAdaptive(KalmanAdaptive):
    name, signal = "kalman_acc_adaptive", "acc"
    default_memory_s = 0.04


class KalmanCurrentAdaptive(KalmanAdaptive):
    name, signal = "kalman_current_adaptive", "current"
    default_memory_s = 0.3


def make_adaptive(settings: StrategySettings, config: MachineConfig, models: dict[int, StateSpaceModel],
                  cls: type[KalmanAdaptive]) -> KalmanAdaptive:
    """The adaptive strategy `cls` under `settings` on the nominal machine's models."""
    offsets = bank_offsets(settings.adaptive_range_percent, settings.adaptive_step_percent)
    return cls(config, models, max_hold_cycles=settings.max_hold_cycles, tuning=KalmanTuning.of(settings),
               offsets=tuple(offsets), memory_s=settings.adaptive_memory_s)
