"""Identification runs: drive a plant with excitation commands, fit friction and one model per axis.

Per axis (the other axes rest; y at `at_y_m`), on one plant instance (sim_node.plant.Plant: `initial_output()`,
`run(t0_ns, command end conditions) -> PlantRun`); the math is compensator_node.identify's:
 1. friction (signal `current` only): constant-velocity runs at ± v_i; F(v_i) = K_M (ī(+v_i) − ī(−v_i)) / 2
    (Hann-weighted mean currents over each hold after ramps of at least `friction_ramp_s`; gravity and
    offsets cancel; see `_friction_runs`), fitted with compensator_node.stribeck_fit;
 2. an identification run (smoothed steps at PRBS times, +v0) and a validation run (equal dwell times, −v0);
    step heights for a peak commanded acceleration a_max = `current_fraction` · (K_M I_max − F_S) / m, m the
    drives' feed-forward mass, so the current stays below 50 % of its limit;
 3. signals and model fit: compensator_node.identify (`axis_record`, `fit_model`);
 4. NRMSE fit % on the mousehole as well (21 m/min, at x = z = 0 and the model's y, DESIGN §5): the planned
    path driven on the same plant as the command, strategy `none`; x and y move together, so the per-axis model
    meets the cross-coupling it leaves out. z does not move on it (no mousehole fit).
This is the offline tool a real machine's calibration run would be: it reads tcp_true (the paper's external
measuring system), which the compensator never does.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from compensator_node.excitation import AxisProfile, axis_excitation, constant_velocity_run, step_height_for
from compensator_node.identify import (
    FIT_ONLY_FIELDS,
    SIGNALS,
    AxisIdentification,
    AxisRecord,
    IdentificationSettings,
    axis_record,
    fit_model,
    identification_moesp,
    velocity_dc_target,
)
from compensator_node.sensor_timing import SensorTiming, fit_sensor_timing
from compensator_node.statespace import StateSpaceModel
from compensator_node.stribeck_fit import StribeckParams, fit_stribeck, standstill_speed_m_s
from compensator_node.subspace import nrmse_fit_percent
from hybridpos.config import MachineConfig
from hybridpos.contract import AXES
from hybridpos.programs import mousehole_gcode
from hybridpos.pva import PvaSegment
from trajectory_node.gcode import parse_program
from trajectory_node.planner import plan_path
from trajectory_node.stream import setpoint_segment


class PlantProtocol(Protocol):
    """What the pipeline needs from sim_node.plant.Plant (outputs as sim_node.plant.PlantOutput and PlantRun)."""

    def initial_output(self) -> Any: ...

    def run(self, t0_ns: int, ends: np.ndarray) -> Any: ...


_PER_CYCLE = ("scale_position_m", "scale_velocity_m_s", "specific_force_m_s2", "drive_current_a", "tcp_true_m")


@dataclass(frozen=True)
class Rows:
    """Per cycle k of a run: the stamp t_k (ns), the command's end conditions (K, 6, 3) = [p, v, a at t_k;
    p, v, a at t_k+1] of the three axes, and the sensors stamped t_k (`sensors`: the fields of PlantRun)."""

    t0_ns: np.ndarray
    ends: np.ndarray
    sensors: Any

    def __getitem__(self, rows: slice) -> Rows:
        return Rows(self.t0_ns[rows], self.ends[rows], _with_rows(self.sensors, lambda a: a[rows]))


def _with_rows(sensors: Any, per_cycle: Callable[[np.ndarray], np.ndarray]) -> Any:
    """`sensors` (a PlantRun) with `per_cycle` applied to each per-cycle field."""
    return dataclasses.replace(sensors, **{name: per_cycle(getattr(sensors, name)) for name in _PER_CYCLE})


class Driver:
    """Runs one plant through command sequences, keeping t_k contiguous and the last command's end."""

    def __init__(self, plant: PlantProtocol, period_s: float) -> None:
        self.plant, self.period_s = plant, period_s
        self.k = 0
        first = plant.initial_output()
        self.last = _with_rows(first, lambda a: np.asarray(a)[None])  # the sensors stamped t_k, one row
        self.position_m = np.array(first.scale_position_m, dtype=float).round(6)

    def run(self, profile: AxisProfile, axis: int) -> Rows:
        """The rows of every cycle of the profile (this axis moves, the others rest); the plant ends at its end."""
        k = np.arange(profile.cycles)
        ends = np.zeros((profile.cycles, 6, 3))
        ends[:, 0], ends[:, 3] = self.position_m, self.position_m
        for row, samples in enumerate((profile.p_m, profile.v_m_s, profile.a_m_s2)):
            ends[:, row, axis], ends[:, row + 3, axis] = samples[k], samples[k + 1]
        rows = self._run(ends)
        self.position_m[axis] = profile.p_m[-1]
        return rows

    def run_path(self, segments: list[PvaSegment]) -> Rows:
        """The rows of 3-axis command segments relative to the rest position."""
        ends = np.array([[s.start.p, s.start.v, s.start.a, s.end.p, s.end.v, s.end.a] for s in segments],
                        dtype=float)
        ends[:, 0] += self.position_m
        ends[:, 3] += self.position_m
        rows = self._run(ends)
        self.position_m = np.array(ends[-1, 3], dtype=float)
        return rows

    def _run(self, ends: np.ndarray) -> Rows:
        t0_ns = np.array([round(k * self.period_s * 1e9) for k in range(self.k, self.k + len(ends))])
        after = self.plant.run(int(t0_ns[0]), ends)  # stamped t_k+1
        sensors = _with_rows(after, lambda a: a)
        sensors = dataclasses.replace(sensors, **{name: np.concatenate([getattr(self.last, name),
                                                                        getattr(after, name)[:-1]])
                                                  for name in _PER_CYCLE})
        self.last = _with_rows(after, lambda a: a[-1:])
        self.k += len(ends)
        return Rows(t0_ns, ends, sensors)

    def move(self, axis: int, target_m: float, speed_m_s: float = 0.5) -> None:
        """A smooth point-to-point move of one axis (rest to rest)."""
        distance = target_m - self.position_m[axis]
        if abs(distance) < 1e-9:
            return
        duration = max(abs(distance) / speed_m_s, 0.3)
        t = np.arange(round(duration / self.period_s) + 1) * self.period_s / duration
        s = np.clip(t, 0.0, 1.0)
        p = self.position_m[axis] + distance * s**3 * (10 - 15 * s + 6 * s * s)
        v = distance / duration * 30 * s * s * (1 - s) ** 2
        a = distance / duration**2 * 60 * s * (1 - s) * (1 - 2 * s)
        settle = np.full(round(0.1 / self.period_s), 1.0)
        profile = AxisProfile(self.period_s, np.concatenate([p, p[-1] * settle]),
                              np.concatenate([v, 0 * settle]), np.concatenate([a, 0 * settle]), slice(0, 0))
        self.run(profile, axis)


