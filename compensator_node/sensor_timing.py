"""Sensor timing: identify a sensor's delay and bandwidth, and shift its samples by a lag difference (ROS-free).

Sensor model (per axis), with the true signal r(t) known on a fine grid (identification: the focal point's
acceleration from tcp_true, the external measuring system, at the physics rate):

    m(t_k) = g · (H_f ∗ r)(t_k − τ) + b,     H_f(s) = 1 / (1 + s/(2π f)),

delay τ, bandwidth f, gain g, offset b (the accelerometer's bias, gravity on z). The first-order filter is
applied exactly on the fine grid (zero-order hold between fine samples) after shifting r by τ (linear
interpolation); (τ, f, g, b) by `scipy.optimize.least_squares`. Below f the sensor acts as the pure delay

    λ = τ + 1/(2π f)     (the phase −ωτ − atan(ω/2πf) ≈ −ωλ),

which is what the 1 kHz estimator can see; τ and f separately are identified less well than λ (their effects
differ only at the third order in ω), so the fit reports both and the compensation uses λ.

Compensation: the Kalman models were identified with the sensor as it was (lag λ_model, stored with the
models). When the machine's sensor is identified again with lag λ_now, the samples are advanced by
Δ = λ_now − λ_model before the estimator sees them, by quadratic Lagrange extrapolation over the last three
samples (δ = Δ/T):

    m̃_k = (δ+1)(δ+2)/2 · m_k − δ(δ+2) · m_k−1 + δ(δ+1)/2 · m_k−2,

exact for signals quadratic over 2T; noise gain √(Σ c²) = 1.08 at δ = 0.05.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import yaml
from scipy.optimize import least_squares
from scipy.signal import lfilter

from hybridpos.errors import BadInputError


@dataclass(frozen=True)
class SensorTiming:
    """Identified timing of one sensor axis: delay τ (s), bandwidth f (Hz), gain, and the fit's RMS residual."""

    delay_s: float
    bandwidth_hz: float
    gain: float
    residual_rms: float

    @property
    def lag_s(self) -> float:
        """Low-frequency lag λ = τ + 1/(2π f)."""
        return self.delay_s + 1.0 / (2.0 * math.pi * self.bandwidth_hz)


def sensor_response(fine_t_s: np.ndarray, reference: np.ndarray, sample_t_s: np.ndarray, delay_s: float,
                    bandwidth_hz: float) -> np.ndarray:
    """(H_f ∗ r)(t − τ) at the sample times; r on the uniform fine grid `fine_t_s`, settled on its first value."""
    dt = float(fine_t_s[1] - fine_t_s[0])
    shifted = np.interp(fine_t_s - delay_s, fine_t_s, reference)
    decay = math.exp(-2.0 * math.pi * bandwidth_hz * dt)
    filtered = lfilter([1.0 - decay], [1.0, -decay], shifted - shifted[0]) + shifted[0]
    return np.asarray(np.interp(sample_t_s, fine_t_s, filtered), dtype=float)


def fit_sensor_timing(fine_t_s: np.ndarray, reference: np.ndarray, sample_t_s: np.ndarray,
                      measured: np.ndarray, bandwidth_guess_hz: float = 500.0) -> SensorTiming:
    """Least-squares (τ, f, g, b) of the sensor model in the module doc."""
    scale = float(np.std(measured)) or 1.0

    def residual(theta: np.ndarray) -> np.ndarray:
        tau, log_f, gain, bias = theta
        model = gain * sensor_response(fine_t_s, reference, sample_t_s, tau, math.exp(log_f)) + bias
        return np.asarray((model - measured) / scale, dtype=float)

    lower, upper = [-2e-3, math.log(5.0), 0.1, -np.inf], [5e-3, math.log(1e5), 10.0, np.inf]
    fits = [least_squares(residual, np.array([tau0, math.log(bandwidth_guess_hz), 1.0,
                                              float(np.mean(measured - reference.mean()))]),
                          bounds=(lower, upper), x_scale=[1e-4, 1, 1, 1]) for tau0 in (0.0, 2e-4)]
    best = min(fits, key=lambda fit: fit.cost)
    tau, log_f, gain, _ = best.x
    return SensorTiming(float(tau), float(math.exp(log_f)), float(gain),
                        float(np.sqrt(np.mean(best.fun**2)) * scale))


def lag_advance_weights(delta_s: float, period_s: float) -> np.ndarray:
    """(c_0, c_1, c_2) of the quadratic Lagrange extrapolation by Δ (samples k, k−1, k−2); Δ < 0 delays."""
    d = delta_s / period_s
    return np.array([(d + 1) * (d + 2) / 2, -d * (d + 2), d * (d + 1) / 2])


class LagCorrector:
    """Advances each of three sensor axes by its own Δ (s); the history starts settled on the first sample."""

    def __init__(self, delta_s: np.ndarray, period_s: float) -> None:
        self.delta_s = np.asarray(delta_s, dtype=float)
        self.active = bool(np.any(self.delta_s != 0.0))
        self._c = np.array([lag_advance_weights(d, period_s) for d in self.delta_s]).T  # (3 taps, 3 axes)
        self._history: np.ndarray | None = None

    def step(self, sample: np.ndarray) -> np.ndarray:
        x = np.asarray(sample, dtype=float)
        if self._history is None or not np.isfinite(self._history).all():
            self._history = np.repeat(x[None, :], 3, axis=0)
        else:
            self._history = np.vstack([x[None, :], self._history[:2]])
        return np.asarray(np.sum(self._c * self._history, axis=0), dtype=float)


def save_timings(path: Path, signal: str, timings: dict[str, SensorTiming], note: str = "") -> Path:
    """Write per-axis timings as YAML (seconds, hertz)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    data = {"signal": signal, "note": note,
            "axes": {axis: {**asdict(t), "lag_s": t.lag_s} for axis, t in timings.items()}}
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def load_timings(path: Path, signal: str) -> dict[str, SensorTiming]:
    """Read a timing file written by `save_timings`; refuses a file for another signal."""
    if not path.is_file():
        raise BadInputError(f"{path}: sensor timing file not found (hybridpos identify --timing)")
    data = yaml.safe_load(path.read_text())
    if not isinstance(data, dict) or data.get("signal") != signal or "axes" not in data:
        raise BadInputError(f"{path}: not a sensor timing file for signal {signal!r}")
    return {axis: SensorTiming(float(v["delay_s"]), float(v["bandwidth_hz"]), float(v["gain"]),
                               float(v["residual_rms"])) for axis, v in data["axes"].items()}
