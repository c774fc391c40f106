"""Subspace identification by PO-MOESP (Verhaegen 1994), own code (ROS-free).

Data u_k (N × m), y_k (N × l) of  x_{k+1} = A x_k + B u_k,  y_k = C x_k + D u_k + v_k.
With s block rows, the block Hankel matrices of past (p) and future (f) inputs and outputs are stacked and
LQ-factorised,

    [U_f; U_p; Y_p; Y_f] = L Q,     L lower block-triangular,

and the block L_32 (future outputs against past data, the future inputs projected out) spans the extended
observability matrix Γ_s = [C; CA; …; CA^{s−1}]: SVD L_32 = U Σ Vᵀ, Γ_s = U_n Σ_n^{1/2}. The singular values
Σ show the order n. Then C = first block row of Γ_s, A = Γ_s↑⁺ Γ_s↓ (shift invariance), and B, D, x_0 by linear
least squares on  y_k = C A^k x_0 + Σ_{j<k} C A^{k−1−j} B u_j + D u_k.
Signals are scaled to unit standard deviation first and the matrices scaled back.
"""

from __future__ import annotations

import numpy as np
from scipy.signal import fftconvolve

from compensator_node.statespace import StateSpaceModel


def _block_hankel(w: np.ndarray, first: int, rows: int, columns: int) -> np.ndarray:
    """Rows `first` … `first+rows−1` of the block Hankel matrix of w (N × d): shape (rows·d, columns)."""
    return np.vstack([w[first + i: first + i + columns].T for i in range(rows)])


def _as_2d(w: np.ndarray) -> np.ndarray:
    w = np.asarray(w, dtype=float)
    return w.reshape(len(w), -1)


class Moesp:
    """PO-MOESP on one data record; `model(order)` realises a model of any order from the same LQ."""

    def __init__(self, u: np.ndarray, y: np.ndarray, block_rows: int) -> None:
        u, y = _as_2d(u), _as_2d(y)
        if len(u) != len(y):
            raise ValueError(f"u has {len(u)} samples, y has {len(y)}")
        self.u_scale = np.where(u.std(axis=0) > 0, u.std(axis=0), 1.0)
        self.y_scale = np.where(y.std(axis=0) > 0, y.std(axis=0), 1.0)
        self._u, self._y = u / self.u_scale, y / self.y_scale
        s, m, l = block_rows, u.shape[1], y.shape[1]
        j = len(u) - 2 * s + 1
        if j < 2 * s * (m + l):
            raise ValueError(f"{len(u)} samples are too few for {s} block rows")
        stacked = np.vstack([_block_hankel(self._u, s, s, j), _block_hankel(self._u, 0, s, j),
                             _block_hankel(self._y, 0, s, j), _block_hankel(self._y, s, s, j)]) / np.sqrt(j)
        lower = np.asarray(np.linalg.qr(stacked.T, mode="r")).T
        r_uf, r_wp = s * m, s * (m + l)
        l32 = lower[r_uf + r_wp:, r_uf:r_uf + r_wp]
        self._U, self.singular_values, _ = np.linalg.svd(l32, full_matrices=False)
        self.block_rows, self.m, self.l = s, m, l
        self._models: dict[tuple[object, ...], StateSpaceModel] = {}

    def suggested_order(self, max_order: int) -> int:
        """The order at the largest drop of log singular values among the first `max_order`."""
        sv = self.singular_values[: max_order + 1]
        return int(np.argmax(-np.diff(np.log(sv)))) + 1

    def model(self, order: int, period_s: float, input_names: tuple[str, ...], output_names: tuple[str, ...],
              feedthrough: bool = False) -> StateSpaceModel:
        """The order-n realisation (D = 0 unless `feedthrough`), in the original signal units; made once per
        arguments (fits that share this decomposition, e.g. the centre and the schedule's y = 0 model, share it)."""
        key = (order, period_s, input_names, output_names, feedthrough)
        if key not in self._models:
            self._models[key] = self._realised(order, period_s, input_names, output_names, feedthrough)
        return self._models[key]

    def _realised(self, order: int, period_s: float, input_names: tuple[str, ...], output_names: tuple[str, ...],
                  feedthrough: bool) -> StateSpaceModel:
        n, l = order, self.l
        gamma = self._U[:, :n] * np.sqrt(self.singular_values[:n])
        C = gamma[:l]
        A = np.linalg.lstsq(gamma[:-l], gamma[l:], rcond=None)[0]
        B, D = _input_matrices(A, C, self._u, self._y, feedthrough)
        B, C, D = B / self.u_scale, C * self.y_scale[:, None], D * self.y_scale[:, None] / self.u_scale
        return StateSpaceModel(A, B, C, D, period_s, input_names, output_names)


def _powers(A: np.ndarray, count: int, block: int = 64) -> np.ndarray:
    """A^k for k = 0 … count−1, (count, n, n): `block` powers serially, then whole blocks by one product each."""
    n = A.shape[0]
    first = np.empty((block, n, n))
    first[0] = np.eye(n)
    for k in range(1, block):
        first[k] = first[k - 1] @ A
    step, out, P = first[-1] @ A, [], np.eye(n)
    for _ in range(-(-count // block)):
        out.append(first @ P)
        P = P @ step
    return np.concatenate(out)[:count]


def _input_matrices(A: np.ndarray, C: np.ndarray, u: np.ndarray, y: np.ndarray,
                    feedthrough: bool) -> tuple[np.ndarray, np.ndarray]:
    """B and D (and x_0, discarded) by least squares: y = Φ_x0 x_0 + Σ_r,j Φ_rj B_rj + u D.

    Φ_x0 = C A^k (the free response); the forced response to u_j entering state r is the convolution
    Σ_{i<k} C A^{k−1−i} e_r u_i,j of u_j with the free response, one step later (by FFT)."""
    N, m = u.shape
    n, l = A.shape[0], C.shape[0]
    free = C @ _powers(A, N)  # (N, l, n)
    columns = [free.reshape(N * l, n)]
    for j in range(m):
        forced = np.zeros((N, l, n))
        forced[1:] = fftconvolve(u[:-1, j][:, None, None], free[:-1], axes=0)[:N - 1]
        columns.append(forced.reshape(N * l, n))
    if feedthrough:
        for j in range(m):
            columns.append(np.kron(u[:, j:j + 1], np.eye(l)))
    theta = np.linalg.lstsq(np.hstack(columns), y.reshape(N * l), rcond=None)[0]
    B = theta[n:n + n * m].reshape(m, n).T
    D = theta[n + n * m:].reshape(m, l).T if feedthrough else np.zeros((l, m))
    return B, D


def nrmse_fit_percent(y: np.ndarray, y_model: np.ndarray) -> np.ndarray:
    """Per output: 100 (1 − ‖y − ŷ‖ / ‖y − ȳ‖) (100 % = perfect, 0 % = as good as the mean)."""
    y, y_model = _as_2d(y), _as_2d(y_model)
    return np.asarray(100.0 * (1.0 - np.linalg.norm(y - y_model, axis=0) / np.linalg.norm(y - y.mean(axis=0), axis=0)),
                      dtype=float)
