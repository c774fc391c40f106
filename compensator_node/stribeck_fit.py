"""Stribeck friction curve (paper Eq. (4), DESIGN §6) and its fit by differential evolution (ROS-free).

    F(v) = sign(v) (F_k + (F_S − F_k) exp(−(|v|/v_St)^δ) + σ |v|)

F_S breakaway force (the limit v → 0⁺), F_k kinetic friction, v_St Stribeck velocity, δ form factor,
σ viscosity. The paper fits the four parameters besides F_S to forces from constant-velocity runs with a genetic
algorithm; here scipy.optimize.differential_evolution (an evolutionary method of the same family) minimises
the relative squared error Σ ((F(v_i) − F_i) / F_i)² over all five, then polishes with L-BFGS-B. The search
runs over F_k = r F_S with 0 < r <= 1 (the Stribeck effect is a drop): with F_k free up to the force bound,
noise-free data on 0.003 … 0.83 m/s drew the search (seed 1, population sizes 10 … 30) into F_k at that bound,
δ = 3, σ = 0 (a cubic rise in place of the drop, parameters off by up to 900 %); with r, seeds 0, 1, 2 and
population sizes 10 … 30 all recover Table 2 exactly.

The friction current of the Kalman strategies and of identification (`friction_current_a`) takes a speed below
one scale count per cycle as standstill, where Eq. (4) says nothing: the guide then holds the carriage with
whatever force balances it (below F_S), and sign(v) of a velocity at the solver's round-off (~1e-19 m/s on a z
axis at rest) put ±F_S / K_M into the current's residual. kalman_current, batch engine, reference plant, noise on:
focus |z error| on the mousehole / corner r5 / r18 at 50 m/min 44.75 / 62.85 / 19.03 µm with sign(v), 0.14 µm
with the standstill; contour 43.72 / 89.04 / 91.87 → 43.72 / 83.04 / 94.72 µm (a standstill of 10 × that speed:
46.25 / 94.16 / 100.80 µm). The identified models are bit-identical either way (no identification sample moves
that slowly).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from scipy.optimize import differential_evolution


@dataclass(frozen=True)
class StribeckParams:
    breakaway_force_n: float  # F_S
    kinetic_force_n: float  # F_k
    stribeck_velocity_m_s: float  # v_St
    form_factor: float  # δ
    viscosity_n_s_m: float  # σ

    def as_dict(self) -> dict[str, float]:
        return {k: float(v) for k, v in asdict(self).items()}

    def as_array(self) -> np.ndarray:
        return np.array(list(self.as_dict().values()))


def stribeck_force_n(velocity_m_s: np.ndarray | float, p: StribeckParams) -> np.ndarray:
    """F(v) of Eq. (4), elementwise; F(0) = 0 (sign(0) = 0)."""
    v = np.asarray(velocity_m_s, dtype=float)
    return _force(np.abs(v), np.sign(v), p.breakaway_force_n, p.kinetic_force_n, p.stribeck_velocity_m_s,
                  p.form_factor, p.viscosity_n_s_m)


def standstill_speed_m_s(scale_resolution_m: float, control_period_s: float) -> float:
    """The speed of one scale count per cycle: below it a measured velocity tells no motion (module doc)."""
    return scale_resolution_m / control_period_s


def friction_current_a(velocity_m_s: np.ndarray | float, p: StribeckParams, motor_constant_n_a: float,
                       standstill_m_s: float) -> np.ndarray:
    """F(v) / K_M of Eq. (4), zero where |v| < `standstill_m_s` (module doc), elementwise."""
    v = np.asarray(velocity_m_s, dtype=float)
    return np.where(np.abs(v) < standstill_m_s, 0.0, stribeck_force_n(v, p)) / motor_constant_n_a


def _force(speed: np.ndarray, sign: np.ndarray, breakaway_n: float, kinetic_n: float, stribeck_m_s: float,
           form_factor: float, viscosity_n_s_m: float) -> np.ndarray:
    """Eq. (4) of |v| and sign(v) given apart (the fit's cost evaluates it on fixed speeds)."""
    magnitude = (kinetic_n + (breakaway_n - kinetic_n) * np.exp(-((speed / stribeck_m_s) ** form_factor))
                 + viscosity_n_s_m * speed)
    return np.asarray(sign * magnitude, dtype=float)


def fit_stribeck(speed_m_s: np.ndarray, force_n: np.ndarray, max_force_n: float, max_speed_m_s: float,
                 seed: int = 0) -> StribeckParams:
    """Parameters of Eq. (4) fitted to friction forces F_i > 0 measured at speeds v_i > 0.

    Search box: F_S in (0, max_force_n], F_k / F_S in (0, 1], v_St in (0, max_speed_m_s], δ in [0.3, 3],
    σ in [0, 10 max_force_n / max_speed_m_s].
    """
    v = np.asarray(speed_m_s, dtype=float)
    f = np.asarray(force_n, dtype=float)
    if np.any(v <= 0) or np.any(f <= 0):
        raise ValueError("fit_stribeck needs positive speeds and friction forces")

    def params(theta: np.ndarray) -> StribeckParams:
        return StribeckParams(theta[0], theta[0] * theta[1], *theta[2:])

    speed, sign = np.abs(v), np.sign(v)

    def cost(theta: np.ndarray) -> float:  # stribeck_force_n(v, params(theta)), without building the parameters
        model = _force(speed, sign, theta[0], theta[0] * theta[1], theta[2], theta[3], theta[4])
        return float(np.sum(((model - f) / f) ** 2))

    bounds = [(1e-3 * max_force_n, max_force_n), (1e-3, 1.0),
              (1e-4 * max_speed_m_s, max_speed_m_s), (0.3, 3.0), (0.0, 10.0 * max_force_n / max_speed_m_s)]
    result = differential_evolution(cost, bounds, seed=seed, tol=1e-10, atol=0.0, maxiter=3000, popsize=15,
                                    polish=True)
    return params(result.x)
