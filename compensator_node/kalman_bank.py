"""Several steady-state Kalman estimators of one axis stepped together as one block-matrix product (ROS-free).

Estimator i (kalman_strategy.AxisFilter on its own model) folds update and predictions into W_i
(kalman.SteadyStateEstimator): (z_i⁺, ê_i) = W_i (z_i, y − ȳ_i, u − ū_i). Stacked over the members:
(z⁺, ê, ε) = W (z, y, u) + c with c_i = −W_i,y ȳ_i − W_i,u ū_i (+ the error mean on the output rows), and the
innovations ε_i = y − ȳ_i − H_i z_i (rows [−H_i, I, 0]) of the priors. The output is Σ_i w_i ê_i with the
current `weights`; every member's (ê_k|k, ê_k+1|k, ê_k+2|k) stays in `member_outputs` and its innovation in
`innovations`. Used by the scheduled strategies (weights from the measured y) and the adaptive ones (weights
from the data, compensator_node.adaptive).

Faults (DESIGN §10): an update with fewer measurement rows (a faulty sensor left out) stacks the members'
reduced gains (kalman.SteadyStateEstimator.gain_for) the same way; a left-out row's innovation is NaN. For the
fault monitor the bank's innovation and its covariance are the weighted ones, Σ_i w_i ε_i and Σ_i w_i S_i.
"""

from __future__ import annotations

import numpy as np

from compensator_node.kalman_strategy import AxisFilter, KalmanTuning


class BankEstimator:
    """The members' estimators as one stacked system; `step`, `hold`, `innovation`, `state` as
    kalman.SteadyStateEstimator's."""

    def __init__(self, filters: list[AxisFilter]) -> None:
        self.filters = filters
        count = len(filters)
        self.weights = np.full(count, 1.0 / count)
        self._dims = [f.estimator.system.dim for f in filters]
        p, m = filters[0].estimator.system.H.shape[0], filters[0].estimator.system.G.shape[1]
        self._n_state, self._p = sum(self._dims), p
        self._out = slice(self._n_state, self._n_state + 3 * count)
        self._all_rows = tuple(range(p))
        self._stacks: dict[tuple[int, ...], tuple[np.ndarray, np.ndarray]] = {}
        self._W, self._c = self._stack(self._all_rows)
        self._buf = np.zeros(self._n_state + p + m)
        self.member_outputs = np.zeros((count, 3))
        self.innovations = np.zeros((count, p))

    def _stack(self, rows: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray]:
        """(W, c) of an update with the measurement rows `rows` (cached)."""
        if rows in self._stacks:
            return self._stacks[rows]
        count, n, p = len(self.filters), self._n_state, self._p
        m = self.filters[0].estimator.system.G.shape[1]
        W, c = np.zeros((n + (3 + p) * count, n + p + m)), np.zeros(n + (3 + p) * count)
        start = 0
        for i, (f, dim) in enumerate(zip(self.filters, self._dims)):
            out = slice(n + 3 * i, n + 3 * i + 3)
            innovation = slice(self._out.stop + p * i, self._out.stop + p * (i + 1))
            Wi = f.estimator.folded(f.estimator.gain_for(rows))  # the estimator's own folding (same floats)
            for target, source in ((slice(start, start + dim), slice(0, dim)), (out, slice(dim, dim + 3))):
                W[target, start:start + dim] = Wi[source, :dim]
                W[target, n:] = Wi[source, dim:]
                c[target] = -Wi[source, dim:dim + p] @ f.meas_mean - Wi[source, dim + p:] @ f.u_mean
            c[out] += f.err_mean
            W[innovation, start:start + dim] = -f.estimator.system.H
            W[innovation, n:n + p] = np.eye(p)
            c[innovation] = -f.meas_mean
            start += dim
        self._stacks[rows] = W, c
        return W, c

    def retune(self, tuning: KalmanTuning) -> None:
        """Every member under `tuning` (AxisFilter.retune), the stacked states going on."""
        for f in self.filters:
            f.retune(tuning)
        self._stacks = {}
        self._W, self._c = self._stack(self._all_rows)

    def load_states(self) -> None:
        """Take the priors z_k|k−1 of the member estimators (e.g. after their start)."""
        self._buf[:self._n_state] = np.concatenate([f.estimator.state for f in self.filters])

    @property
    def state(self) -> np.ndarray:
        """The stacked priors of the members."""
        return self._buf[:self._n_state].copy()

    def set_state(self, z: np.ndarray) -> None:
        self._buf[:self._n_state] = z

    @property
    def innovation_covariance(self) -> np.ndarray:
        S: np.ndarray = sum(w * f.estimator.innovation_covariance for w, f in zip(self.weights, self.filters))
        return S

    def innovation(self, y: np.ndarray) -> np.ndarray:
        """Σ_i w_i ε_i of the priors (y raw: the bank removes each member's means)."""
        nu, start = np.zeros(self._p), 0
        for w, f, dim in zip(self.weights, self.filters, self._dims):
            nu += w * (y - f.meas_mean - f.estimator.system.H @ self._buf[start:start + dim])
            start += dim
        return nu

    def _advance(self, W: np.ndarray, c: np.ndarray, y: np.ndarray, u: np.ndarray) -> tuple[float, float, float]:
        buf, n, p = self._buf, self._n_state, self._p
        buf[n:n + p], buf[n + p:] = y, u
        out = W @ buf + c
        buf[:n] = out[:n]
        self.member_outputs = out[self._out].reshape(len(self.filters), 3)
        self.innovations = out[self._out.stop:].reshape(len(self.filters), p)
        e = self.weights @ self.member_outputs
        return float(e[0]), float(e[1]), float(e[2])

    def step(self, y: np.ndarray, u: np.ndarray, rows: tuple[int, ...] | None = None) -> tuple[float, float, float]:
        """As SteadyStateEstimator.step: update with the measurement rows `rows` (default: all; the others may
        be NaN)."""
        if rows is None or rows == self._all_rows:
            return self._advance(self._W, self._c, y, u)
        W, c = self._stack(rows)
        e = self._advance(W, c, np.where(np.isfinite(y), y, 0.0), u)
        self.innovations[:, [r for r in self._all_rows if r not in rows]] = np.nan
        return e

    def hold(self, u: np.ndarray) -> tuple[float, float, float]:
        return self.step(np.zeros(self._p), u, ())


class BankAxisFilter:
    """Stands in for kalman_strategy's per-axis filter (AxisFilter) with a bank of members: the means are
    handled per member inside the bank."""

    def __init__(self, filters: list[AxisFilter]) -> None:
        self.estimator = BankEstimator(filters)
        self.meas_mean, self.u_mean, self.err_mean = np.zeros(2), np.zeros(2), 0.0
        self.started = False
        self.previous: float | None = None

    def start(self, y: np.ndarray, u_rest: np.ndarray) -> None:
        for f in self.estimator.filters:
            f.start(y, u_rest)
        self.estimator.load_states()
        self.started = True

    def retune(self, tuning: KalmanTuning) -> None:
        self.estimator.retune(tuning)
