"""The plant core: MuJoCo model of the gantry, stepped one control cycle at a time (ROS-free).

Foundation version: three rigid slide joints (x bridge, y slide, z slide) driven by a PD drive with
acceleration feed-forward (and gravity compensation on z) that interpolates the two-point PVA command at
every physics step (DESIGN §3). Sensors: linear scale (joint position, quantised, noisy), accelerometer
(specific force at the scanner head), drive current (force / K_M, limited), tcp_true at every physics step.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from hybridpos.config import MachineConfig
from hybridpos.contract import GRAVITY_M_S2
from hybridpos.pva import PvaSegment


@dataclass(frozen=True, slots=True)
class PlantOutput:
    """Everything the plant publishes for one cycle, stamped t_k (describing (t_k−1, t_k])."""

    scale_position_m: np.ndarray  # (3,) linear scale readings
    scale_velocity_m_s: np.ndarray  # (3,)
    specific_force_m_s2: np.ndarray  # (3,) accelerometer at the scanner head, machine frame
    drive_current_a: np.ndarray  # (3,)
    tcp_time_s: np.ndarray  # (n,) fine times relative to t_k, in (−T, 0]
    tcp_true_m: np.ndarray  # (n, 3) focal point without scanner deflection


def _mjcf(config: MachineConfig) -> str:
    x, y, z = config.plant.axes()
    dt = config.timing.physics_period_s
    (x0, x1), (y0, y1), (z0, z1) = config.travel.bounds()
    return f"""
<mujoco model="hybridpos_rigid_gantry">
  <option timestep="{dt}" gravity="0 0 -{GRAVITY_M_S2}" integrator="Euler"/>
  <worldbody>
    <body name="bridge">
      <joint name="x" type="slide" axis="1 0 0" range="{x0} {x1}"/>
      <inertial pos="0 0 0" mass="{x.moving_mass_kg - y.moving_mass_kg - z.moving_mass_kg}" diaginertia="1 1 1"/>
      <body name="y_slide">
        <joint name="y" type="slide" axis="0 1 0" range="{y0} {y1}"/>
        <inertial pos="0 0 0" mass="{y.moving_mass_kg - z.moving_mass_kg}" diaginertia="1 1 1"/>
        <body name="z_slide">
          <joint name="z" type="slide" axis="0 0 1" range="{z0} {z1}"/>
          <inertial pos="0 0 0" mass="{z.moving_mass_kg}" diaginertia="1 1 1"/>
          <site name="tcp" pos="0 0 0"/>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor joint="x"/><motor joint="y"/><motor joint="z"/>
  </actuator>
</mujoco>"""


class Plant:
    """The gantry plant; `step(command)` integrates one control period and returns the sensors at its end."""

    def __init__(self, config: MachineConfig) -> None:
        self.config = config
        self.model = mujoco.MjModel.from_xml_string(_mjcf(config))
        self.data = mujoco.MjData(self.model)
        axes = config.plant.axes()
        self._mass = np.array([a.moving_mass_kg for a in axes])
        self._kp = np.array([a.position_stiffness_n_m for a in axes])
        self._kd = np.array([a.velocity_damping_n_s_m for a in axes])
        self._km = np.array([a.motor_constant_n_a for a in axes])
        self._i_max = np.array([a.current_limit_a for a in axes])
        self._gravity = np.array([0.0, 0.0, GRAVITY_M_S2 * axes[2].moving_mass_kg])
        self._steps = config.timing.physics_steps_per_cycle
        self._dt = config.timing.physics_period_s
        self._site = self.model.site("tcp").id
        sensors = config.sensors
        self._rng = np.random.default_rng(sensors.seed)
        self._noise = sensors.noise_enabled
        self._force = self._gravity.copy()
        self.data.ctrl[:] = self._force
        mujoco.mj_forward(self.model, self.data)

    def _measure(self, tcp_time_s: np.ndarray, tcp_true_m: np.ndarray) -> PlantOutput:
        s = self.config.sensors
        pos = self.data.qpos.copy()
        vel = self.data.qvel.copy()
        acc = self.data.qacc.copy() + np.array([0.0, 0.0, GRAVITY_M_S2])
        current = np.clip(self._force / self._km, -self._i_max, self._i_max)
        if self._noise:
            pos = pos + self._rng.normal(0.0, s.scale_noise_std_m, 3)
            acc = acc + self._rng.normal(0.0, s.accelerometer_noise_std_m_s2, 3)
            current = current + self._rng.normal(0.0, s.current_noise_std_a, 3)
        if s.scale_resolution_m > 0:
            pos = np.round(pos / s.scale_resolution_m) * s.scale_resolution_m
        return PlantOutput(pos, vel, acc, current, tcp_time_s, tcp_true_m)

    def initial_output(self) -> PlantOutput:
        """Sensors at t_0: the machine has been at rest at its start position."""
        n = self._steps
        tcp = np.repeat(self.data.site_xpos[self._site][None, :], n, axis=0)
        return self._measure(-self._dt * np.arange(n - 1, -1, -1), tcp)

    def step(self, command: PvaSegment) -> PlantOutput:
        """Integrate [t_k, t_k+1] under the axis command for that period; sensors at t_k+1."""
        n, dt = self._steps, self._dt
        tau = dt * np.arange(n)  # each physics step uses the command at its start
        p_cmd, v_cmd, a_cmd = command.sample(tau)
        tcp = np.empty((n, 3))
        data, model = self.data, self.model
        for i in range(n):
            force = (self._mass * a_cmd[i] + self._kp * (p_cmd[i] - data.qpos) + self._kd * (v_cmd[i] - data.qvel)
                     + self._gravity)
            self._force = np.clip(force, -self._i_max * self._km, self._i_max * self._km)
            data.ctrl[:] = self._force
            mujoco.mj_step(model, data)
            tcp[i] = data.site_xpos[self._site]
        return self._measure(dt * (np.arange(1, n + 1) - n), tcp)