def _excitation_speed(usable_m: float, duration_s: float, ramp_s: float) -> float:
    return min(0.25, 0.8 * usable_m / (duration_s + 2 * ramp_s + 1.0))


def identify_axis(plant: PlantProtocol, config: MachineConfig, axis: int, signal: str,
                  settings: IdentificationSettings = IdentificationSettings(), at_y_m: float | None = None,
                  progress: Callable[[str], None] = lambda message: None) -> AxisIdentification:
    """Identify the model of one axis for `signal` ('acc' or 'current'); see the module doc."""
    return identify_axis_fits(plant, config, axis, signal, ((settings, at_y_m),), at_y_m, progress)[0]


def identify_axis_fits(plant: PlantProtocol, config: MachineConfig, axis: int, signal: str,
                       fits: Sequence[tuple[IdentificationSettings, float | None]], at_y_m: float | None = None,
                       progress: Callable[[str], None] = lambda message: None) -> list[AxisIdentification]:
    """One measurement of the axis (the runs of the module doc, with the first fit's settings), one model per
    (settings, y the model is labelled with) of `fits`. The settings may differ only in FIT_ONLY_FIELDS: e.g. the
    centre model and the schedule's y = 0 model come from the same runs (the runs at y = 0 are the centre's)."""
    settings = fits[0][0]
    fit_only = {name: getattr(settings, name) for name in FIT_ONLY_FIELDS}
    if any(dataclasses.replace(s, **fit_only) != settings for s, _ in fits):
        raise ValueError("fits sharing one measurement may differ only in " + ", ".join(FIT_ONLY_FIELDS))
    if signal not in SIGNALS:
        raise ValueError(f"signal {signal!r} is not one of {SIGNALS}")
    T = config.timing.control_period_s
    standstill = standstill_speed_m_s(config.sensors.scale_resolution_m, T)
    drive = config.plant.drives.axes()[axis]
    mass_kg = config.plant.axis_masses_kg()[axis]
    friction_cap_n = max(f.static_n for f in config.plant.friction.axes())
    low, high = config.travel.bounds()[axis]
    low, high = low + settings.travel_margin_m, high - settings.travel_margin_m
    driver = Driver(plant, T)
    if at_y_m is not None and axis != 1:
        driver.move(1, at_y_m)
    stribeck = None
    a_max = settings.current_fraction * (drive.motor_constant_n_a * drive.current_limit_a - friction_cap_n) / mass_kg
    if signal == "current":
        progress(f"axis {AXES[axis]}: constant-velocity runs for the friction curve")
        stribeck = _friction_runs(driver, axis, low, high, drive.motor_constant_n_a, friction_cap_n,
                                  min(a_max, settings.friction_acceleration_m_s2), settings)
    runs = {}
    for name, duration, seed, sign in (("identification", settings.excitation_s, settings.seed, 1.0),
                                       ("validation", settings.validation_s, None, -1.0)):
        ramp = 0.3
        centre = at_y_m if (axis == 1 and at_y_m is not None) else 0.5 * (low + high)
        half = min(high - centre, centre - low)
        v0 = _excitation_speed(2 * half, duration, ramp)
        step = min(step_height_for(a_max, settings.rise_s), 0.5 * v0 * settings.rise_s / 1.875)
        start = centre - sign * (0.5 * v0 * (duration + ramp + 1.0))
        driver.move(axis, start)
        progress(f"axis {AXES[axis]}: {name} run, v0 = {sign * v0:.3f} m/s, steps {step * 1e3:.3f} mm")
        profile = axis_excitation(T, start, sign * v0, sign * step, settings.rise_s, ramp, 0.3, duration,
                                  settings.dwell_s, seed)
        rows = driver.run(profile, axis)
        ran = rows[profile.excitation]
        runs[name] = axis_record(ran.ends, ran.sensors, axis, signal, stribeck, drive.motor_constant_n_a,
                                 standstill)
    ident, valid = runs["identification"], runs["validation"]
    mousehole = _mousehole_record(driver, config, axis, signal, stribeck, drive.motor_constant_n_a, standstill,
                                  at_y_m)
    moesp = identification_moesp(ident, settings)
    out = []
    for fit_settings, model_y_m in fits:
        model, fits_percent = fit_model(ident, valid, T, signal, fit_settings, progress, moesp)
        extra: dict[str, Any] = {"validation_output_means": valid.y.mean(axis=0).tolist(),
                                 "validation_input_mean": valid.u.mean(axis=0).tolist()}
        if fit_settings.velocity_dc_from_both_runs:
            extra.update(velocity_dc_gain_target=velocity_dc_target(ident, valid).tolist())
        records = dict(runs)
        if mousehole is not None:
            fits_percent["mousehole"] = _mousehole_fit(mousehole, model, fit_settings.block_rows)
            records["mousehole"] = mousehole
            progress("  mousehole fit: " + ", ".join(f"{k} {v:.2f} %" for k, v in fits_percent["mousehole"].items()))
        meta = {**extra, "axis": AXES[axis], "signal": signal, "plant_config_hash": config.identification_hash(),
                "nominal_config_hash": config.config_hash(),
                "at_y_m": model_y_m, "fit_percent": fits_percent,
                "output_means": ident.y.mean(axis=0).tolist(),
                "input_mean": ident.u.mean(axis=0).tolist(),
                "peak_command_acceleration_m_s2": float(a_max)}
        if stribeck is not None:
            meta.update(stribeck=stribeck.as_dict(), motor_constant_n_a=drive.motor_constant_n_a)
        out.append(AxisIdentification(model.with_metadata(**meta), stribeck, fits_percent["validation"], records))
    return out


