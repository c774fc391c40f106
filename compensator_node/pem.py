"""Prediction-error refinement of a discrete model with scipy.optimize.least_squares (ROS-free).

Predictor: the output-error form (innovation gain K = 0), ŷ_k(θ) = simulated model output from x_0 = 0, so
the criterion is  V(θ) = Σ_k ‖W (y_k − ŷ_k(θ))‖²  over k >= `burn_in`, W = diag(1/std(y_i)).

Parameterisation (minimal for the first input, stable by construction): the real modal form. A complex pole
pair λ = r e^{±jθ}, r = exp(−e^ρ) < 1, is the block [[r cos θ, r sin θ], [−r sin θ, r cos θ]] and a real pole
λ = tanh φ a 1×1 block; the first input's
B rows of each block are fixed to (1, 0) resp. 1 (this removes the similarity freedom), the other B rows, C and
(optionally) D are free. Each block is simulated as a recursive filter: for a 2×2 block with input column b,
    C (zI − A_b)^{-1} b = (C b z^{-1} + C (A_b − tr A_b I) b z^{-2}) / (1 − tr A_b z^{-1} + det A_b z^{-2}).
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


def _pack(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray, lay: _Layout) -> np.ndarray:
    poles, b_free, start = [], [], 0
    for size in lay.blocks:
        if size == 1:
            poles += [np.arctanh(np.clip(A[start, start], -1 + 1e-9, 1 - 1e-9))]
        else:
            lam = complex(A[start, start], A[start, start + 1])
            poles += [np.log(-np.log(min(abs(lam), 1 - 1e-9))), np.angle(lam)]
        b_free += list(B[start:start + size, 1:].ravel())
        start += size
    parts = [np.array(poles), np.array(b_free), C.ravel()] + ([D.ravel()] if lay.feedthrough else [])
    return np.concatenate(parts)


def _unpack(theta: np.ndarray, lay: _Layout) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    n, m, l = lay.n, lay.m, lay.l
    A, B = np.zeros((n, n)), np.zeros((n, m))
    i = start = 0
    for size in lay.blocks:
        if size == 1:
            A[start, start] = np.tanh(theta[i])
            B[start, 0] = 1.0
            i += 1
        else:
            r, th = np.exp(-np.exp(theta[i])), theta[i + 1]
            A[start:start + 2, start:start + 2] = [[r * np.cos(th), r * np.sin(th)], [-r * np.sin(th), r * np.cos(th)]]
            B[start, 0] = 1.0
            i += 2
        start += size
    start = 0
    for size in lay.blocks:
        B[start:start + size, 1:] = theta[i:i + size * (m - 1)].reshape(size, m - 1)
        i += size * (m - 1)
        start += size
    C = theta[i:i + l * n].reshape(l, n)
    i += l * n
    D = theta[i:i + l * m].reshape(l, m) if lay.feedthrough else np.zeros((l, m))
    return A, B, C, D


def modal_simulate(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray, blocks: tuple[int, ...],
                   u: np.ndarray) -> np.ndarray:
    """Outputs of a real block-diagonal model from x_0 = 0, block by block with recursive filters."""
    m = u.shape[1]
    y = u @ D.T
    start = 0
    for size in blocks:
        sl = slice(start, start + size)
        Ab, Bb, Cb = A[sl, sl], B[sl], C[:, sl]
        if size == 1:
            w = lfilter([0.0, 1.0], [1.0, -Ab[0, 0]], u, axis=0)
            y += w @ (Cb @ Bb).T
        else:
            tr, det = np.trace(Ab), np.linalg.det(Ab)
            w = lfilter([1.0], [1.0, -tr, det], u, axis=0)
            w1 = np.vstack([np.zeros((1, m)), w[:-1]])
            w2 = np.vstack([np.zeros((2, m)), w[:-2]])
            y += w1 @ (Cb @ Bb).T + w2 @ (Cb @ (Ab - tr * np.eye(2)) @ Bb).T
        start += size
    return y


def pem_refine(model: StateSpaceModel, u: np.ndarray, y: np.ndarray, burn_in: int = 0,
               feedthrough: bool = False, max_evaluations: int = 100) -> StateSpaceModel:
    """The model minimising the output-error criterion V(θ), started from `model`; same names and period.

    `max_evaluations` bounds the criterion evaluations of the trust-region steps (the finite-difference
    Jacobian's are not counted by least_squares)."""
    u = np.asarray(u, dtype=float).reshape(len(u), -1)
    y = np.asarray(y, dtype=float).reshape(len(y), -1)
    A, B, C, blocks = _modal_form(model)
    lay = _Layout(blocks, model.order, u.shape[1], y.shape[1], feedthrough)
    weight = 1.0 / np.where(y.std(axis=0) > 0, y.std(axis=0), 1.0)

    def residual(theta: np.ndarray) -> np.ndarray:
        Ai, Bi, Ci, Di = _unpack(theta, lay)
        return ((modal_simulate(Ai, Bi, Ci, Di, blocks, u) - y)[burn_in:] * weight).ravel()

    theta0 = _pack(A, B, C, model.D if feedthrough else np.zeros_like(model.D), lay)
    result = least_squares(residual, theta0, method="trf", x_scale="jac", max_nfev=max_evaluations)
    Ar, Br, Cr, Dr = _unpack(result.x, lay)
    return StateSpaceModel(Ar, Br, Cr, Dr, model.period_s, model.input_names, model.output_names,
                           {**model.metadata, "modal_blocks": list(blocks)})
