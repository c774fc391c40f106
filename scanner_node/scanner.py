"""The scanner core (ROS-free): field-limited deflection and the TCP sum at every fine time.

`ideal` mode (the paper): massless and infinitely fast; the realised deflection is the commanded one,
interpolated with the quintic Hermite of the two-point PVA command at every `scanner_period_s`, clamped to
the field ±`field_half_width_m` per axis. TCP = tcp_true + deflection at the fine times of tcp_true.

`dynamic` mode (a galvo head): per axis ẍ + 2ζω ẋ + ω² x = ω² u(t − τ), integrated exactly at every
`scanner_period_s` h (scanner_node.galvo) with u the quintic Hermite of the command, clamped to the field,
and τ the transport delay (the command of earlier cycles is kept for it; before the first command the
scanner rests at 0). The realised deflection x is clamped to the field as well (an overshoot stops at its
edge) and interpolated linearly from the h-grid to the fine times of tcp_true.
Saturation (both modes): time during which, on any axis, the command is beyond the field (or, dynamic, the
response is); `saturation_onsets` counts the entries into that state.

A stuck axis (an injected `scanner` fault, DESIGN §10) stays where it is from `start_s` for `duration_s`: its
realised deflection holds the value of the first fine time at or after the start (dynamic: the galvo's state
rests there too). The head's position-error monitor compares the realised deflection with what the head
should realise (the ideal or dynamic response to the command); a difference beyond `STUCK_TOLERANCE_M` is a
`ScannerFault` naming axis, stamp and deflection: the run ends with a controlled stop.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from hybridpos.config import Fault, MachineConfig
from hybridpos.contract import AXES, NS_PER_S, SCANNER_COMMAND, SCANNER_JOINTS, seconds_to_ns
from hybridpos.diagnostics import ERROR, WARN, StatusLog
from hybridpos.errors import HybridposError, RunFailed
from hybridpos.pva import PvaSegment
from hybridpos.recording import Diagnostic
from scanner_node.galvo import GalvoDynamics
from scanner_node.ideal_kernel import ideal_period, ideal_run

STUCK_TOLERANCE_M = 1e-6  # position-error monitor: realised vs expected deflection


class ScannerFault(RunFailed):
    """A stuck scanner axis: controlled stop. `axis`, `kind` and `stamp_ns` say what and when."""

    def __init__(self, message: str, *, axis: str, kind: str, stamp_ns: int) -> None:
        super().__init__(message)
        self.axis, self.kind, self.stamp_ns = axis, kind, stamp_ns

    def status(self, log: StatusLog) -> Diagnostic:
        """The fault status (DESIGN §10) scanner_node publishes before it stops."""
        return log.fault(self.stamp_ns, ERROR, "scanner", self.axis, self.kind, str(self), "position error")


class StuckAxes:
    """The stuck-axis faults of the scanner: hold each axis' deflection while its fault is active."""

    def __init__(self, faults: Sequence[Fault]) -> None:
        self._faults = [(AXES.index(f.axis), seconds_to_ns(f.start_s),
                         None if f.duration_s is None else seconds_to_ns(f.start_s + f.duration_s))
                        for f in faults if f.signal == "scanner"]
        self._held: dict[int, float] = {}

    def __bool__(self) -> bool:
        return bool(self._faults)

    def apply(self, times_ns: np.ndarray, deflection_m: np.ndarray) -> np.ndarray:
        """The deflection (n, 3) at absolute `times_ns` (n,) with the stuck axes held (a new array)."""
        out = deflection_m.copy()
        for i, (axis, start, end) in enumerate(self._faults):
            on = (times_ns >= start) & (times_ns < end if end is not None else True)
            if not on.any():
                continue
            if i not in self._held:
                self._held[i] = float(out[np.argmax(on), axis])
            out[on, axis] = self._held[i]
        return out


@dataclass(frozen=True, slots=True)
class ScannerOutput:
    state_m: np.ndarray  # (3,) realised deflection at t_k
    tcp_actual_m: np.ndarray  # (n, 3) at the fine times of tcp_true
    saturated_time_s: float  # time within (t_k−1, t_k] spent at the field limit
    commanded_peak_m: np.ndarray  # (3,) largest |commanded deflection| in the period
    saturation_onsets: int = 0  # entries into saturation within (t_k−1, t_k]