def _mousehole_record(driver: Driver, config: MachineConfig, axis: int, signal: str, stribeck: StribeckParams | None,
                      motor_constant_n_a: float, standstill_m_s: float, at_y_m: float | None) -> AxisRecord | None:
    """The record of the mousehole at 21 m/min (module doc, step 4) driven on the plant; None for an axis it
    leaves."""
    T, period_ns = config.timing.control_period_s, config.timing.control_period_ns
    path = plan_path(parse_program(mousehole_gcode(21.0), "mousehole.ngc", travel=config.travel), config.path_limits)
    n = int(np.ceil(round((path.duration_s + config.timing.settle_time_s) / T, 9)))
    segments = [setpoint_segment(path, k, period_ns) for k in range(n)]
    if max(abs(s.end.v[axis]) for s in segments) == 0.0:
        return None
    for i, rest in enumerate((0.0, 0.0 if at_y_m is None else at_y_m, 0.0)):
        driver.move(i, rest)
    rows = driver.run_path(segments)
    return axis_record(rows.ends, rows.sensors, axis, signal, stribeck, motor_constant_n_a, standstill_m_s)


def _mousehole_fit(record: AxisRecord, model: StateSpaceModel, burn: int) -> dict[str, float]:
    """NRMSE fit % per output of `model` on the mousehole record."""
    u, y = record.u - record.u.mean(axis=0), record.y - record.y.mean(axis=0)
    return dict(zip(model.output_names, nrmse_fit_percent(y[burn:], model.simulate(u)[burn:]).tolist()))


