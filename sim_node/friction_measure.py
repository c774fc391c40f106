"""Measuring the guide friction on the plant, as the paper's Table 1 was measured on the machine (ROS-free).

- Constant speed (rows 13, 32.5, 65 m/min): the X axis cruises along +x after a smooth start; at constant
  speed the drive force F = K_M i balances the friction, so its mean over the settled part is F(v).
  The structure is rigid (the guide friction is the same, and no lightly damped bridge mode has to ring out).
- Breakaway (row 0 m/min, the limit v → 0⁺): drives off, the X motor force ramped slowly from below F_S;
  the friction force is the generalised force of the guide (constraint + passive + the Stribeck drop), and
  its largest value before the axis slides away is the breakaway force.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from hybridpos.config import MachineConfig, load_config
from hybridpos.pva import Pva, PvaSegment
from sim_node.friction import StribeckDrop
from sim_node.mjcf import GantryModel
from sim_node.plant import Plant

M_MIN = 1.0 / 60.0  # m/s per m/min


def rigid_config(noise: bool = False) -> MachineConfig:
    """The reference machine with welded compliance (and the sensor noise off unless asked)."""
    return load_config(overrides={"plant": {"structure": "rigid"}, "sensors": {"noise_enabled": noise}})


def cruise(speed_m_s: float, t_s: float, ramp_s: float) -> Pva:
    """Smooth start (cubic velocity ramp over ramp_s) to a constant speed along +x from the start at x = 0."""
    u = min(t_s / ramp_s, 1.0)
    if u < 1.0:
        p = speed_m_s * ramp_s * (u**3 - u**4 / 2)
        v, a = speed_m_s * (3 * u**2 - 2 * u**3), speed_m_s / ramp_s * (6 * u - 6 * u**2)
    else:
        p, v, a = speed_m_s * (ramp_s / 2 + t_s - ramp_s), speed_m_s, 0.0
    return Pva(np.array([p, 0.0, 0.0]), np.array([v, 0.0, 0.0]), np.array([a, 0.0, 0.0]))


def drive_force_at_constant_speed_n(speed_m_s: float, config: MachineConfig | None = None, *, ramp_s: float = 0.1,
                                    settle_s: float = 0.2, measure_s: float = 0.1) -> float:
    """Mean X drive force K_M i over `measure_s` after `settle_s` (the ramp included) at constant speed."""
    plant = Plant(config or rigid_config())
    period_s = plant.config.timing.control_period_s
    period_ns = plant.config.timing.control_period_ns
    settle, total = round(settle_s / period_s), round((settle_s + measure_s) / period_s)
    forces = []
    for k in range(total):
        plant.step(PvaSegment(k * period_ns, period_s, cruise(speed_m_s, k * period_s, ramp_s),
                              cruise(speed_m_s, (k + 1) * period_s, ramp_s)))
        if k >= settle:
            forces.append(plant.drives.current_a[0] * plant.config.plant.drives.x.motor_constant_n_a)
    return float(np.mean(forces))


@dataclass(frozen=True)
class BreakawayRamp:
    """One slow force ramp on the X axis: motor force, friction force and speed at every physics step."""

    time_s: np.ndarray
    motor_force_n: np.ndarray
    friction_n: np.ndarray
    speed_m_s: np.ndarray

    @property
    def breakaway_force_n(self) -> float:
        return float(self.friction_n.max())


def breakaway_ramp(config: MachineConfig | None = None, *, start_n: float = 550.0, rate_n_s: float = 200.0,
                   duration_s: float = 1.0) -> BreakawayRamp:
    """Drives off, motor force start_n + rate_n_s · t on X for duration_s, MuJoCo stepped at the physics period."""
    config = config or rigid_config()
    dt = config.timing.physics_period_s
    gantry = GantryModel(config.plant, dt)
    model, data = gantry.model, gantry.data
    drop = StribeckDrop(config.plant.friction.axes())
    km, dof = config.plant.drives.x.motor_constant_n_a, int(gantry.drive_dof[0])
    n = round(duration_s / dt)
    time_s = dt * np.arange(n)
    motor = start_n + rate_n_s * time_s
    friction, speed = np.empty(n), np.empty(n)
    for i in range(n):
        data.ctrl[0] = motor[i] / km
        data.qfrc_applied[gantry.drive_dof] = drop.forces_n(data.qvel[gantry.drive_dof].tolist())
        mujoco.mj_step(model, data)
        friction[i] = -(data.qfrc_constraint[dof] + data.qfrc_passive[dof] + data.qfrc_applied[dof])
        speed[i] = data.qvel[dof]
    return BreakawayRamp(time_s, motor, friction, speed)
