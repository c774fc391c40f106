"""Per-axis Kalman estimator of the TCP error (ROS-free), in two forms that give the same estimates.

Symbols as in filterpy: state z, transition F, input matrix G (filterpy's B), measurement H, noise Q, R,
gain K, covariance P. The identified model x_{k+1} = A x_k + B u_k, y_k = C x_k (strictly proper) is
augmented with the disturbance model:
  d   random-walk force (friction residue, process forces), entering through the column b_d (and d_d on the
      measurements):  d_{k+1} = d_k + w_d,  Var w_d = q_d²;
  β   bias of one measurement (the accelerometer's; gravity is removed in the model's output definition):
      β_{k+1} = β_k + w_β,  Var w_β = q_β².

    z = (x, d, β),   F = [[A, b_d, 0], [0, 1, 0], [0, 0, 1]],   G = [B; 0; 0],
    H = [C_meas, d_d, e_β],   H_err = [C_err, d_d,err, 0],
    Q = blockdiag(σ_u² B Bᵀ, q_d², q_β²)   (model noise enters like the input),   R = diag(σ_meas²).

Cycle k, with the measurement y_k stamped t_k and the known input u_k for [t_k, t_k+1]:
    update   z_k|k = z_k|k−1 + K (y_k − H z_k|k−1)
    predict  z_k+1|k = F z_k|k + G u_k,   z_k+2|k = F z_k+1|k + G u_k  (input held one more period)
    outputs  ê_k = H_err z_k|k,  ê_k+1 = H_err z_k+1|k,  ê_k+2 = H_err z_k+2|k.
`FullEstimator` runs filterpy's KalmanFilter (time-varying P, K). `SteadyStateEstimator` uses the limit gain
K = P Hᵀ (H P Hᵀ + R)⁻¹ with the prior covariance P from `scipy.linalg.solve_discrete_are(Fᵀ, Hᵀ, Q, R)`,
and folds update and predictions into one matrix product per cycle. A cycle without a valid measurement
skips the update (`hold`).

Fewer measurements (a faulty sensor left out, DESIGN §10): `step(y, u, rows)` updates with the listed rows of
H only, with the steady-state gain of that reduced H (`reduced_gain`): the disturbance states only the left-out
rows see keep their estimate (gain 0), the others get the DARE gain of the reduced system. The innovation
ν = y − H z_k|k−1 has the covariance S = H P Hᵀ + R (`innovation`, `innovation_covariance`), what
compensator_node.fault_monitor tests it against.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from filterpy.kalman import KalmanFilter
from scipy.linalg import solve_discrete_are

from compensator_node.statespace import StateSpaceModel


@dataclass(frozen=True)
class NoiseModel:
    """Standard deviations per cycle: measurements, input-like model noise, disturbance increments."""

    measurement_std: tuple[float, ...]
    input_std: float
    force_step_std: float
    bias_step_std: float


@dataclass(frozen=True)
class AugmentedSystem:
    F: np.ndarray
    G: np.ndarray
    H: np.ndarray
    H_err: np.ndarray
    Q: np.ndarray
    R: np.ndarray
    model_order: int

    @property
    def dim(self) -> int:
        return int(self.F.shape[0])


def augment(model: StateSpaceModel, measured: tuple[str, ...], error_output: str, disturbance_b: np.ndarray,
            noise: NoiseModel, disturbance_d: np.ndarray | None = None, bias_output: str | None = None,
            ) -> AugmentedSystem:
    """The augmented (x, d, β) system for the named measured outputs and the estimated error output."""
    if np.any(model.D[[model.output_index(o) for o in measured]] != 0):
        raise ValueError("the estimator needs a strictly proper model on its measured outputs (D = 0)")
    n, m = model.order, model.B.shape[1]
    rows = [model.output_index(o) for o in measured]
    has_bias = bias_output is not None
    dim = n + 1 + int(has_bias)
    F = np.eye(dim)
    F[:n, :n] = model.A
    F[:n, n] = disturbance_b
    G = np.zeros((dim, m))
    G[:n] = model.B
    H = np.zeros((len(rows), dim))
    H[:, :n] = model.C[rows]
    H[:, n] = 0.0 if disturbance_d is None else np.asarray(disturbance_d)[rows]
    if has_bias:
        H[measured.index(bias_output), n + 1] = 1.0
    H_err = np.zeros((1, dim))
    H_err[0, :n] = model.C[model.output_index(error_output)]
    H_err[0, n] = 0.0 if disturbance_d is None else np.asarray(disturbance_d)[model.output_index(error_output)]
    Q = np.zeros((dim, dim))
    Q[:n, :n] = noise.input_std**2 * model.B @ model.B.T
    Q[n, n] = noise.force_step_std**2
    if has_bias:
        Q[n + 1, n + 1] = noise.bias_step_std**2
    R = np.diag(np.asarray(noise.measurement_std, dtype=float) ** 2)
    return AugmentedSystem(F, G, H, H_err, Q, R, n)


def steady_state_gain(system: AugmentedSystem) -> tuple[np.ndarray, np.ndarray]:
    """(K, P): limit gain and prior covariance, P from the discrete algebraic Riccati equation."""
    P = solve_discrete_are(system.F.T, system.H.T, system.Q, system.R)
    K = P @ system.H.T @ np.linalg.inv(system.H @ P @ system.H.T + system.R)
    return K, P


def reduced_gain(system: AugmentedSystem, rows: tuple[int, ...]) -> np.ndarray:
    """The steady-state gain (dim, p) of an update with the measurement rows `rows` only (zero columns for the
    others). Disturbance states that the kept rows do not see, neither directly (H) nor through the model (F),
    are left out of the Riccati equation (undetectable random walks there) and get gain 0: they keep their last
    estimate."""
    gain = np.zeros((system.dim, system.H.shape[0]))
    if not rows:
        return gain
    n, r = system.model_order, list(rows)
    keep = list(range(n)) + [i for i in range(n, system.dim)
                             if np.any(system.H[r, i] != 0) or np.any(system.F[:n, i] != 0)]
    ix = np.ix_(keep, keep)
    reduced = AugmentedSystem(system.F[ix], system.G[keep], system.H[np.ix_(r, keep)], system.H_err[:, keep],
                              system.Q[ix], system.R[np.ix_(r, r)], n)
    gain[np.ix_(keep, r)] = steady_state_gain(reduced)[0]
    return gain


class SteadyStateEstimator:
    """Constant-gain filter: one (n+3) × (n+p+m) matrix product per cycle."""

    def __init__(self, system: AugmentedSystem, z0: np.ndarray | None = None) -> None:
        self.system = system
        self.gain, self.covariance = steady_state_gain(system)
        self.innovation_covariance = system.H @ self.covariance @ system.H.T + system.R
        dim, p, m = system.dim, system.H.shape[0], system.G.shape[1]
        self._all_rows = tuple(range(p))
        self._gains = {self._all_rows: self.gain, (): np.zeros_like(self.gain)}
        self._W = {rows: self.folded(K) for rows, K in self._gains.items()}
        self._W_full, self._W_hold = self._W[self._all_rows], self._W[()]
        self._buf = np.zeros(dim + p + m)
        self._buf[:dim] = np.zeros(dim) if z0 is None else z0
        self._dim, self._p = dim, p

    def folded(self, K: np.ndarray) -> np.ndarray:
        """The one-cycle map (z_k|k−1, y_k, u_k) → (z_k+1|k, ê_k, ê_k+1, ê_k+2) for gain K (K = 0: no update)."""
        s = self.system
        dim, p, m = s.dim, s.H.shape[0], s.G.shape[1]
        post = np.hstack([np.eye(dim) - K @ s.H, K, np.zeros((dim, m))])
        feed = np.hstack([np.zeros((dim, dim + p)), s.G])
        nxt = s.F @ post + feed
        nxt2 = s.F @ nxt + feed
        return np.vstack([nxt, s.H_err @ post, s.H_err @ nxt, s.H_err @ nxt2])

    @property
    def state(self) -> np.ndarray:
        """The prior z_k|k−1 (after a step: z_k+1|k)."""
        return self._buf[: self._dim].copy()

    def set_state(self, z: np.ndarray) -> None:
        """Set the prior z_k|k−1 (e.g. the disturbance states from a first measurement)."""
        self._buf[: self._dim] = z

    def gain_for(self, rows: tuple[int, ...]) -> np.ndarray:
        """The steady-state gain of an update with the measurement rows `rows` (`reduced_gain`, cached)."""
        if rows not in self._gains:
            self._gains[rows] = reduced_gain(self.system, rows)
        return self._gains[rows]

    def innovation(self, y: np.ndarray) -> np.ndarray:
        """ν = y_k − H z_k|k−1 (before the update)."""
        nu: np.ndarray = y - self.system.H @ self._buf[: self._dim]
        return nu

    def step(self, y: np.ndarray, u: np.ndarray, rows: tuple[int, ...] | None = None) -> tuple[float, float, float]:
        """(ê_k, ê_k+1, ê_k+2) from y_k and u_k, updating with the measurement rows `rows` (default: all; the
        others may be NaN); advances to z_k+1|k."""
        if rows is None or rows == self._all_rows:
            return self._advance(self._W_full, y, u)
        if rows not in self._W:
            self._W[rows] = self.folded(self.gain_for(rows))
        return self._advance(self._W[rows], np.where(np.isfinite(y), y, 0.0), u)

    def hold(self, u: np.ndarray) -> tuple[float, float, float]:
        """As `step` without a measurement (the update is skipped)."""
        return self._advance(self._W_hold, np.zeros(self._p), u)

    def _advance(self, W: np.ndarray, y: np.ndarray, u: np.ndarray) -> tuple[float, float, float]:
        buf, dim, p = self._buf, self._dim, self._p
        buf[dim:dim + p] = y
        buf[dim + p:] = u
        out = W @ buf
        buf[:dim] = out[:dim]
        return float(out[dim]), float(out[dim + 1]), float(out[dim + 2])


class FullEstimator:
    """The same filter on filterpy's KalmanFilter, with time-varying covariance from P0."""

    def __init__(self, system: AugmentedSystem, z0: np.ndarray | None = None,
                 P0: np.ndarray | None = None) -> None:
        self.system = system
        kf = KalmanFilter(dim_x=system.dim, dim_z=system.H.shape[0], dim_u=system.G.shape[1])
        kf.F, kf.B, kf.H, kf.Q, kf.R = system.F, system.G, system.H, system.Q, system.R
        kf.x = (np.zeros(system.dim) if z0 is None else np.asarray(z0, dtype=float)).reshape(-1, 1)
        kf.P = steady_state_gain(system)[1] if P0 is None else np.asarray(P0, dtype=float)
        self.kf = kf

    @property
    def state(self) -> np.ndarray:
        return np.array(self.kf.x, dtype=float).ravel()

    def step(self, y: np.ndarray, u: np.ndarray) -> tuple[float, float, float]:
        self.kf.update(np.asarray(y, dtype=float).reshape(-1, 1))
        return self._predict(u)

    def hold(self, u: np.ndarray) -> tuple[float, float, float]:
        return self._predict(u)

    def _predict(self, u: np.ndarray) -> tuple[float, float, float]:
        s, kf = self.system, self.kf
        u = np.asarray(u, dtype=float).reshape(-1, 1)
        e0 = float((s.H_err @ kf.x)[0, 0])
        kf.predict(u=u)
        e1 = float((s.H_err @ kf.x)[0, 0])
        e2 = float((s.H_err @ (s.F @ kf.x + s.G @ u))[0, 0])
        return e0, e1, e2
