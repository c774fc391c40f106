"""Stribeck guide friction, the paper's Eq. (4), and its split for MuJoCo.

    F(v) = sign(v) · (F_k + (F_S − F_k) · exp(−(|v|/v_St)^δ) + σ |v|)

F_S static (breakaway) force, F_k kinetic force, v_St Stribeck velocity, δ form factor, σ viscosity
factor (Table 2). The plant splits F into three parts that integrate stably at v ≈ 0:
  * Coulomb F_S · sign(v): MuJoCo joint `frictionloss` (a soft constraint, solved implicitly: the
    regularisation near v = 0 is the constraint's softness),
  * viscous σ v: MuJoCo joint `damping` (implicit under the `implicitfast` integrator),
  * the Stribeck drop −(F_S − F_k)(1 − exp(−(|v|/v_St)^δ)) sign(v): continuous, zero at v = 0, applied
    explicitly every physics step (`StribeckDrop`; the plant's loop is sim_node.cycle_kernel).
"""

from __future__ import annotations

import math

import numpy as np

from hybridpos.config import Friction


def stribeck_force_n(v_m_s: np.ndarray | float, f: Friction) -> np.ndarray:
    """Eq. (4): friction force opposing motion at velocity v (sign(0) = 0)."""
    v = np.asarray(v_m_s, dtype=float)
    speed = np.abs(v)
    magnitude = (
        f.kinetic_n
        + (f.static_n - f.kinetic_n) * np.exp(-((speed / f.stribeck_velocity_m_s) ** f.form_factor))
        + f.viscous_n_s_m * speed
    )
    return np.asarray(np.sign(v) * magnitude, dtype=float)


class StribeckDrop:
    """The explicit part of Eq. (4) for several axes: −(F_S − F_k)(1 − exp(−(|v|/v_St)^δ)) sign(v).

    Returned as the generalised force the guide applies to the carriage (opposing motion's Coulomb part
    is reduced by it), so F_S·sign(v) + σ v − drop(v) = Eq. (4) and the force on the carriage is −that.
    """

    def __init__(self, frictions: tuple[Friction, ...]) -> None:
        self._drop_n = np.array([f.static_n - f.kinetic_n for f in frictions])
        self._inv_vst = np.array([1.0 / f.stribeck_velocity_m_s for f in frictions])
        self._delta = np.array([f.form_factor for f in frictions])
        self._params = (self._drop_n.tolist(), self._inv_vst.tolist(), self._delta.tolist())
        self.table = np.array([self._drop_n, self._inv_vst, self._delta])  # rows as sim_node.cycle_kernel reads

    def forces_n(self, v_m_s: list[float]) -> list[float]:
        """`force_n` for Python floats (a per-step loop in Python: no numpy call overhead)."""
        return [
            d * math.copysign(1.0 - math.exp(-((abs(v) * k) ** e)), v)
            for d, k, e, v in zip(self._params[0], self._params[1], self._params[2], v_m_s)
        ]

    def force_n(self, v_m_s: np.ndarray) -> np.ndarray:
        """Force on the carriage (same sign as v: it gives back part of the Coulomb force F_S)."""
        shape = np.copysign(1.0 - np.exp(-((np.abs(v_m_s) * self._inv_vst) ** self._delta)), v_m_s)
        return np.asarray(self._drop_n * shape, dtype=float)
