"""Sensor fault detection for the Kalman strategies (DESIGN §10), ROS-free.

Each axis' estimator has two measurement rows: 0 the linear scale, 1 the accelerometer (kalman_acc) or the drive
current (kalman_current). `FaultMonitor.check` tests both rows every cycle, before the estimator's update, and
says which rows the update may use. Six tests:

1. Non-finite. A NaN/inf reading is left out of the update (bridged by the prediction; WARN, kind nan) for at
   most `max_hold_cycles` cycles; then the row is excluded (ERROR, kind nan) until it has been finite for
   `readmit_cycles` cycles.
2. Flat line (stuck). m_k = |r_k − r_k−1| is the change of the reading, c_k the change the commanded motion
   implies: linear scale |Δp*|; accelerometer |Δa*_f|, a*_f the commanded acceleration low-passed at
   `command_lowpass_hz` (the machine answers a step of a* within its drive bandwidth), counted only while the
   carriage moves (|v| > `moving_speed_m_s`: in stiction nothing accelerates); drive current g |Δa*_f| with
   g = m / K_M (the axis' rigid mass over its motor constant), counted only below 95 % of the current limit
   (a current at its limit is flat). Page's CUSUM
       S_k = max(0, S_k−1 + c_k − m_k / ρ),   ρ = `flat_ratio`
   grows while the reading changes by less than ρ times what the motion implies and stays 0 while it follows.
   The row is stuck when S_k >= E (`flat_scale_m`, `flat_accelerometer_m_s2`, g `flat_current_m_s2`) after at
   least `flat_run_cycles` cycles of S > 0 (one flat sample at an extremum of a reading is no stuck sensor).
   It needs no exactly repeated values: a stuck reading with noise below ρ c_k trips it as well.
3. Jump (the scale). A carriage cannot jump: a reading whose following error scale − p* departs from its linear
   extrapolation by more than `jump_margin` × the fault-free maximum of |Δ²(scale − p*)| / (A_k + a_0) per axis
   (A_k the envelope of the innovation test below: the setpoint's steps of a* T² set Δ² in motion) is left out
   (WARN, kind outlier) and replaced by the extrapolation; a second one in a row (a step that stays) excludes the
   row (ERROR). On y and z only: off the bridge centre x's Δ² grows 4.4 × (see `jump_scale_s2`).
4. Low band. The part of each reading the commanded motion does not explain, in the band below the structure's
   modes, where the machine follows its command and model mismatch is small: ρ = L(scale − p*) for the scale,
   L(specific force − a* (− g on z)) for the accelerometer, L(current − F_fit(v)/K_M − g a*) for the current
   (g = m/K_M), L a 4th-order Butterworth low-pass at `band_hz`. |ρ| above the row's bound per axis (`band_*`,
   `band_margin` × the largest |ρ| of the fault-free runs of the robustness study) excludes the row (ERROR). It
   sees what the innovation test's allowance hides, the slow and proportional faults: a drifting or mis-scaled
   scale, an accelerometer or current with a bias, a drift or a gain error.
5. Innovation. ν = y_k − H z_k|k−1 against the filter's S = H P Hᵀ + R plus an allowance for model error
   σ_m = ε (A_k + a_0), A_k the envelope of the commanded |a*| (peak held, decaying over `envelope_s`): the
   identified models miss most where the machine accelerates, and for a while after. Per row,
       q_k = ν² / (S + σ_m²)  ~ χ²(1),      T_k = Σ of q over the last `window_cycles` cycles  ~ χ²(W).
   q_k above the χ²(1) bound at `false_alarm_probability` leaves that sample out (WARN, kind outlier: bridged);
   a second such sample in a row, or T_k of the accepted samples above the χ²(W) bound, excludes the row
   (ERROR). ε per kind of row and axis (`MonitorSettings`) is the largest |ν| / (A + a_0) measured on fault-free
   runs of the robustness study's machines, so a fault is flagged only beyond the worst model mismatch seen;
   smaller ones are absorbed by the filter's disturbance and bias states.
6. Response (the drive current). The drive's current answers a change of the commanded acceleration in the same
   cycle (its feedforward): regressing the current's second difference Δ²i on that of the command, g Δ²a*, with
   forgetting λ = exp(−T / `response_window_s`),
       N_k = λ N_k−1 + Δ²i_k Δ²a*_k,   D_k = λ D_k−1 + (Δ²a*_k)²,   h = N / (g D),
   over the samples the innovation test accepted and below 95 % of the current limit, gives the same-cycle
   response h: 0.32…0.89 fault-free, 0 for a current late by a cycle or more (its answer comes τ later). Tested
   while D ≥ `response_step_m_s2`² (a step of the commanded jerk, not a rapid's or an arc's slow change); h below
   `response_min` excludes the row (ERROR, kind delay; the window's cycles re-run without it). A late
   current is otherwise hard to tell from model mismatch: its residual −τ di/dt looks like the lag the fixed
   models miss off the bridge centre (the innovation lags the commanded rate by up to 25 ms there, fault-free).
   The accelerometer has no such test: the head's acceleration answers the command through the structure, not in
   the same cycle (fault-free h ≈ 0).
Kinds: the flat line says `stuck`, the response test `delay`; the jump, low-band and innovation tests cannot tell
bias, drift, gain and delay apart, so they say `inconsistent` (`stuck` when the reading has also been flat for
`flat_run_cycles`), and an isolated outlier `outlier`.
An excluded row stays out for the rest of the run (a non-finite one until re-admitted). The samples of the
cycles in which the fault was already visible (the flat run, the low band's rise, the innovation window) reached
the estimator before the test could tell: `onset_cycles` of the event says how many, and the strategy re-runs
those cycles without the row. It then fades its output to the estimate without it (compensator_node.fade). Model
mismatch is model health, not a fault: the mean of q per row over the run goes to the separate health report
(`health`).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

from scipy.stats import chi2

from compensator_node.sample_filter import SampleLowPass
from hybridpos.contract import AXES

SCALE = "linear_scale"
BAND_ORDER = 4  # of the low-band test's Butterworth low-pass


Axes3 = tuple[float, float, float]


@dataclass(frozen=True)
class MonitorSettings:
    """Thresholds of the six tests (module docstring). Measured figures: fault-free runs of `hybridpos study
    robustness` (mousehole and corner r5 at 21 m/min; first mode ±1…5 %, Z slide mass +10…30 %, bridge damping
    ±30/50 %, friction ±30 %, the mode ramp; and the nominal machine with sensor noise off, the accelerometer
    quantised to 20 bits), kalman_acc and kalman_current, per axis; z stands still in those programs, so where its
    figure is far below y's, y's is used."""

    false_alarm_probability: float = 1e-9
    window_cycles: int = 5
    flat_ratio: float = 0.1
    flat_run_cycles: int = 5
    flat_scale_m: float = 1e-4  # above the following error in stiction (tens of µm)
    # fault-free maximum of S after 5 cycles over the robustness study's machines: 0.56 m/s² (corner r5, damping
    # +30 %, at 0.21 s; 0.5 tripped there); a stuck accelerometer mid-notch: 8 ms at 1.0, 12 ms at 1.5 (2.7 × that
    # maximum; on x the innovation test, with its per-axis allowance, sees it first)
    flat_accelerometer_m_s2: float = 1.5
    flat_current_m_s2: float = 4.0  # × g; fault-free maximum 2.0 m/s² (the current follows a* without lag)
    command_lowpass_hz: float = 20.0
    moving_speed_m_s: float = 1e-3
    # the largest fault-free |Δ²(scale − p*)| / (A + a_0) per cycle over the robustness study and the mousehole and
    # r18 corner at 50 m/min at y = 0, ±0.8 m: y 0.61 (friction +30 %; 0.55 off-centre), z 0.04 µm per m/s². x: 0.68
    # at the centre but 2.99 at y = ±0.8 m (41 µm on the mousehole, 64 µm on the corner; not tied to steps of a*),
    # and 3 × that lets a 100 µm spike mid-notch through (bound 102 µm) into the extrapolation, whose next sample
    # then excludes the scale (kalman_acc 73 µm, 9.1 µm with the innovation test bridging it): no jump test on x
    jump_scale_s2: Axes3 = (math.inf, 0.62e-6, 0.62e-6)
    jump_margin: float = 3.0
    band_hz: float = 5.0
    band_margin: float = 2.5
    # the largest fault-free |ρ| per axis: scale x, y 20.9, 74.9 µm (friction +30 %); accelerometer x 0.465
    # (mode −5 %), y 0.233 m/s² (the corner r2 at 50 m/min, nominal machine: it tripped 2.5 × the study's 0.093);
    # current x 0.45 (friction −30 %), y 3.8 (head mass +20 %), z 15.9 m/s² (corner r5, damping −30 %)
    band_scale_m: Axes3 = (2.09e-5, 7.49e-5, 7.49e-5)
    band_accelerometer_m_s2: Axes3 = (0.465, 0.233, 0.233)
    band_current_m_s2: Axes3 = (0.449, 3.83, 15.9)
    envelope_s: float = 0.3
    envelope_floor_m_s2: float = 1.0  # a_0
    # ε per axis, the measured largest |ν|/(A + a_0) rounded up: the scale with the accelerometer 1.46, 2.59 µm
    # (friction +30 %), with the current 1.35, 2.14, 15.3 µm (z: noise off); accelerometer 0.055 (x, mode −5 %),
    # 2.90 (y, friction +30 %), 0.15 (z); current 3.8 (x, mode −5 %), 2.7 (y, head mass +20 %), 47 A (z, noise off);
    # the scale's x with the current 2.0 µm: at 1.5 µm a harmless 100 µm scale spike mid-notch (q 34.6, just below
    # the χ²(1) bound) and the filter's answer to it filled the χ²(5) window and excluded the scale for the run
    allowance_scale_m: Axes3 = (1.6e-6, 2.9e-6, 2.9e-6)
    allowance_scale_current_m: Axes3 = (2.0e-6, 2.4e-6, 1.7e-5)
    allowance_accelerometer: Axes3 = (0.06, 3.0, 0.17)
    allowance_current_a: Axes3 = (4.2, 3.0, 52.0)
    readmit_cycles: int = 20
    response_window_s: float = 0.05
    response_step_m_s2: float = 0.5  # Δ²a* per cycle: a cutting jerk step is 2, a rapid's 0.2
    # the least fault-free h (D at its least) over the robustness study and the mousehole and r18 corner at
    # 50 m/min at y = 0, ±0.8 m: x 0.32 (the mousehole at 0.614 s), y 0.38; a current 2 ms late gives h ≈ 0
    response_min: float = 0.16


@dataclass(frozen=True)
class FaultEvent:
    """One detection (or a re-admission, `kind` None) of one row of one axis, stamped with its cycle."""

    stamp_ns: int
    signal: str
    axis: str
    kind: str | None
    level: int  # 1 WARN (bridged), 2 ERROR (left out: degraded), 0 re-admitted
    message: str
    test: str
    onset_cycles: int = 0  # cycles before this one whose samples already showed the fault


@dataclass
class _Row:
    """The state of the tests of one measurement row."""

    signal: str
    allowance: float  # ε
    flat_limit: float  # E
    band: SampleLowPass  # L
    band_limit: float  # the bound of |ρ|, in the reading's unit
    gain: float = 1.0  # g: change of the reading per m/s² of commanded acceleration (second row)
    saturation: float = math.inf  # |reading| at which it is flat by design (95 % of the current limit)
    inertial: float = 0.0  # the part g a* the measurement y still holds (the current's; the accelerometer's is out)
    band_rise: int = 0  # cycles since |ρ| was last below half its bound
    jump_limit: float = math.inf  # the bound of |Δ²(scale − p*)| per m/s² of A + a_0 (inf: no jump test)
    jump_last: list[float] = field(default_factory=list)  # the last two accepted (or extrapolated) scale − p*
    jump_outlier: bool = False
    response: bool = False  # the response test applies (the drive current)
    response_sums: tuple[float, float] = (0.0, 0.0)  # (N, D)
    previous: float = math.nan  # the reading of the last cycle
    earlier: float = math.nan  # the reading before it (kept for the response test only)
    cusum: float = 0.0
    flat_run: int = 0
    q_window: deque[float] = field(default_factory=deque)
    outlier: bool = False  # the previous sample was an isolated outlier
    nonfinite: int = 0
    finite_again: int = 0
    excluded: str = ""  # the test that excluded the row, "" while it is in use
    q_sum: float = 0.0
    q_count: int = 0


@dataclass
class _Axis:
    rows: tuple[_Row, _Row]
    a_filtered: float = math.nan  # a*_f
    a_commands: tuple[float, float] = (math.nan, math.nan)  # a* of the last two cycles
    p_previous: float = math.nan
    envelope: float = 0.0  # A


class FaultMonitor:
    """The tests of every measurement row of every axis; `events` collects what `check` detected."""

    def __init__(self, second_signal: str, axes: dict[int, tuple[float, float]], period_s: float,
                 max_hold_cycles: int, settings: MonitorSettings = MonitorSettings()) -> None:
        """`second_signal`: accelerometer or drive_current; `axes`: per axis index (g, saturation) of the second
        row — for the accelerometer (1, inf), for the current (m/K_M in A per m/s², 95 % of the current limit)."""
        s = self.settings = settings
        self.max_hold_cycles = max_hold_cycles
        current = second_signal == "drive_current"
        epsilon = s.allowance_current_a if current else s.allowance_accelerometer
        epsilon_scale = s.allowance_scale_current_m if current else s.allowance_scale_m
        flat = s.flat_current_m_s2 if current else s.flat_accelerometer_m_s2
        band = s.band_current_m_s2 if current else s.band_accelerometer_m_s2

        def low_pass() -> SampleLowPass:
            return SampleLowPass(BAND_ORDER, s.band_hz, period_s)

        self._axes = {a: _Axis((_Row(SCALE, epsilon_scale[a], s.flat_scale_m, low_pass(),
                                     s.band_margin * s.band_scale_m[a], jump_limit=s.jump_margin * s.jump_scale_s2[a]),
                                _Row(second_signal, epsilon[a], flat * g, low_pass(), s.band_margin * band[a] * g,
                                     g, saturation, g if current else 0.0, response=current)))
                      for a, (g, saturation) in axes.items()}
        self._lowpass = math.exp(-2.0 * math.pi * s.command_lowpass_hz * period_s)
        self._envelope_decay = math.exp(-period_s / s.envelope_s)
        self._q_bound = float(chi2.isf(s.false_alarm_probability, 1))
        self._t_bound = float(chi2.isf(s.false_alarm_probability, s.window_cycles))
        self._response_decay = math.exp(-period_s / s.response_window_s)
        self._response_cycles = round(s.response_window_s / period_s)
        self.events: list[FaultEvent] = []

    def onset_cycles(self, axis: int, stamp_ns: int) -> int:
        """How many past cycles of `axis` showed a fault excluded in this cycle (0: none to re-run)."""
        return max((e.onset_cycles for e in self.events if e.stamp_ns == stamp_ns and e.level == 2
                    and e.axis == AXES[axis]), default=0)

    def excluded(self, axis: int) -> tuple[bool, bool]:
        """Which rows of `axis` are out of the estimate (a detected fault that is not bridged)."""
        r0, r1 = self._axes[axis].rows
        return bool(r0.excluded), bool(r1.excluded)

    def health(self) -> dict[str, float]:
        """Model health: the mean normalised innovation q per row and axis so far (1 for a consistent filter
        whose allowance is right; far below 1 where the allowance is generous)."""
        return {f"{row.signal}_{AXES[a]}": row.q_sum / row.q_count
                for a, ax in self._axes.items() for row in ax.rows if row.q_count}

    def check(self, axis: int, stamp_ns: int, readings: tuple[float, float], innovation: tuple[float, float],
              innovation_variance: tuple[float, float], p_cmd_m: float, a_cmd_m_s2: float,
              speed_m_s: float, measurements: tuple[float, float] | None = None) -> tuple[int, ...]:
        """The rows the update of `axis` may use at t_k, after testing the raw sensor `readings`, the `innovation`
        and its filter variance (diagonal of S), given the commanded p*, a* and the measured carriage speed.
        `measurements`: y = reading − its known part (scale − p*; specific force − a* (− g); current − the fitted
        friction current), for the low-band test (None: that test is skipped)."""
        ax, s = self._axes[axis], self.settings
        a_previous, p_previous = ax.a_filtered, ax.p_previous
        ax.a_filtered = (a_cmd_m_s2 if math.isnan(a_previous)
                         else self._lowpass * a_previous + (1.0 - self._lowpass) * a_cmd_m_s2)
        ax.p_previous = p_cmd_m
        (a1, a2), ax.a_commands = ax.a_commands, (a_cmd_m_s2, ax.a_commands[0])
        command_step = a_cmd_m_s2 - 2.0 * a1 + a2  # Δ²a* (nan for the first two cycles)
        ax.envelope = max(abs(a_cmd_m_s2), ax.envelope * self._envelope_decay)
        second = ax.rows[1]
        counted = (speed_m_s > s.moving_speed_m_s and not math.isnan(a_previous)
                   and abs(readings[1]) < second.saturation)
        implied = (0.0 if math.isnan(p_previous) else abs(p_cmd_m - p_previous),
                   second.gain * abs(ax.a_filtered - a_previous) if counted else 0.0)
        allowance = ax.envelope + s.envelope_floor_m_s2
        unexplained = ((math.nan, math.nan) if measurements is None
                       else tuple(y - row.inertial * a_cmd_m_s2 for y, row in zip(measurements, ax.rows)))
        return tuple(i for i, row in enumerate(ax.rows)
                     if self._row_usable(row, AXES[axis], stamp_ns, readings[i], implied[i], unexplained[i],
                                         innovation[i], innovation_variance[i] + (row.allowance * allowance) ** 2,
                                         allowance, command_step))

    def _report(self, row: _Row, axis: str, stamp_ns: int, kind: str | None, level: int, test: str,
                what: str, onset_cycles: int = 0) -> None:
        self.events.append(FaultEvent(stamp_ns, row.signal, axis, kind, level, f"{row.signal} {axis}: {what}", test,
                                      onset_cycles))

    def _row_usable(self, row: _Row, axis: str, stamp_ns: int, reading: float, implied: float, unexplained: float,
                    nu: float, variance: float, motion_m_s2: float, command_step: float) -> bool:
        previous, row.previous = row.previous, reading
        earlier = row.earlier
        if row.response:
            row.earlier = previous
        if not math.isfinite(reading):
            return self._nonfinite(row, axis, stamp_ns)
        if row.excluded:
            if row.excluded == "non-finite":
                row.finite_again += 1
                if row.finite_again >= self.settings.readmit_cycles:
                    row.excluded, row.nonfinite = "", 0
                    self._report(row, axis, stamp_ns, None, 0, "non-finite",
                                 f"finite for {row.finite_again} cycles: back in the estimate")
                    return True
            return False
        row.nonfinite = 0
        if math.isfinite(previous) and self._flat(row, abs(reading - previous), implied):
            row.excluded = "flat line"
            self._report(row, axis, stamp_ns, "stuck", 2, row.excluded,
                         f"stuck: changed by less than {self.settings.flat_ratio:g} of what the commanded motion "
                         f"implies for {row.flat_run} cycles (CUSUM {row.cusum:.3g}); left out of the estimate",
                         row.flat_run)
            return False
        if (math.isfinite(row.jump_limit + unexplained)
                and not self._jump_ok(row, axis, stamp_ns, unexplained, row.jump_limit * motion_m_s2)):
            return False
        if math.isfinite(unexplained) and not self._band_ok(row, axis, stamp_ns, unexplained):
            return False
        return (self._innovation_ok(row, axis, stamp_ns, nu, variance)
                and (not row.response
                     or self._response_ok(row, axis, stamp_ns, reading, previous, earlier, command_step)))

    def _nonfinite(self, row: _Row, axis: str, stamp_ns: int) -> bool:
        row.finite_again = 0
        row.jump_last.clear()  # the jump test starts again from the next two finite samples
        if row.excluded:
            return False
        row.nonfinite += 1
        if row.nonfinite == 1:
            self._report(row, axis, stamp_ns, "nan", 1, "non-finite", "not finite: bridged by the prediction")
        if row.nonfinite > self.max_hold_cycles:
            row.excluded = "non-finite"
            self._report(row, axis, stamp_ns, "nan", 2, row.excluded,
                         f"not finite for {row.nonfinite} cycles (max_hold_cycles = {self.max_hold_cycles}): left "
                         "out of the estimate until it is finite again")
        return False

    def _flat(self, row: _Row, change: float, implied: float) -> bool:
        s = self.settings
        row.cusum = max(0.0, row.cusum + implied - change / s.flat_ratio)
        row.flat_run = row.flat_run + 1 if row.cusum > 0.0 else 0
        return row.flat_run >= s.flat_run_cycles and row.cusum >= row.flat_limit > 0.0

    def _guess(self, row: _Row, kind: str = "inconsistent") -> str:
        """The kind a test reports (module doc): `stuck` when the reading has also been flat, else `kind` (a test
        that cannot tell bias, drift, gain and delay apart: inconsistent)."""
        return "stuck" if row.flat_run >= self.settings.flat_run_cycles else kind

    def _jump_ok(self, row: _Row, axis: str, stamp_ns: int, unexplained: float, limit: float) -> bool:
        """The scale's Δ² within its bound; a sample beyond it is left out (WARN) and stands in the history as its
        linear extrapolation, so a spike is one outlier and a step that stays is a second one in a row (ERROR)."""
        last = row.jump_last
        if len(last) < 2:
            last.append(unexplained)
            return True
        predicted = 2.0 * last[-1] - last[-2]
        jump = unexplained - predicted
        if abs(jump) <= limit:
            last[:] = [last[-1], unexplained]
            row.jump_outlier = False
            return True
        last[:] = [last[-1], predicted]
        what = (f"moved {jump * 1e6:.3g} µm off its extrapolation in one cycle (bound {limit * 1e6:.3g} µm, "
                f"{self.settings.jump_margin:g} × the fault-free maximum at this acceleration)")
        if not row.jump_outlier:
            row.jump_outlier = True
            self._report(row, axis, stamp_ns, "outlier", 1, "jump", f"outlier: {what}; sample left out")
            return False
        row.excluded = "jump"
        self._report(row, axis, stamp_ns, self._guess(row), 2, row.excluded,
                     f"a second outlier in a row: {what}; left out of the estimate", 1)
        return False

    def _band_ok(self, row: _Row, axis: str, stamp_ns: int, unexplained: float) -> bool:
        """|ρ| within its bound; above it the row is excluded (the cycles of its rise re-run without it)."""
        rho = row.band.step(unexplained)
        row.band_rise = 0 if abs(rho) < 0.5 * row.band_limit else row.band_rise + 1
        if abs(rho) <= row.band_limit:
            return True
        row.excluded = "low band"
        unit = "m" if row.signal == SCALE else ("m/s²" if row.inertial == 0.0 else "A")
        self._report(row, axis, stamp_ns, self._guess(row), 2, row.excluded,
                     f"departs from the commanded motion below {self.settings.band_hz:g} Hz by {rho:.3g} {unit} "
                     f"(bound {row.band_limit:.3g} {unit}, {self.settings.band_margin:g} × the fault-free maximum); "
                     "left out of the estimate", row.band_rise)
        return False

    def _innovation_ok(self, row: _Row, axis: str, stamp_ns: int, nu: float, variance: float) -> bool:
        """An isolated outlier is left out (bridged); a second one in a row, or a window of accepted samples
        above the χ²(W) bound, excludes the row."""
        q = nu * nu / variance
        row.q_sum += q
        row.q_count += 1
        if q > self._q_bound:
            if not row.outlier:
                row.outlier = True
                self._report(row, axis, stamp_ns, "outlier", 1, "innovation",
                             f"outlier: NIS {q:.3g} above the χ²(1) bound {self._q_bound:.3g} (model-error "
                             "allowance included); sample left out")
                return False
            row.excluded = "innovation"
            self._report(row, axis, stamp_ns, self._guess(row), 2, row.excluded,
                         f"two outliers in a row (NIS {q:.3g} above the χ²(1) bound {self._q_bound:.3g}, model-error "
                         "allowance included); left out of the estimate", 1)
            return False
        row.outlier = False
        window = row.q_window
        window.append(q)
        if len(window) > self.settings.window_cycles:
            window.popleft()
        total = sum(window)
        if total > self._t_bound:
            row.excluded = "innovation"
            self._report(row, axis, stamp_ns, self._guess(row), 2, row.excluded,
                         f"innovation inconsistent: NIS {total:.3g} over {len(window)} cycles above the χ²"
                         f"({self.settings.window_cycles}) bound {self._t_bound:.3g} (model-error allowance "
                         "included); left out of the estimate", len(window) - 1)
            return False
        return True

    def _response_ok(self, row: _Row, axis: str, stamp_ns: int, reading: float, previous: float, earlier: float,
                     command_step: float) -> bool:
        """The same-cycle response h of the current to the command at or above its bound while D is large enough
        to tell; below it the row is excluded."""
        reading_step = reading - 2.0 * previous + earlier
        if (not math.isfinite(reading_step + command_step)
                or max(abs(reading), abs(previous), abs(earlier)) >= row.saturation):
            return True
        decay = self._response_decay
        num, den = row.response_sums
        row.response_sums = num, den = (decay * num + reading_step * command_step,
                                        decay * den + command_step * command_step)
        s = self.settings
        if den < s.response_step_m_s2 ** 2 or num >= s.response_min * row.gain * den:
            return True
        row.excluded = "response"
        self._report(row, axis, stamp_ns, self._guess(row, "delay"), 2, row.excluded,
                     f"late: answers a step of the commanded acceleration with {num / (row.gain * den):.2g} of it in "
                     f"the same cycle (bound {s.response_min:g}); left out of the estimate", self._response_cycles)
        return False