def _friction_runs(driver: Driver, axis: int, low: float, high: float, motor_constant_n_a: float,
                   friction_cap_n: float, acceleration_m_s2: float, settings: IdentificationSettings,
                   ) -> StribeckParams:
    """Friction forces at `friction_speeds` speeds up to 1 m/s (as far as the travel allows), fitted by Eq. (4).

    Each speed: out-and-back pairs at ±v (each pair ends where it started), together `friction_hold_s` of
    constant velocity per direction, split into as many pairs as the travel needs. The ramps last at least
    `friction_ramp_s` (several periods of the lowest structural mode, so they leave it nearly at rest) and peak
    at most at `acceleration_m_s2`. Per hold, the current and the scale velocity are averaged with a Hann
    window (what still rings of the structure, and the velocity loop's settling, leak far less into a tapered
    mean than into a plain one); F(v) = K_M (ī(+v) − ī(−v)) / 2 at v = (v̄(+v) − v̄(−v)) / 2.
    """
    T, usable = driver.period_s, 0.8 * (high - low)
    v_max = next(v for v in np.linspace(1.0, 1e-3, 1000)
                 if _friction_pass(v, usable, acceleration_m_s2, settings) is not None)
    speeds = np.geomspace(settings.friction_min_speed_m_s, v_max, settings.friction_speeds)
    forces, velocities = [], []
    driver.move(axis, low)
    for v in speeds:
        plan = _friction_pass(v, usable, acceleration_m_s2, settings)
        assert plan is not None
        acceleration, hold, pairs = plan
        sums = np.zeros((2, 3))  # per direction: Σ w i, Σ w v, Σ w
        for _ in range(pairs):
            for d, sign in enumerate((1.0, -1.0)):
                profile = constant_velocity_run(T, driver.position_m[axis], sign * v, acceleration, hold, 0.02)
                held = driver.run(profile, axis)[profile.excitation].sensors
                w = np.hanning(len(held.drive_current_a) + 2)[1:-1]
                sums[d] += (w @ held.drive_current_a[:, axis], w @ held.scale_velocity_m_s[:, axis], w.sum())
        current, velocity = sums[:, 0] / sums[:, 2], sums[:, 1] / sums[:, 2]
        forces.append(motor_constant_n_a * (current[0] - current[1]) / 2)
        velocities.append((velocity[0] - velocity[1]) / 2)
    return fit_stribeck(np.array(velocities), np.array(forces), max_force_n=4 * friction_cap_n,
                        max_speed_m_s=2 * v_max, seed=settings.seed)


