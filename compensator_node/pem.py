"""Prediction-error refinement of a discrete model with scipy.optimize.least_squares (ROS-free).

Predictor: the output-error form (innovation gain K = 0), ŷ_k(θ) = simulated model output from x_0 = 0, so
the criterion is  V(θ) = Σ_k ‖W (y_k − ŷ_k(θ))‖²  over k >= `burn_in`, W = diag(1/std(y_i)).

Parameterisation (minimal for the first input, stable by construction): the real modal form. A complex pole
pair λ = r e^{±jθ}, r = exp(−e^ρ) < 1, is the block [[r cos θ, r sin θ], [−r sin θ, r cos θ]] and a real pole
λ = tanh φ a 1×1 block; the first input's
B rows of each block are fixed to (1, 0) resp. 1 (this removes the similarity freedom), the other B rows, C and
(optionally) D are free. Each block's states are a recursive filter of g = B_b u: for a 2×2 block,
    x_b = adj(zI − A_b) g / det(zI − A_b),  adj(zI − A_b) = z I − (tr A_b I − A_b)   (Cayley–Hamilton),
i.e. x_b,k = h_k−1 − (tr A_b I − A_b) h_k−2 with h = g / (1 − tr A_b z^{-1} + det A_b z^{-2}).
The output ŷ = X Cᵀ + U Dᵀ is linear in C and D, so they are eliminated by linear least squares inside the
criterion (variable projection, Golub & Pereyra 1973): the nonlinear search runs over the poles and the free
B rows only (2n parameters for two inputs instead of 5n), by Levenberg–Marquardt (MINPACK, `method="lm"`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import cdf2rdf
from scipy.optimize import least_squares
from scipy.signal import lfilter

from compensator_node.statespace import StateSpaceModel


@dataclass(frozen=True)
class _Layout:
    blocks: tuple[int, ...]  # block sizes (1 or 2)
    n: int
    m: int
    l: int
    feedthrough: bool


def _modal_form(model: StateSpaceModel) -> tuple[np.ndarray, np.ndarray, np.ndarray, tuple[int, ...]]:
    """A = V Λ V⁻¹ in real block-diagonal form; B and C in those coordinates, first-input B rows normalised."""
    w, v = np.linalg.eig(model.A)
    order = np.argsort(np.abs(np.angle(w)))
    w, v = w[order], v[:, order]
    keep = [i for i in range(len(w)) if w[i].imag >= 0]  # one of each conjugate pair, reals
    w_sel, v_sel = [], []
    for i in keep:
        w_sel += [w[i]] if w[i].imag == 0 else [w[i], np.conj(w[i])]
        v_sel += [v[:, i]] if w[i].imag == 0 else [v[:, i], np.conj(v[:, i])]
    wr, vr = cdf2rdf(np.array(w_sel), np.array(v_sel).T)
    B = np.linalg.solve(vr, model.B)
    C = model.C @ vr
    blocks = tuple(1 if w_i.imag == 0 else 2 for w_i in (w[i] for i in keep))
    start = 0
    for size in blocks:  # scale each block so that its first-input column is (1, 0) / 1
        sl = slice(start, start + size)
        if size == 1:
            T = np.array([[B[start, 0]]])
        else:
            p, q = B[start, 0], B[start + 1, 0]
            T = np.array([[p, q], [-q, p]])
        Tinv = np.linalg.inv(T)
        B[sl] = Tinv @ B[sl]
        C[:, sl] = C[:, sl] @ T
        wr[sl, sl] = Tinv @ wr[sl, sl] @ T
        start += size
    return wr.real, B.real, C.real, blocks


def _pack_dynamics(A: np.ndarray, B: np.ndarray, lay: _Layout) -> np.ndarray:
    """θ = (pole parameters per block, then the free B rows per block)."""
    poles, b_free, start = [], [], 0
    for size in lay.blocks:
        if size == 1:
            poles += [np.arctanh(np.clip(A[start, start], -1 + 1e-9, 1 - 1e-9))]
        else:
            lam = complex(A[start, start], A[start, start + 1])
            poles += [np.log(-np.log(min(abs(lam), 1 - 1e-9))), np.angle(lam)]
        b_free += list(B[start:start + size, 1:].ravel())
        start += size
    return np.concatenate([np.array(poles), np.array(b_free)])


def _unpack_dynamics(theta: np.ndarray, lay: _Layout) -> tuple[np.ndarray, np.ndarray]:
    n, m = lay.n, lay.m
    A, B = np.zeros((n, n)), np.zeros((n, m))
    i = start = 0
    for size in lay.blocks:
        if size == 1:
            A[start, start] = np.tanh(theta[i])
            i += 1
        else:
            r, th = np.exp(-np.exp(theta[i])), theta[i + 1]
            A[start:start + 2, start:start + 2] = [[r * np.cos(th), r * np.sin(th)], [-r * np.sin(th), r * np.cos(th)]]
            i += 2
        B[start, 0] = 1.0
        start += size
    start = 0
    for size in lay.blocks:
        B[start:start + size, 1:] = theta[i:i + size * (m - 1)].reshape(size, m - 1)
        i += size * (m - 1)
        start += size
    return A, B


def modal_states(A: np.ndarray, B: np.ndarray, blocks: tuple[int, ...], u: np.ndarray) -> np.ndarray:
    """State trajectories X (N × n) of a real block-diagonal model from x_0 = 0, block by block."""
    X = np.zeros((len(u), A.shape[0]))
    start = 0
    for size in blocks:
        sl = slice(start, start + size)
        Ab, g = A[sl, sl], u @ B[sl].T
        if size == 1:
            X[:, sl] = lfilter([0.0, 1.0], [1.0, -Ab[0, 0]], g, axis=0)
        else:
            tr = np.trace(Ab)
            h = lfilter([1.0], [1.0, -tr, np.linalg.det(Ab)], g, axis=0)
            X[1:, sl] = h[:-1]
            X[2:, sl] -= h[:-2] @ (tr * np.eye(2) - Ab).T
        start += size
    return X


def modal_simulate(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray, blocks: tuple[int, ...],
                   u: np.ndarray) -> np.ndarray:
    """Outputs of a real block-diagonal model from x_0 = 0."""
    return np.asarray(modal_states(A, B, blocks, u) @ C.T + u @ D.T, dtype=float)


def _least_squares(R: np.ndarray, Y: np.ndarray) -> np.ndarray:
    """argmin ‖R Θ − Y‖ by the column-scaled normal equations (R is tall and thin: a few states)."""
    scale = np.sqrt(np.einsum("ij,ij->j", R, R))
    scale[scale == 0] = 1.0
    Rs = R / scale
    return np.asarray(np.linalg.lstsq(Rs.T @ Rs, Rs.T @ Y, rcond=1e-12)[0] / scale[:, None], dtype=float)


def pem_refine(model: StateSpaceModel, u: np.ndarray, y: np.ndarray, burn_in: int = 0,
               feedthrough: bool = False, max_evaluations: int = 50) -> StateSpaceModel:
    """The model minimising the output-error criterion V(θ), started from `model`; same names and period.

    At most `max_evaluations` evaluations of the criterion by the Levenberg–Marquardt steps (each step's
    finite-difference Jacobian costs another 2n, not counted)."""
    u = np.asarray(u, dtype=float).reshape(len(u), -1)
    y = np.asarray(y, dtype=float).reshape(len(y), -1)
    A, B, _, blocks = _modal_form(model)
    lay = _Layout(blocks, model.order, u.shape[1], y.shape[1], feedthrough)
    weight = 1.0 / np.where(y.std(axis=0) > 0, y.std(axis=0), 1.0)
    target = y[burn_in:] * weight

    def regressors(theta: np.ndarray) -> np.ndarray:
        Ai, Bi = _unpack_dynamics(theta, lay)
        X = modal_states(Ai, Bi, blocks, u)
        return np.hstack([X, u]) if feedthrough else X

    def output_matrices(theta: np.ndarray) -> np.ndarray:
        """[C D]ᵀ (weighted outputs) by least squares for the dynamics θ."""
        return _least_squares(regressors(theta)[burn_in:], target)

    def residual(theta: np.ndarray) -> np.ndarray:
        R = regressors(theta)[burn_in:]
        return np.asarray(R @ _least_squares(R, target) - target, dtype=float).ravel()

    theta0 = _pack_dynamics(A, B, lay)
    result = least_squares(residual, theta0, method="lm", x_scale="jac",
                           max_nfev=max_evaluations)
    Ar, Br = _unpack_dynamics(result.x, lay)
    CD = output_matrices(result.x).T / weight[:, None]
    Cr, Dr = CD[:, :lay.n], (CD[:, lay.n:] if feedthrough else np.zeros((lay.l, lay.m)))
    return StateSpaceModel(Ar, Br, Cr, Dr, model.period_s, model.input_names, model.output_names,
                           {**model.metadata, "modal_blocks": list(blocks)})
