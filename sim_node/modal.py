"""Modal analysis of the linearised MuJoCo gantry with the drives locked.

At Y slide position y the model is linearised about rest: M = ∂²T/∂q̇² (MuJoCo's joint-space inertia),
K = −∂(qfrc_passive − qfrc_bias)/∂q and D = −∂(qfrc_passive − qfrc_bias)/∂q̇ by central differences. The
drive joints are removed (locked: their rows and columns dropped) and the generalised eigenproblem
K φ = ω² M φ gives the undamped frequencies; the TCP Jacobian gives each mode's dominant direction.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
import scipy.linalg

from hybridpos.config import PlantConfig
from sim_node.mjcf import GantryModel

_STEP = 1e-7  # central-difference step in qpos/qvel


@dataclass(frozen=True)
class Modes:
    """Undamped modes at one Y position: frequencies (Hz, ascending), damping ratios, TCP direction."""

    y_m: float
    q: float
    frequency_hz: np.ndarray
    damping_ratio: np.ndarray
    direction: tuple[str, ...]  # 'x', 'y', 'z' or 'r' (no TCP translation): dominant TCP motion

    def first(self, direction: str) -> float:
        """The lowest frequency whose mode moves the TCP mainly along `direction`."""
        return float(next(f for f, d in zip(self.frequency_hz, self.direction) if d == direction))


def _derivative(model: mujoco.MjModel, data: mujoco.MjData, field: np.ndarray) -> np.ndarray:
    nv = model.nv
    jac = np.zeros((nv, nv))
    for j in range(nv):
        forces = []
        for sign in (1.0, -1.0):
            field[j] += sign * _STEP
            mujoco.mj_forward(model, data)
            forces.append(data.qfrc_passive - data.qfrc_bias)
            field[j] -= sign * _STEP
        jac[:, j] = -(forces[0] - forces[1]) / (2 * _STEP)
    return jac


def linearise(
    plant: PlantConfig, physics_period_s: float, y_m: float
) -> tuple[GantryModel, np.ndarray, np.ndarray, np.ndarray]:
    """(model, M, K, D) of the gantry at rest with the Y slide at y."""
    gantry = GantryModel(plant, physics_period_s)
    model, data = gantry.model, gantry.data
    gantry.set_bridge_position(y_m)
    data.qpos[gantry.drive_qpos[1]] = y_m
    mujoco.mj_forward(model, data)
    mass = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, mass)
    stiffness = _derivative(model, data, data.qpos)
    damping = _derivative(model, data, data.qvel)
    mujoco.mj_forward(model, data)
    return gantry, mass, stiffness, damping


def modes(plant: PlantConfig, physics_period_s: float, y_m: float) -> Modes:
    """The structural modes with all drives locked at Y position y."""
    gantry, mass, stiffness, damping = linearise(plant, physics_period_s, y_m)
    model, data = gantry.model, gantry.data
    keep = np.setdiff1d(np.arange(model.nv), gantry.drive_dof)
    m, k, d = (a[np.ix_(keep, keep)] for a in (mass, stiffness, damping))
    omega2, shapes = scipy.linalg.eigh(k, m)
    omega = np.sqrt(np.maximum(omega2, 0.0))
    zeta = np.einsum("im,ij,jm->m", shapes, d, shapes) / (2.0 * omega)  # mass-normalised shapes
    jac = np.zeros((3, model.nv))
    mujoco.mj_jacSite(model, data, jac, None, gantry.tcp_site)
    tcp = jac[:, keep] @ shapes
    size = np.abs(tcp).max(axis=0)
    direction = tuple(
        "xyz"[int(np.argmax(np.abs(tcp[:, i])))] if size[i] > 1e-9 else "r" for i in range(len(omega))
    )
    return Modes(y_m, gantry.q, omega / (2 * np.pi), zeta, direction)