def _friction_pass(v: float, usable_m: float, acceleration_m_s2: float, settings: IdentificationSettings,
                   ) -> tuple[float, float, int] | None:
    """(ramp peak acceleration, hold per pass, pairs) for speed v, or None when not even
    `friction_min_pass_s` of hold fits: ramps of t_r = max(1.875 v / a, friction_ramp_s) cover v t_r together."""
    ramp_s = max(1.875 * v / acceleration_m_s2, settings.friction_ramp_s)
    room_s = (usable_m - v * ramp_s) / v
    if room_s < settings.friction_min_pass_s:
        return None
    pairs = int(np.ceil(settings.friction_hold_s / room_s))
    return 1.875 * v / ramp_s, settings.friction_hold_s / pairs, pairs


def identify_sensor_timing(plant: PlantProtocol, config: MachineConfig, axis: int, signal: str,
                           settings: IdentificationSettings = IdentificationSettings(),
                           duration_s: float = 1.0) -> SensorTiming:
    """Delay and bandwidth of the accelerometer (`acc`) or drive current (`current`) on one axis.

    A short excitation of the identification kind (smoothed steps around +v0, at y = 0), fitted by
    compensator_node.sensor_timing.fit_sensor_timing. Reference for the accelerometer: the focal point's acceleration
    from tcp_true (second differences at the physics rate, the external measuring system). For the current:
    the carriage's acceleration from its linear scale (the gain absorbs m/K_M; the timing is the current's
    relative to the carriage motion, current loop and guide reactions included).
    """
    T = config.timing.control_period_s
    drive = config.plant.drives.axes()[axis]
    low, high = config.travel.bounds()[axis]
    low, high = low + settings.travel_margin_m, high - settings.travel_margin_m
    a_max = settings.current_fraction * (drive.motor_constant_n_a * drive.current_limit_a
                                         - max(f.static_n for f in config.plant.friction.axes()))
    a_max /= config.plant.axis_masses_kg()[axis]
    v0 = _excitation_speed(high - low, duration_s, 0.3)
    step = min(step_height_for(a_max, settings.rise_s), 0.5 * v0 * settings.rise_s / 1.875)
    start = 0.5 * (low + high) - 0.5 * v0 * (duration_s + 1.3)
    driver = Driver(plant, T)
    driver.move(axis, start)
    profile = axis_excitation(T, start, v0, step, settings.rise_s, 0.3, 0.3, duration_s, settings.dwell_s,
                              settings.seed)
    rows = driver.run(profile, axis)[profile.excitation]
    sensors, t_s = rows.sensors, rows.t0_ns * 1e-9
    sample_t = t_s[2:]
    if signal == "acc":
        fine_t = (t_s[1:, None] + sensors.tcp_time_s[None, :]).ravel()
        fine_p = sensors.tcp_true_m[1:, :, axis].ravel()
        fine_a = np.diff(fine_p, 2) / config.timing.physics_period_s**2  # central, at fine_t[1:-1]
        measured = sensors.specific_force_m_s2[2:, axis]
    else:  # the carriage's acceleration from its scale (central differences at the control rate)
        fine_t = t_s
        fine_a = np.diff(sensors.scale_position_m[:, axis], 2) / T**2
        measured = sensors.drive_current_a[2:, axis]
    return fit_sensor_timing(fine_t[1:-1], fine_a, sample_t, measured)
