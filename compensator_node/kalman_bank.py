"""Several steady-state Kalman estimators of one axis stepped together as one block-matrix product (ROS-free).

Estimator i (kalman_strategy.AxisFilter on its own model) folds update and predictions into W_i
(kalman.SteadyStateEstimator): (z_i⁺, ê_i) = W_i (z_i, y − ȳ_i, u − ū_i). Stacked over the members:
(z⁺, ê, ε) = W (z, y, u) + c with c_i = −W_i,y ȳ_i − W_i,u ū_i (+ the error mean on the output rows), and the
innovations ε_i = y − ȳ_i − H_i z_i (rows [−H_i, I, 0]) of the priors. The output is Σ_i w_i ê_i with the
current `weights`; every member's (ê_k|k, ê_k+1|k, ê_k+2|k) stays in `member_outputs` and its innovation in
`innovations`. Used by the scheduled strategies (weights from the measured y) and the adaptive ones (weights
from the data, compensator_node.adaptive).
"""

from __future__ import annotations

import numpy as np

from compensator_node.kalman_strategy import AxisFilter


class BankEstimator:
    """The members' estimators as one stacked system; `step` and `hold` as kalman.SteadyStateEstimator's."""

    def __init__(self, filters: list[AxisFilter]) -> None:
        self.filters = filters
        count = len(filters)
        self.weights = np.full(count, 1.0 / count)
        dims = [f.estimator.system.dim for f in filters]
        p, m = filters[0].estimator.system.H.shape[0], filters[0].estimator.system.G.shape[1]
        self._n_state, self._p = sum(dims), p
        self._out = slice(self._n_state, self._n_state + 3 * count)
        rows, cols = self._n_state + (3 + p) * count, self._n_state + p + m
        self._W, self._W_hold = np.zeros((rows, cols)), np.zeros((rows, cols))
        self._c, self._c_hold = np.zeros(rows), np.zeros(rows)
        start = 0
        for i, (f, dim) in enumerate(zip(filters, dims)):
            out = slice(self._n_state + 3 * i, self._n_state + 3 * i + 3)
            innovation = slice(self._out.stop + p * i, self._out.stop + p * (i + 1))
            s = f.estimator.system
            for W, c, gain in ((self._W, self._c, f.estimator.gain),
                               (self._W_hold, self._c_hold, np.zeros_like(f.estimator.gain))):
                Wi = f.estimator.folded(gain)  # the estimator's own folding (same floats as the fixed filter)
                for target, source in ((slice(start, start + dim), slice(0, dim)), (out, slice(dim, dim + 3))):
                    W[target, start:start + dim] = Wi[source, :dim]
                    W[target, self._n_state:] = Wi[source, dim:]
                    c[target] = -Wi[source, dim:dim + p] @ f.meas_mean - Wi[source, dim + p:] @ f.u_mean
                c[out] += f.err_mean
                W[innovation, start:start + dim] = -s.H
                W[innovation, self._n_state:self._n_state + p] = np.eye(p)
                c[innovation] = -f.meas_mean
            start += dim
        self._buf = np.zeros(cols)
        self.member_outputs = np.zeros((count, 3))
        self.innovations = np.zeros((count, p))

    def load_states(self) -> None:
        """Take the priors z_k|k−1 of the member estimators (e.g. after their start)."""
        self._buf[:self._n_state] = np.concatenate([f.estimator.state for f in self.filters])

    def _advance(self, W: np.ndarray, c: np.ndarray, y: np.ndarray, u: np.ndarray) -> tuple[float, float, float]:
        buf, n, p = self._buf, self._n_state, self._p
        buf[n:n + p], buf[n + p:] = y, u
        out = W @ buf + c
        buf[:n] = out[:n]
        self.member_outputs = out[self._out].reshape(len(self.filters), 3)
        self.innovations = out[self._out.stop:].reshape(len(self.filters), p)
        e = self.weights @ self.member_outputs
        return float(e[0]), float(e[1]), float(e[2])

    def step(self, y: np.ndarray, u: np.ndarray) -> tuple[float, float, float]:
        return self._advance(self._W, self._c, y, u)

    def hold(self, u: np.ndarray) -> tuple[float, float, float]:
        return self._advance(self._W_hold, self._c_hold, np.zeros(self._p), u)
