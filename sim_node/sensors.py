"""Sensor models of the plant (ROS-free, seeded): linear scales, accelerometer, drive current.

* Linear scale: the drive joint's position, i.e. the carriage against its own guide body (which itself
  deflects), plus white noise (std σ_s) and quantised to the resolution; velocity is the joint velocity.
* Accelerometer at the scanner head: specific force (gravity included, machine axes), low-passed at the
  sensor bandwidth f_a (first order, at the physics rate), plus a constant bias and white noise of density
  ρ over the output band 0 … f_s/2 (the sensor's decimation filter): std ρ √(f_s/2), f_s the control rate;
  quantised to the resolution (the ADXL355's 20-bit output).
  Its fine samples are MuJoCo's at the start of each physics step (one step, 0.1 ms, of transport delay).
* Drive current: the motor current plus white noise (std σ_i), quantised to the ADC resolution.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from hybridpos.config import Sensors


@numba.njit(cache=True, nogil=True)
def _readings(true: np.ndarray, noise: np.ndarray, std: np.ndarray, step: np.ndarray, noisy: bool) -> np.ndarray:
    """Rows of `true` (k, 3) plus std[row] · noise (when noisy), quantised to step[row] (none when 0)."""
    out = np.empty_like(true)
    for row in range(true.shape[0]):
        for a in range(3):
            x = true[row, a] + std[row] * noise[row, a] if noisy else true[row, a]
            out[row, a] = np.rint(x / step[row]) * step[row] if step[row] > 0 else x
    return out


class SensorModel:
    """Turns the true signals of one control period into the published readings."""

    def __init__(self, sensors: Sensors, control_period_s: float, physics_period_s: float) -> None:
        self.config = sensors
        self.noise_enabled = sensors.noise_enabled
        self._rng = np.random.default_rng(sensors.seed)
        # y_j = y_j−1 + β (x_j − y_j−1) over the n fine samples: y_n = (1−β)^n y_0 + Σ_j β (1−β)^(n−1−j) x_j
        n = round(control_period_s / physics_period_s)
        decay = math.exp(-2.0 * math.pi * sensors.accelerometer_bandwidth_hz * physics_period_s)
        self._weights = (1.0 - decay) * decay ** np.arange(n - 1, -1, -1)
        self._decay_n = decay**n
        self._acc_filtered: np.ndarray | None = None
        self.accelerometer_noise_std_m_s2 = sensors.accelerometer_noise_density_m_s2_rthz * math.sqrt(
            0.5 / control_period_s
        )
        self._bias = np.asarray(sensors.accelerometer_bias_m_s2, dtype=float)
        # per reading row (scale position, accelerometer, drive current): noise std and resolution (0: none)
        self._std = np.array([sensors.scale_noise_std_m, self.accelerometer_noise_std_m_s2,
                              sensors.current_noise_std_a])
        self._step = np.array([sensors.scale_resolution_m, sensors.accelerometer_resolution_m_s2,
                               sensors.current_resolution_a])

    def filter_acceleration(self, specific_force_m_s2: np.ndarray) -> np.ndarray:
        """First-order low-pass of the fine samples (n, 3); the filter starts settled on the first sample."""
        if self._acc_filtered is None:
            self._acc_filtered = specific_force_m_s2[0]
        self._acc_filtered = self._decay_n * self._acc_filtered + self._weights @ specific_force_m_s2
        return self._acc_filtered

    def measure(
        self,
        position_m: np.ndarray,
        velocity_m_s: np.ndarray,
        specific_force_m_s2: np.ndarray,
        current_a: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(scale position, scale velocity, accelerometer, drive current) from the true values."""
        true = np.array([position_m, self.filter_acceleration(specific_force_m_s2), current_a])
        pos, acc, cur = self.readings(true[None])[0]
        return pos, velocity_m_s.copy(), acc, cur

    def readings(self, true: np.ndarray) -> np.ndarray:
        """Per cycle (K, 3, 3): the readings of (scale position, filtered specific force, drive current); the bias,
        noise (drawn in cycle order, as K `measure` calls do) and quantisation added."""
        true = true.copy()
        true[:, 1] += self._bias
        count = len(true)
        noise = self._rng.standard_normal((count, 3, 3)) if self.noise_enabled else true
        rows = (count * 3, 3)
        return _readings(true.reshape(rows), noise.reshape(rows), np.tile(self._std, count),
                         np.tile(self._step, count), self.noise_enabled).reshape(count, 3, 3)