@dataclass(frozen=True)
class ScannerRun:
    """The scanner over consecutive cycles (Scanner.run)."""

    state_m: np.ndarray  # (K, 3) realised deflection at each t_k of the cycles done
    tcp_actual_m: np.ndarray  # (Σ n, 3) at the fine times of tcp_true of those cycles
    statuses: list[tuple[int, Diagnostic]]  # (cycle, status), in the order scanner_node publishes them
    stop: tuple[int, HybridposError] | None  # the cycle at which the scanner stopped the run, and why


class Scanner:
    """Steps the scanner over (t_k−1, t_k] under the command for [t_k−1, t_k] (None at k = 0: at rest)."""

    def __init__(self, config: MachineConfig) -> None:
        sc = config.scanner
        self.mode = sc.mode
        self.field_half_width_m = np.array(sc.field_half_width_m)
        self.period_s = config.timing.control_period_s
        self._period_ns = config.timing.control_period_ns
        steps = config.timing.scanner_steps_per_cycle
        self._dt = self.period_s / steps
        self._tau = self._dt * np.arange(1, steps + 1)  # scanner steps in (t_k−1, t_k]
        self._was_saturated = False
        self._powers_of, self._powers_s = -1.0, np.zeros(5)
        self.saturated_s = 0.0  # cumulative, reported on /diagnostics
        self.saturation_onsets = 0
        self._stuck = StuckAxes(config.faults)
        if self.mode == "dynamic":
            self._grid_ns = round(self._dt * NS_PER_S) * np.arange(steps + 1)  # t_k−1 + i h, i = 0 … N
            self._delay_ns = round(sc.delay_s * NS_PER_S)
            self._history: deque[PvaSegment] = deque(maxlen=math.ceil(self._delay_ns / self._period_ns) + 2)
            self._galvo = GalvoDynamics(sc.natural_frequency_hz, sc.damping_ratio, self._dt, steps)

    def step(self, command: PvaSegment | None, tcp_time_s: np.ndarray, tcp_true_m: np.ndarray) -> ScannerOutput:
        """`tcp_time_s` are the fine times relative to t_k, in (−T, 0]."""
        out = self._step(command, tcp_time_s, tcp_true_m)
        self.saturated_s += out.saturated_time_s
        self.saturation_onsets += out.saturation_onsets
        return out

    def run(self, commands: Sequence[PvaSegment | None], tcp_time_s: Sequence[np.ndarray],
            tcp_true_m: Sequence[np.ndarray], stamps_ns: Sequence[int], log: StatusLog) -> ScannerRun:
        """`step` and `reports` over consecutive cycles (the batch engine: nothing in its loop reads the scanner),
        up to the cycle at which the scanner stops the run (a stuck axis: its fault status is the last one; a
        command that is not finite). In ideal mode without stuck axes, from rest (command None first), one
        compiled call (scanner_node.ideal_kernel, the numbers of `step`); otherwise cycle by cycle."""
        rest = [c for c in commands[1:] if c is not None]
        durations = {c.duration_s for c in rest}
        if (self.mode != "ideal" or self._stuck or not commands or commands[0] is not None
                or len(rest) < len(commands) - 1 or len(durations) > 1 or len({len(t) for t in tcp_time_s}) != 1):
            return self._run_steps(commands, tcp_time_s, tcp_true_m, stamps_ns, log)
        first = self.step(None, tcp_time_s[0], tcp_true_m[0])
        k_rest, n = len(rest), len(tcp_time_s[0])
        ends = np.array([(c.start.p, c.start.v, c.start.a, c.end.p, c.end.v, c.end.a) for c in rest],
                        dtype=float).reshape(k_rest, 6, 3)
        actual, state, peak = np.empty((k_rest, n, 3)), np.empty((k_rest, 3)), np.empty((k_rest, 3))
        steps, onsets = np.zeros(k_rest, dtype=np.int64), np.zeros(k_rest, dtype=np.int64)
        done, self._was_saturated = ideal_run(
            ends, self._powers(durations.pop() if durations else self.period_s), self._tau,
            np.array(tcp_time_s[1:], dtype=float).reshape(k_rest, n), self.period_s, self.field_half_width_m,
            self._was_saturated, np.array(tcp_true_m[1:], dtype=float).reshape(k_rest, n, 3), actual, state, peak,
            steps, onsets)
        statuses: list[tuple[int, Diagnostic]] = []
        for i in np.flatnonzero(steps[:done]).tolist():  # the cycles with saturation: counters and statuses
            out = ScannerOutput(state[i], actual[i], float(steps[i]) * self._dt, peak[i], int(onsets[i]))
            self.saturated_s += out.saturated_time_s
            self.saturation_onsets += out.saturation_onsets
            statuses += [(i + 1, d) for d in self.reports(out, stamps_ns[i + 1], log)]
        stop: tuple[int, HybridposError] | None = None
        if done < k_rest:  # a command that is not finite: step says so
            stop = self._run_steps(commands[done + 1:done + 2], tcp_time_s[done + 1:], tcp_true_m[done + 1:],
                                   stamps_ns[done + 1:], log).stop
            stop = None if stop is None else (done + 1, stop[1])
        return ScannerRun(np.concatenate([first.state_m[None], state[:done]]),
                          np.concatenate([first.tcp_actual_m, actual[:done].reshape(-1, 3)]), statuses, stop)

    def _run_steps(self, commands: Sequence[PvaSegment | None], tcp_time_s: Sequence[np.ndarray],
                   tcp_true_m: Sequence[np.ndarray], stamps_ns: Sequence[int], log: StatusLog) -> ScannerRun:
        """`run` cycle by cycle, as scanner_node steps."""
        states, actual, statuses = [np.zeros((0, 3))], [np.zeros((0, 3))], []
        stop: tuple[int, HybridposError] | None = None
        for k, (command, t, x) in enumerate(zip(commands, tcp_time_s, tcp_true_m)):
            try:
                out = self.step(command, t, x)
            except ScannerFault as exc:
                statuses.append((k, exc.status(log)))
                stop = (k, exc)
                break
            except HybridposError as exc:
                stop = (k, exc)
                break
            states.append(out.state_m[None])
            actual.append(out.tcp_actual_m)
            statuses += [(k, d) for d in self.reports(out, stamps_ns[k], log)]
        return ScannerRun(np.concatenate(states), np.concatenate(actual), statuses, stop)

    def reports(self, out: ScannerOutput, stamp_ns: int, log: StatusLog) -> list[Diagnostic]:
        """The /diagnostics statuses of the cycle stamped t_k (the node and the batch engine alike)."""
        if out.saturated_time_s <= 0:
            return []
        status = log.report(stamp_ns, WARN, "saturation", "scanner command beyond the field",
                            {"saturated_time_s": f"{self.saturated_s:.6f}",
                             "saturation_onsets": str(self.saturation_onsets),
                             "commanded_peak_m": " ".join(f"{v:.6f}" for v in out.commanded_peak_m)})
        return [] if status is None else [status]

    def _step(self, command: PvaSegment | None, tcp_time_s: np.ndarray, tcp_true_m: np.ndarray) -> ScannerOutput:
        if command is None:
            zero = np.zeros(3)
            return ScannerOutput(zero, tcp_true_m.copy(), 0.0, zero)
        ends = np.array([command.start.p, command.start.v, command.start.a, command.end.p, command.end.v,
                         command.end.a])
        if not np.isfinite(ends).all():
            raise RunFailed(f"{SCANNER_COMMAND.name} stamped {command.t0_ns} ns is not finite "
                            f"({command.start.p.tolist()} -> {command.end.p.tolist()}); controlled stop")
        if self.mode == "dynamic":
            return self._step_dynamic(command, tcp_time_s, tcp_true_m)
        deflection, state, peak = np.empty((len(tcp_time_s), 3)), np.empty(3), np.empty(3)
        steps, onsets, self._was_saturated = ideal_period(
            ends, self._powers(command.duration_s), self._tau, tcp_time_s, self.period_s, self.field_half_width_m,
            self._was_saturated, deflection, state, peak)
        if self._stuck:  # tcp_time_s ends at 0: the last fine sample is the state at t_k
            times_ns = command.t0_ns + self._period_ns + np.round(tcp_time_s * NS_PER_S).astype(np.int64)
            deflection = self._realised(times_ns, deflection)
            state = deflection[-1]
        return ScannerOutput(state, tcp_true_m + deflection, float(steps) * self._dt, peak, onsets)

    def _powers(self, duration_s: float) -> np.ndarray:
        """T, T², … T⁵ of a command's duration, as PvaSegment.coefficients computes them (cached)."""
        if duration_s != self._powers_of:
            T = duration_s
            self._powers_of, self._powers_s = T, np.array([T, T**2, T**3, T**4, T**5])
        return self._powers_s

    def _realised(self, times_ns: np.ndarray, expected_m: np.ndarray) -> np.ndarray:
        """The deflection with the stuck axes held; ScannerFault where it leaves the expected one."""
        realised = self._stuck.apply(times_ns, expected_m)
        off = np.abs(realised - expected_m) > STUCK_TOLERANCE_M
        if off.any():
            i, j = np.argwhere(off)[0]
            stamp_ns = -(-int(times_ns[i]) // self._period_ns) * self._period_ns
            raise ScannerFault(
                f"scanner axis {SCANNER_JOINTS[j]} stuck at {realised[i, j] * 1e3:.4f} mm: it should be at "
                f"{expected_m[i, j] * 1e3:.4f} mm at {int(times_ns[i])} ns (cycle stamped {stamp_ns} ns); "
                "controlled stop", axis=AXES[j], kind="stuck", stamp_ns=stamp_ns)
        return realised

    def _onsets(self, saturated: np.ndarray) -> int:
        """Entries into saturation in this period's steps, continuing the previous period's last step."""
        flags = np.concatenate([[self._was_saturated], saturated])
        self._was_saturated = bool(flags[-1])
        return int(np.count_nonzero(flags[1:] & ~flags[:-1]))

    def _delayed_command(self, command: PvaSegment) -> np.ndarray:
        """u(t − τ) at the grid t_k−1 + i h, i = 0 … N (N+1, 3): each time in (t_j, t_j+1] uses the command of
        cycle j (DESIGN §3); cycles before the first command are at rest at 0."""
        self._history.append(command)
        times_ns = command.t0_ns + self._grid_ns - self._delay_ns
        cycle_start_ns = (-((-times_ns) // self._period_ns) - 1) * self._period_ns  # t_j with t in (t_j, t_j+1]
        u = np.zeros((len(times_ns), 3))
        for seg in self._history:
            sel = cycle_start_ns == seg.t0_ns
            if sel.any():
                u[sel] = seg.positions((times_ns[sel] - seg.t0_ns) / NS_PER_S)
        return u

    def _step_dynamic(self, command: PvaSegment, tcp_time_s: np.ndarray, tcp_true_m: np.ndarray) -> ScannerOutput:
        limit = self.field_half_width_m
        wanted = self._delayed_command(command)
        x = self._galvo.advance(np.clip(wanted, -limit, limit))
        saturated = np.any((np.abs(wanted[1:]) > limit) | (np.abs(x[1:]) > limit), axis=1)
        realised = np.clip(x, -limit, limit)
        if self._stuck:
            held = self._realised(command.t0_ns + self._grid_ns, realised)
            moved = held[-1] != realised[-1]
            self._galvo.state[moved] = np.column_stack([held[-1, moved], np.zeros(int(moved.sum()))])
            realised = held
        grid_s = self._grid_ns / NS_PER_S
        t_s = tcp_time_s + self.period_s
        deflection = np.column_stack([np.interp(t_s, grid_s, realised[:, j]) for j in range(3)])
        peak = np.max(np.abs(command.positions(self._tau)), axis=0)
        return ScannerOutput(realised[-1], tcp_true_m + deflection, float(np.count_nonzero(saturated)) * self._dt,
                             peak, self._onsets(saturated))
