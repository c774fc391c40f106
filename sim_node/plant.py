"""The plant core: the reference gantry in MuJoCo, stepped one control cycle at a time (ROS-free).

`step(command)` integrates [t_k, t_k+1] under the two-point PVA axis command: every physics step the
cascade drives (sim_node.drives) follow the quintic-Hermite sample of the command, the Stribeck drop of
the friction is applied (sim_node.friction; Coulomb and viscous parts are MuJoCo joint friction and
damping), and MuJoCo steps, the whole cycle in one compiled loop (sim_node.cycle_kernel). Once per control
cycle the bridge modes are set for the Y position (c(a) = c0/Q(a), m(a) = m0/Q(a), sim_node.mjcf). The
output holds the sensors at t_k+1 (sim_node.sensors, with the injected faults of sim_node.faults) and tcp_true
at every physics step of (t_k, t_k+1]. `run` is K such steps of an open-loop command sequence at once (the same
numbers, no per-cycle objects: identification runs).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from hybridpos import contract
from hybridpos.config import MachineConfig
from hybridpos.errors import RunFailed
from hybridpos.pva import Pva, PvaSegment
from sim_node.cycle_kernel import CURRENT, all_finite, run_cycle, within
from sim_node.drives import CascadeDrives
from sim_node.faults import SensorFaults, SensorReadings
from sim_node.friction import StribeckDrop
from sim_node.mjcf import GantryModel
from sim_node.sensors import SensorModel

_TRAVEL_TOLERANCE_M = 1e-9


class PlantFault(RunFailed):
    """A command the plant cannot execute (NaN/inf, out of travel) or a diverged state: controlled stop."""


@dataclass(frozen=True, slots=True)
class PlantOutput:
    """Everything the plant publishes for one cycle, stamped t_k (describing (t_k−1, t_k])."""

    scale_position_m: np.ndarray  # (3,) linear scale readings
    scale_velocity_m_s: np.ndarray  # (3,)
    specific_force_m_s2: np.ndarray  # (3,) accelerometer at the scanner head, machine frame
    drive_current_a: np.ndarray  # (3,)
    tcp_time_s: np.ndarray  # (n,) fine times relative to t_k, in (−T, 0]
    tcp_true_m: np.ndarray  # (n, 3) focal point without scanner deflection


@dataclass(frozen=True, slots=True)
class PlantRun:
    """The outputs of `Plant.run`, one row per cycle k (stamped t_k+1): the fields of PlantOutput stacked."""

    scale_position_m: np.ndarray  # (K, 3)
    scale_velocity_m_s: np.ndarray  # (K, 3)
    specific_force_m_s2: np.ndarray  # (K, 3)
    drive_current_a: np.ndarray  # (K, 3)
    tcp_time_s: np.ndarray  # (n,) fine times relative to the stamp, as in PlantOutput
    tcp_true_m: np.ndarray  # (K, n, 3)

    @staticmethod
    def stacked(outputs: list[PlantOutput]) -> PlantRun:
        def rows(name: str) -> np.ndarray:
            return np.array([getattr(o, name) for o in outputs])

        return PlantRun(rows("scale_position_m"), rows("scale_velocity_m_s"), rows("specific_force_m_s2"),
                        rows("drive_current_a"), outputs[0].tcp_time_s, rows("tcp_true_m"))


def _interpolation_matrix(tau_s: np.ndarray, period_s: float) -> np.ndarray:
    """M (3n, 6) with [p; v; a](τ) = M [p0; v0; a0; p1; v1; a1]: the quintic Hermite of PvaSegment, as a matrix.

    Columns come from `PvaSegment.coefficients` on unit end conditions (the interpolation is linear in them),
    so one matrix product replaces the per-cycle polynomial evaluation.
    """
    basis = np.eye(6)
    columns = [
        PvaSegment(0, period_s, Pva(e[0:1], e[1:2], e[2:3]), Pva(e[3:4], e[4:5], e[5:6])).coefficients()[:, 0]
        for e in basis
    ]
    h = np.array(columns).T  # (6 coefficients, 6 end conditions)
    k = np.arange(6)
    t = tau_s[:, None]
    vander_p = t**k
    vander_v = k * t ** np.maximum(k - 1, 0) * (k > 0)
    vander_a = k * (k - 1) * t ** np.maximum(k - 2, 0) * (k > 1)
    return np.asarray(np.vstack([vander_p, vander_v, vander_a]) @ h, dtype=float)


class Plant:
    """The gantry plant; `step(command)` integrates one control period and returns the sensors at its end.

    The simulated machine is `config.actual_plant()`: `plant` with the scenario's `plant_actual` merged, and
    under `plant_drift` `config.plant_at(t_k)` from cycle k on: each cycle whose value differs from the last
    one's takes every MuJoCo parameter of it (GantryModel.set_plant), the drive gains and the friction; the
    drives' feed-forward masses stay the nominal machine's. Its sensors report the scenario's `faults`
    (sim_node.faults).
    """

    def __init__(self, config: MachineConfig) -> None:
        self.config = config
        timing, actual = config.timing, config.actual_plant()
        self._steps, self._dt = timing.physics_steps_per_cycle, timing.physics_period_s
        self.gantry = GantryModel(actual, self._dt)
        self.model, self.data = self.gantry.model, self.gantry.data
        # the drives' feed-forward masses are commissioned on the nominal machine (DESIGN §10: plant_actual)
        self.drives = CascadeDrives(actual.drives, config.plant.axis_masses_kg(), self._dt)
        self._drop = StribeckDrop(actual.friction.axes())
        self.plant_now = actual  # the simulated machine in the present cycle
        self.sensors = SensorModel(config.sensors, timing.control_period_s, self._dt)
        self.faults = SensorFaults(config.faults, timing.control_period_ns)
        self._interpolation = _interpolation_matrix(
            self._dt * np.arange(self._steps), timing.control_period_s
        )
        self._fine_time = self._dt * (np.arange(1, self._steps + 1) - self._steps)
        self._bounds = np.array(config.travel.bounds())
        self._low_m, self._high_m = self._bounds[:, 0] - _TRAVEL_TOLERANCE_M, self._bounds[:, 1] + _TRAVEL_TOLERANCE_M
        mujoco.mj_forward(self.model, self.data)
        self._model_address, self._data_address = self.model._address, self.data._address
        self._bridge_qpos = int(self.gantry.drive_qpos[1])

    def follow_drift(self, t_s: float) -> None:
        """The simulated machine at t (`plant_drift`); no-op when it is the present one."""
        plant = self.config.plant_at(t_s)
        if plant == self.plant_now:
            return
        self.plant_now = plant
        self.gantry.set_plant(plant)
        self.drives.set_gains(plant.drives, self.config.plant.axis_masses_kg(), self._dt)
        self._drop = StribeckDrop(plant.friction.axes())

    def set_noise(self, enabled: bool) -> None:
        """Switch the sensor noise on or off (the seeded stream goes on where it was)."""
        self.sensors.noise_enabled = enabled

    def set_bridge_position(self, y_m: float) -> float:
        """Set the bridge modes for Y slide position y (done every cycle by `step`); returns Q(a)."""
        return self.gantry.set_bridge_position(y_m)

    def _output(self, stamp_ns: int, tcp_true_m: np.ndarray, specific_force_m_s2: np.ndarray) -> PlantOutput:
        g, data = self.gantry, self.data
        r = self.faults.apply(stamp_ns, SensorReadings(*self.sensors.measure(
            data.qpos[g.drive_qpos], data.qvel[g.drive_dof], specific_force_m_s2, self.drives.current_a)))
        return PlantOutput(r.scale_position_m, r.scale_velocity_m_s, r.specific_force_m_s2, r.drive_current_a,
                           self._fine_time, tcp_true_m)

    def initial_output(self) -> PlantOutput:
        """Sensors at t_0: the machine has been at rest at its start position."""
        n = self._steps
        tcp = np.repeat(self.data.site_xpos[self.gantry.tcp_site][None, :], n, axis=0)
        return self._output(0, tcp, np.repeat(self.data.sensordata[None, :3], n, axis=0))

    def sample(self, command: PvaSegment) -> np.ndarray:
        """p, v, a of the command's quintic at the start of every physics step, stacked (3n, 3); checked."""
        if command.duration_s != self.config.timing.control_period_s:
            raise PlantFault(
                f"axis command stamped {command.t0_ns} ns lasts {command.duration_s} s, not the "
                f"control period {self.config.timing.control_period_s} s; controlled stop"
            )
        ends = np.array(
            [command.start.p, command.start.v, command.start.a, command.end.p, command.end.v, command.end.a],
            dtype=float,
        )
        if not all_finite(ends):
            self._refuse(command.t0_ns, ends, ends)
        return self._sampled(command.t0_ns, ends)

    def _sampled(self, t0_ns: int, ends: np.ndarray) -> np.ndarray:
        """The interpolation of finite end conditions (6, 3), its positions checked against the travel."""
        pva: np.ndarray = self._interpolation @ ends
        if not within(pva[: self._steps], self._low_m, self._high_m):
            self._refuse(t0_ns, ends, pva[: self._steps])
        return pva

    def _refuse(self, t0_ns: int, ends: np.ndarray, p_m: np.ndarray) -> None:
        """Raise PlantFault for the first end condition that is not finite, or the first position outside."""
        if not np.isfinite(ends).all():
            row, axis = np.argwhere(~np.isfinite(ends))[0]
            name = ("start", "end")[row // 3] + " " + ("position", "velocity", "acceleration")[row % 3]
            raise PlantFault(
                f"axis command stamped {t0_ns} ns: {'xyz'[axis]} {name} is "
                f"{ends[row, axis]} (not finite); controlled stop"
            )
        i, axis = np.argwhere((p_m < self._low_m) | (p_m > self._high_m))[0]
        lo, hi = self._bounds[axis]
        raise PlantFault(
            f"axis command stamped {t0_ns} ns: {'xyz'[axis]} position "
            f"{p_m[i, axis]:.6g} m is outside the travel [{lo:g}, {hi:g}] m; controlled stop"
        )

    def step(self, command: PvaSegment) -> PlantOutput:
        """Integrate [t_k, t_k+1] under the axis command for that period; sensors at t_k+1."""
        pva = self.sample(command)
        if self.config.plant_drift:
            self.follow_drift(contract.ns_to_seconds(command.t0_ns))
        n = self._steps
        tcp, acc = np.empty((n, 3)), np.empty((n, 3))
        self._integrate(command.t0_ns, pva, acc, tcp)
        return self._output(command.t0_ns + self.config.timing.control_period_ns, tcp, acc)

    def run(self, t0_ns: int, ends: np.ndarray) -> PlantRun:
        """K consecutive `step`s from t0_ns, the commands given by their end conditions (K, 6, 3): per cycle
        [p, v, a at t_k; p, v, a at t_k+1] of the three axes. The same numbers as K `step` calls, without
        per-cycle objects (for open-loop command sequences: identification runs). With drift or sensor faults
        (per-stamp behaviour) it is those `step` calls."""
        period_s, period_ns = self.config.timing.control_period_s, self.config.timing.control_period_ns
        if self.config.plant_drift or self.faults:
            return PlantRun.stacked([self.step(PvaSegment(t0_ns + k * period_ns, period_s, Pva(*e[:3]), Pva(*e[3:])))
                                     for k, e in enumerate(ends)])
        ends = np.asarray(ends, dtype=float)
        count, n = len(ends), self._steps
        if not all_finite(ends):
            k = int(np.argwhere(~np.isfinite(ends).reshape(count, -1).all(axis=1))[0, 0])
            self._refuse(t0_ns + k * period_ns, ends[k], ends[k])
        qpos, qvel, g = self.data.qpos, self.data.qvel, self.gantry
        tcp, acc = np.empty((count, n, 3)), np.empty((n, 3))
        true, velocity = np.empty((count, 3, 3)), np.empty((count, 3))  # per cycle: position, acceleration, current
        for k in range(count):
            stamp_ns = t0_ns + k * period_ns
            self._integrate(stamp_ns, self._sampled(stamp_ns, ends[k]), acc, tcp[k])
            true[k] = qpos[g.drive_qpos], self.sensors.filter_acceleration(acc), self.drives.state[CURRENT]
            velocity[k] = qvel[g.drive_dof]
        position, specific_force, current = self.sensors.readings(true).transpose(1, 0, 2)
        return PlantRun(position, velocity, specific_force, current, self._fine_time, tcp)

    def _integrate(self, t0_ns: int, pva: np.ndarray, acc: np.ndarray, tcp: np.ndarray) -> None:
        """The physics steps of the cycle from t0_ns under the sampled command (sim_node.cycle_kernel)."""
        g, data = self.gantry, self.data
        g.set_bridge_position(float(data.qpos[self._bridge_qpos]))
        if not run_cycle(self._model_address, self._data_address, data.qpos, data.qvel, data.ctrl,
                         data.qfrc_applied, data.sensordata, data.site_xpos, g.tcp_site, g.drive_qpos, g.drive_dof,
                         pva, self.drives.gains, self._drop.table, self.drives.state, acc, tcp):
            raise PlantFault(
                f"plant state diverged in the period starting {t0_ns} ns; controlled stop"
            )
