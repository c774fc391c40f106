"""Typed configuration: ros2_ws/config/*.yaml, one loader for the machine file and scenario overrides.

Every value is declared below with its unit in the name and its allowed range (`In`). The classes are frozen
pydantic models in strict mode that refuse unknown keys, wrong types and out-of-range values; cross-field
rules are their model validators. `config_from_dict` turns the first error into one line naming the file,
the key, the value and the allowed range (ConfigError, exit 2). A scenario (DESIGN §7 `--scenario`) is a
partial YAML with the same keys, merged over the machine file and validated by the same code. Three keys are
for scenarios (DESIGN §10; optional, absent = none): `plant_actual` (the simulated machine where it differs
from `plant`), `plant_drift` (linear ramps of plant values) and `faults` (sensor and scanner faults). Only
the machine and its head see them: `node_config` gives the controller side `controller_view()`, and
`config_hash()` (the model cache key) leaves them out.

A validator's message says where with the placeholder `{at}`, replaced by the dotted key of the value it
checked (`plant` or `plant_actual` for the plant's rules).
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import re
import typing
from pathlib import Path
from typing import Annotated, Any, Literal, TypeVar

import yaml
from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_validator,
)
from pydantic_core import PydanticCustomError, core_schema

from hybridpos import contract
from hybridpos.contract import CONTRACT_VERSION, NS_PER_S
from hybridpos.errors import ConfigError

ROOT = Path(__file__).resolve().parent.parent  # ros2_ws/
CONFIG_DIR = ROOT / "config"
PROGRAM_DIR = ROOT / "programs"
DEFAULT_CONFIG = CONFIG_DIR / "reference_machine.yaml"


class StrictModel(BaseModel):
    """Frozen, strict (1 is no bool, "1" no number, inf no value), no unknown keys."""

    model_config = ConfigDict(strict=True, extra="forbid", frozen=True, allow_inf_nan=False)


@dataclasses.dataclass(frozen=True)
class In:
    """Field constraint lo <= value <= hi, with the unit for the message: `Annotated[float, In(0.0, 1.0, "s")]`."""

    lo: float
    hi: float
    unit: str = ""
    lo_open: bool = False  # lo < value


    def __get_pydantic_core_schema__(self, source: Any, handler: Any) -> core_schema.CoreSchema:
        return core_schema.no_info_after_validator_function(self.check, handler(source))

    def check(self, value: float) -> float:
        if not (self.lo < value if self.lo_open else self.lo <= value) or not value <= self.hi:
            raise PydanticCustomError("out_of_range", "out of range", dataclasses.asdict(self))
        return value

    def message(self, key: str, raw: Any) -> str:
        low, unit = f"{'(' if self.lo_open else '['}{self.lo:g}", f" {self.unit}" if self.unit else ""
        return f"'{key}' = {raw!r} is out of range {low}, {self.hi:g}]{unit}"


def _sequence(n: int | None, non_empty: bool = False) -> BeforeValidator:
    """A YAML list (of `n` items, or at least one) read as a tuple."""

    def check(raw: Any) -> Any:
        if not isinstance(raw, list | tuple) or (n is not None and len(raw) != n) or (non_empty and not raw):
            raise PydanticCustomError("sequence", "not a list", {"n": n, "non_empty": non_empty})
        return tuple(raw)

    return BeforeValidator(check)


T = TypeVar("T")
Pair = Annotated[tuple[T, T], _sequence(2)]
Triple = Annotated[tuple[T, T, T], _sequence(3)]
Many = Annotated[tuple[T, ...], _sequence(None)]
Some = Annotated[tuple[T, ...], _sequence(None, non_empty=True)]


class Timing(StrictModel):
    control_period_s: Annotated[float, In(1e-4, 1e-2, "s")]
    physics_period_s: Annotated[float, In(1e-6, 1e-2, "s")]
    scanner_period_s: Annotated[float, In(1e-7, 1e-2, "s")]
    lockstep_timeout_s: Annotated[float, In(0.1, 600.0, "s")]
    startup_timeout_s: Annotated[float, In(1.0, 600.0, "s")]
    settle_time_s: Annotated[float, In(0.0, 10.0, "s")]
    clock_every_cycles: Annotated[int, In(1, 10)]
    mode: Literal["lockstep", "realtime"]
    max_lag_cycles: Annotated[int, In(1, 50)] = 2

    @property
    def control_period_ns(self) -> int:
        return round(self.control_period_s * NS_PER_S)

    @property
    def physics_steps_per_cycle(self) -> int:
        return round(self.control_period_s / self.physics_period_s)

    @property
    def scanner_steps_per_cycle(self) -> int:
        return round(self.control_period_s / self.scanner_period_s)


class Travel(StrictModel):
    x_m: Pair[Annotated[float, In(-10.0, 10.0, "m")]]
    y_m: Pair[Annotated[float, In(-10.0, 10.0, "m")]]
    z_m: Pair[Annotated[float, In(-2.0, 2.0, "m")]]

    def bounds(self) -> tuple[tuple[float, float], ...]:
        return (self.x_m, self.y_m, self.z_m)

class PathLimits(StrictModel):
    """Limits of the hybrid system's TCP path (not of one axis), used by the trajectory planner."""

    max_feed_m_s: Annotated[float, In(1e-3, 10.0, "m/s")]
    cutting_acceleration_m_s2: Annotated[float, In(0.1, 1000.0, "m/s^2")]
    cutting_jerk_m_s3: Annotated[float, In(1.0, 1e6, "m/s^3")]
    rapid_velocity_m_s: Annotated[float, In(1e-3, 10.0, "m/s")]
    rapid_acceleration_m_s2: Annotated[float, In(0.1, 1000.0, "m/s^2")]
    rapid_jerk_m_s3: Annotated[float, In(1.0, 1e6, "m/s^3")]
    centripetal_acceleration_m_s2: Annotated[float, In(0.1, 1e4, "m/s^2")]  # v²/r on arcs; above it F is reduced


class ScannerConfig(StrictModel):
    """The galvo scanner head (DESIGN §4, §6): deflection x, y and focus shift z within ±field_half_width_m.

    `ideal` (the paper): massless and infinitely fast, the deflection is the command. `dynamic`: per axis
    ẍ + 2ζω ẋ + ω² x = ω² u(t − τ), ω = 2π natural_frequency_hz, ζ = damping_ratio, τ = delay_s, u the command
    clamped to the field (scanner_node.scanner); its constant-velocity lag (tracking error) is τ + 2ζ/ω.
    """

    field_half_width_m: Triple[Annotated[float, In(0.0, 0.5, "m")]]
    mode: Literal["ideal", "dynamic"]
    natural_frequency_hz: Triple[Annotated[float, In(1.0, 1e5, "Hz")]]
    damping_ratio: Triple[Annotated[float, In(0.05, 5.0)]]
    delay_s: Annotated[float, In(0.0, 0.01, "s")]

    def tracking_error_s(self) -> tuple[float, float, float]:
        """The dynamic scanner's lag at constant velocity per axis, τ + 2ζ/ω (SCANLAB's "tracking error")."""
        return tuple(self.delay_s + 2.0 * z / (2.0 * math.pi * f)  # type: ignore[return-value]
                     for f, z in zip(self.natural_frequency_hz, self.damping_ratio))


class Guide(StrictModel):
    """One guide compliance: a spring-damper normal to the guiding direction (the paper's c_gy, c_yx, ...)."""

    stiffness_n_m: Annotated[float, In(1e4, 1e11, "N/m")]
    damping_n_s_m: Annotated[float, In(0.0, 1e7, "N s/m")]


class Guides(StrictModel):
    """Guide compliances: first letter the body (g gantry, y Y slide, z Z slide), second the direction."""

    gantry_y: Guide
    gantry_z: Guide
    y_slide_x: Guide
    y_slide_z: Guide
    z_slide_x: Guide
    z_slide_y: Guide


class BendingMode(StrictModel):
    """A first bending mode of the bridge at the centre (FE): c0 = m0 (2π f0)², damping constant."""

    frequency_hz: Annotated[float, In(0.5, 1000.0, "Hz")]
    modal_mass_kg: Annotated[float, In(0.1, 1e5, "kg")]
    damping_n_s_m: Annotated[float, In(0.0, 1e7, "N s/m")]

    @property
    def stiffness_n_m(self) -> float:
        return self.modal_mass_kg * (2.0 * math.pi * self.frequency_hz) ** 2


class Bridge(StrictModel):
    """The bridge (gantry) on the X guides, with its first horizontal (x) and vertical (z) bending modes.

    Q(a) = 16 (a/L)² (1 − a/L)², clamped to [q_min, 1], a = y + L/2 the Y slide's position from a support;
    c(a) = c0/Q(a), m(a) = m0/Q(a). Bodies: main m1 = m_B − m_x(a), x-mode body m_x(a) − m_z(a), z-mode
    body m_z(a) (the Y slide's base), so the x mode carries m_x(a) and the z mode m_z(a) and Σ = m_B.
    """

    mass_kg: Annotated[float, In(1.0, 1e5, "kg")]
    span_m: Annotated[float, In(0.1, 50.0, "m")]
    q_min: Annotated[float, In(0.01, 1.0)]
    horizontal: BendingMode
    vertical: BendingMode

    def q(self, y_m: float) -> float:
        """Q(a) at Y slide position y (a = y + L/2), clamped to [q_min, 1]."""
        u = min(max(y_m / self.span_m + 0.5, 0.0), 1.0)
        return min(max(16.0 * u * u * (1.0 - u) ** 2, self.q_min), 1.0)


class Slide(StrictModel):
    """A rigid slide (the Y slide: carriage, Z guides and Z motor)."""

    mass_kg: Annotated[float, In(0.1, 1e5, "kg")]


class ZSlide(StrictModel):
    """The Z slide (ram) with the scanner head at its lower end and the focal point below it.

    Verification model: 3 equal rigid bodies (length/3 each) joined by rotational springs about x and y.
    """

    mass_kg: Annotated[float, In(0.1, 1e5, "kg")]
    length_m: Annotated[float, In(0.05, 5.0, "m")]
    width_m: Annotated[float, In(0.01, 2.0, "m")]
    focal_distance_m: Annotated[float, In(0.0, 2.0, "m")]
    joint_stiffness_n_m_rad: Annotated[float, In(1e3, 1e12, "N m/rad")]
    joint_damping_n_m_s_rad: Annotated[float, In(0.0, 1e8, "N m s/rad")]

    def segment_inertia_kg_m2(self) -> float:
        """Inertia of one third about its centre (axis normal to the ram): m/3 ((l/3)² + w²)/12."""
        m, length, w = self.mass_kg / 3.0, self.length_m / 3.0, self.width_m
        return m * (length * length + w * w) / 12.0


class Friction(StrictModel):
    """Stribeck guide friction, the paper's Eq. (4).

    F = sign(v) (F_k + (F_S − F_k) e^(−(|v|/v_St)^δ) + σ|v|)
    """

    static_n: Annotated[float, In(0.0, 1e5, "N")]
    kinetic_n: Annotated[float, In(0.0, 1e5, "N")]
    stribeck_velocity_m_s: Annotated[float, In(1e-4, 10.0, "m/s")]
    form_factor: Annotated[float, In(0.1, 10.0)]
    viscous_n_s_m: Annotated[float, In(0.0, 1e6, "N s/m")]

class AxisDrive(StrictModel):
    """Cascade drive of one axis: position P, velocity PI, current loop (first order), K_M, current limit.

    i_ref = clip((K_vp (k_vff v* + K_v (p* − p) − v) + I + k_aff m a*) / K_M, ±I_max), İ = K_vp/T_n (…),
    di/dt = 2π f_i (i_ref − i), F = K_M i; m is the axis' rigid moving mass.
    """

    position_gain_1_s: Annotated[float, In(0.0, 1e4, "1/s")]
    velocity_gain_n_s_m: Annotated[float, In(0.0, 1e8, "N s/m")]
    integral_time_s: Annotated[float, In(1e-4, 100.0, "s")]
    current_bandwidth_hz: Annotated[float, In(10.0, 1e5, "Hz")]
    motor_constant_n_a: Annotated[float, In(1e-3, 1e4, "N/A")]
    current_limit_a: Annotated[float, In(1e-3, 1e5, "A")]
    velocity_feedforward: Annotated[float, In(0.0, 1.0)]
    acceleration_feedforward: Annotated[float, In(0.0, 1.0)]


class Drives(StrictModel):
    x: AxisDrive
    y: AxisDrive
    z: AxisDrive

    def axes(self) -> tuple[AxisDrive, AxisDrive, AxisDrive]:
        return (self.x, self.y, self.z)


class AxisFriction(StrictModel):
    x: Friction
    y: Friction
    z: Friction

    def axes(self) -> tuple[Friction, Friction, Friction]:
        return (self.x, self.y, self.z)


class PlantConfig(StrictModel):
    """The reference machine (DESIGN §6): compliant gantry, Y-dependent bridge modes, cascade drives."""

    structure: Literal["flexible", "rigid"]
    z_slide_model: Literal["condensed", "three_body"]
    max_mode_step: Annotated[float, In(0.05, 2.0, "rad")]
    bridge: Bridge
    y_slide: Slide
    z_slide: ZSlide
    guides: Guides
    drives: Drives
    friction: AxisFriction

    def axis_masses_kg(self) -> tuple[float, float, float]:
        """Rigid moving mass of each axis (the drives' feed-forward mass): X all, Y both slides, Z the ram."""
        ms = self.y_slide.mass_kg + self.z_slide.mass_kg
        return (self.bridge.mass_kg + ms, ms, self.z_slide.mass_kg)

    def stiffness_bounds(self, q: float) -> list[tuple[str, float]]:
        """(what, ω bound in rad/s) for every body and drive loop at bending factor Q = q.

        Gershgorin on M⁻¹K in absolute coordinates: each mode's ω² <= max over bodies of 2 Σ k / m (springs
        at the body along one axis), with the drives free (locking them cannot raise the highest mode). The
        Z slide's thirds add 2·2 c_φ / I per hinge pair; a drive's velocity loop adds K_vp / m (explicit).
        """
        b, g, zs = self.bridge, self.guides, self.z_slide
        my, mz = self.y_slide.mass_kg, zs.mass_kg
        mxq, mzq = b.horizontal.modal_mass_kg / q, b.vertical.modal_mass_kg / q
        cxq, czq = b.horizontal.stiffness_n_m / q, b.vertical.stiffness_n_m / q
        m1 = b.mass_kg - mxq
        gy, gz = g.gantry_y.stiffness_n_m, g.gantry_z.stiffness_n_m
        yx, yz = g.y_slide_x.stiffness_n_m, g.y_slide_z.stiffness_n_m
        zx, zy = g.z_slide_x.stiffness_n_m, g.z_slide_y.stiffness_n_m
        out: list[tuple[str, float]] = []
        if self.structure == "flexible":
            nodes = [("bridge main body along x (bridge.horizontal)", cxq, m1),
                     ("bridge x-mode body (bridge.horizontal, guides.y_slide_x)", cxq + yx, mxq),
                     ("Y slide along x (guides.y_slide_x, guides.z_slide_x)", yx + zx, my),
                     ("Z slide along x (guides.z_slide_x)", zx, mz),
                     ("bridge along y (guides.gantry_y)", gy, b.mass_kg),
                     ("Y slide along y (guides.z_slide_y)", zy, my),
                     ("Z slide along y (guides.z_slide_y)", zy, mz),
                     ("bridge along z (guides.gantry_z, bridge.vertical)", gz + czq, b.mass_kg - mzq),
                     ("bridge z-mode body (bridge.vertical, guides.y_slide_z)", czq + yz, mzq),
                     ("Y slide along z (guides.y_slide_z)", yz, my)]
            out += [(name, math.sqrt(2.0 * k / m)) for name, k, m in nodes]
            if self.z_slide_model == "three_body":
                out.append(("Z slide thirds (z_slide.joint_stiffness_n_m_rad)",
                            math.sqrt(4.0 * zs.joint_stiffness_n_m_rad / zs.segment_inertia_kg_m2())))
        drive_masses = (m1, my, mz) if self.structure == "flexible" else self.axis_masses_kg()
        for name, d, m in zip("xyz", self.drives.axes(), drive_masses):
            out.append((f"drives.{name}.velocity_gain_n_s_m", d.velocity_gain_n_s_m / m))
        return out


class Sensors(StrictModel):
    """Linear scales, accelerometer at the scanner head, drive current (seeded noise, switchable)."""

    noise_enabled: bool
    seed: Annotated[int, In(0, 2**31 - 1)]
    scale_resolution_m: Annotated[float, In(0.0, 1e-3, "m")]
    scale_noise_std_m: Annotated[float, In(0.0, 1e-3, "m")]
    accelerometer_noise_density_m_s2_rthz: Annotated[float, In(0.0, 1.0, "m/s^2/sqrt(Hz)")]
    accelerometer_bandwidth_hz: Annotated[float, In(1.0, 1e5, "Hz")]
    accelerometer_bias_m_s2: Triple[Annotated[float, In(-10.0, 10.0, "m/s^2")]]
    accelerometer_resolution_m_s2: Annotated[float, In(0.0, 1.0, "m/s^2")]
    current_noise_std_a: Annotated[float, In(0.0, 100.0, "A")]
    current_resolution_a: Annotated[float, In(0.0, 10.0, "A")]


FaultSignal = Literal["linear_scale", "accelerometer", "drive_current", "scanner"]
FaultKind = Literal["nan", "stuck", "bias", "drift", "spike", "gain", "delay"]
FAULT_SIGNALS, FAULT_KINDS = typing.get_args(FaultSignal), typing.get_args(FaultKind)
VALUED_FAULT_KINDS = ("bias", "drift", "spike", "gain", "delay")  # the kinds that need a `value`
FAULT_DELAY = In(0.0, 1.0, "s")
SCENARIO_KEYS = ("plant_actual", "plant_drift", "faults")
MACHINE_NODES = (contract.SIM, contract.SCANNER)  # the nodes that are the machine: they see SCENARIO_KEYS
Seconds = Annotated[float, In(0.0, math.inf, "s")]


class PlantDrift(StrictModel):
    """A linear ramp of one plant value (DESIGN §10): `key` (dotted below plant:) moves from its actual value
    at `from_s` to `to` at `to_s`."""

    key: str
    to: float
    from_s: Seconds
    to_s: Seconds

    @field_validator("key")
    @classmethod
    def _numeric_key(cls, key: str) -> str:
        if _plant_range(key) is None:
            raise ValueError(f"'{{at}}' = {key!r} is not a numeric key below plant: "
                             "(e.g. bridge.horizontal.frequency_hz)")
        return key

    @field_validator("to")
    @classmethod
    def _in_range_of_key(cls, to: float, info: ValidationInfo) -> float:
        limits = _plant_range(info.data.get("key", ""))
        return to if limits is None else limits.check(to)

    @model_validator(mode="after")
    def _check_order(self) -> PlantDrift:
        if not self.from_s < self.to_s:
            raise ValueError(f"'{{at}}.from_s' = {self.from_s!r} must be below '{{at}}.to_s' = {self.to_s!r}")
        return self


class Fault(StrictModel):
    """An injected fault (DESIGN §10) of one sensor signal (or the scanner) of one axis, from `start_s` for
    `duration_s` (None: to the end). `value` (SI) is None for nan and stuck; a delay is a whole number of
    control periods (a sensor reports once per cycle) up to FAULT_DELAY.hi."""

    signal: FaultSignal
    axis: Literal["x", "y", "z"]
    kind: FaultKind
    value: float | None = None
    start_s: Seconds
    duration_s: Seconds | None = None

    @model_validator(mode="after")
    def _check_kind(self) -> Fault:
        kind = self.kind
        if self.signal == "scanner" and kind != "stuck":
            raise ValueError(f"'{{at}}.kind' = {kind!r}: a scanner fault is 'stuck' (the galvo stays where it is); "
                             "the other kinds are for linear_scale, accelerometer, drive_current")
        if kind in VALUED_FAULT_KINDS and self.value is None:
            raise ValueError(f"missing key '{{at}}.value' (a {kind} fault needs one, SI units)")
        if kind not in VALUED_FAULT_KINDS and self.value is not None:
            raise ValueError(f"'{{at}}.value' = {self.value!r}: a {kind} fault takes no value")
        if kind == "delay" and not FAULT_DELAY.lo <= self.value <= FAULT_DELAY.hi:  # type: ignore[operator]
            raise ValueError(FAULT_DELAY.message("{at}.value", self.value))
        if kind == "spike" and self.duration_s is not None:
            raise ValueError("'{at}.duration_s': a spike is one sample (at start_s), it has no duration")
        if self.duration_s == 0.0:
            raise ValueError("'{at}.duration_s' = 0.0 must be > 0 s (leave it out for a fault to the end)")
        return self


class Kerf(StrictModel):
    """The tool table of kerf (cutter radius) compensation: G41/G42 D n offsets the path by half of
    kerf_width_m[n − 1] (D0 or no D: no offset); G41.1/G42.1 D give the width in the program instead."""

    kerf_width_m: Many[Annotated[float, In(0.0, 0.05, "m")]] = ()


class MachineConfig(StrictModel):
    contract_version: Annotated[int, In(1, 1_000_000)]
    timing: Timing
    travel: Travel
    path_limits: PathLimits
    scanner: ScannerConfig
    plant: PlantConfig
    sensors: Sensors
    kerf: Kerf = Kerf()  # absent in older configs and bags
    plant_actual: PlantConfig | None = None  # the simulated machine, where it differs from `plant`
    plant_drift: Many[PlantDrift] = ()
    faults: Many[Fault] = ()

    @model_validator(mode="before")
    @classmethod
    def _merge_actual(cls, data: Any) -> Any:
        """`plant_actual` is read as `plant` with the scenario's values merged over it (None if none differs)."""
        actual, plant = (data.get("plant_actual"), data.get("plant")) if isinstance(data, dict) else (None, None)
        if isinstance(actual, dict) and isinstance(plant, dict):
            merged = merge(plant, actual)
            data = {**data, "plant_actual": None if merged == plant else merged}
        return data

    @model_validator(mode="after")
    def _check_machine(self) -> MachineConfig:
        """The cross-field rules: contract version, periods on the control grid, travel around the origin; for
        the nominal, the actual and the drifting plant `_check_plant`; drift ramps of one key apart; fault
        delays on the control grid."""
        t = self.timing
        if self.contract_version != CONTRACT_VERSION:
            raise ValueError(f"contract_version {self.contract_version} does not match this software's contract "
                             f"version {CONTRACT_VERSION}")
        if abs(t.control_period_s * NS_PER_S - t.control_period_ns) > 1e-6:
            raise ValueError(f"'timing.control_period_s' = {t.control_period_s} is not a whole number of nanoseconds")
        for name in ("physics_period_s", "scanner_period_s"):
            fine = getattr(t, name)
            if fine > t.control_period_s or not _divides(fine, t.control_period_s):
                raise ValueError(f"'timing.{name}' = {fine} must divide 'timing.control_period_s' = "
                                 f"{t.control_period_s} exactly")
        for axis, (lo, hi) in zip("xyz", self.travel.bounds()):
            if not lo < 0.0 < hi:
                raise ValueError(f"'travel.{axis}_m' = [{lo}, {hi}] must contain the origin (0) with lower < upper")
        _check_plant(self.plant, self, "plant")
        if self.plant_actual is not None:
            _check_plant(self.plant_actual, self, "plant_actual")
        for i, d in enumerate(self.plant_drift):
            for e in self.plant_drift[:i]:
                if e.key == d.key and e.from_s < d.to_s and d.from_s < e.to_s:
                    raise ValueError(f"'plant_drift[{i}]' ramps '{d.key}' over [{d.from_s:g}, {d.to_s:g}] s, "
                                     f"overlapping an earlier ramp over [{e.from_s:g}, {e.to_s:g}] s")
        for t_s in sorted({t for d in self.plant_drift for t in (d.from_s, d.to_s)}):
            try:
                _check_plant(self.plant_at(t_s), self, "plant")
            except ValueError as exc:
                raise ValueError(f"under 'plant_drift' at t = {t_s:g} s: {exc}") from None
        for i, f in enumerate(self.faults):
            periods = (f.value or 0.0) / t.control_period_s
            if f.kind == "delay" and abs(periods - round(periods)) > 1e-9:
                raise ValueError(f"'faults[{i}].value' = {f.value!r} must be a whole number of control periods "
                                 f"({t.control_period_s:g} s): a sensor reports once per cycle")
        return self

    def to_dict(self) -> dict[str, Any]:
        """Plain data; the scenario keys only where set, `plant_actual` as the values that differ from `plant`."""
        out = self.model_dump(mode="json", exclude_none=False)
        if self.plant_actual is not None:
            out["plant_actual"] = _difference(out["plant_actual"], out["plant"])
        out["faults"] = [{k: v for k, v in f.items() if v is not None} for f in out["faults"]]
        return {k: v for k, v in out.items() if k not in SCENARIO_KEYS or v}

    def to_yaml(self) -> str:
        return yaml.safe_dump(self.to_dict(), sort_keys=False)

    def _hash(self, *left_out: str) -> str:
        kept = {k: v for k, v in self.to_dict().items() if k not in left_out}
        return hashlib.sha256(yaml.safe_dump(kept, sort_keys=False).encode()).hexdigest()[:16]

    def config_hash(self) -> str:
        """A short hash of the nominal configuration without its `scanner` and `kerf` sections (models and caches
        are keyed by it): neither acts on the plant or the sensors, so the identified models serve every scanner
        mode and field and every kerf table. The scenario keys are left out too: the controller never sees them."""
        return self._hash("scanner", "kerf", *SCENARIO_KEYS)

    def identification_hash(self) -> str:
        """The key of models identified on this configuration's simulated machine: `config_hash()` of the
        nominal machine, a hash of nominal + variation (and faults) when the scenario keys are set."""
        return self._hash("scanner", "kerf")

    def controller_view(self) -> MachineConfig:
        """What the controller side (trajectory_node, compensator_node) is given: the nominal machine."""
        return self.model_copy(update={"plant_actual": None, "plant_drift": (), "faults": ()})

    def actual_plant(self) -> PlantConfig:
        """The simulated machine at t = 0: `plant` with `plant_actual` merged."""
        return self.plant if self.plant_actual is None else self.plant_actual

    def plant_drift_value(self, key: str, t_s: float) -> float:
        """Plant value `key` (dotted below plant:) at time t under `plant_drift`: the actual value, moved
        linearly to each ramp's `to` over [from_s, to_s] (the ramps of one key do not overlap)."""
        value = float(_leaf(self.actual_plant(), key))
        for ramp in sorted((d for d in self.plant_drift if d.key == key), key=lambda d: d.from_s):
            if t_s <= ramp.from_s:
                break
            value += (ramp.to - value) * min((t_s - ramp.from_s) / (ramp.to_s - ramp.from_s), 1.0)
        return value

    def plant_at(self, t_s: float) -> PlantConfig:
        """The simulated machine at time t: `actual_plant()` with every drifting key at its value at t."""
        plant = self.actual_plant()
        for key in dict.fromkeys(d.key for d in self.plant_drift):
            plant = _with_leaf(plant, key, self.plant_drift_value(key, t_s))
        return plant


def node_config(config: MachineConfig, node: str) -> MachineConfig:
    """The configuration `node` is given (DESIGN §10): the machine (sim_node) and its head (scanner_node) get
    all of it, the controller side (trajectory_node, compensator_node) `controller_view()`."""
    return config if node in MACHINE_NODES else config.controller_view()


def _difference(actual: dict[str, Any], nominal: dict[str, Any]) -> dict[str, Any]:
    """The entries of `actual` whose values differ from `nominal`, nested."""
    out = {}
    for key, value in actual.items():
        sub = _difference(value, nominal[key]) if isinstance(value, dict) else value
        if sub != nominal[key] and sub != {}:
            out[key] = sub
    return out


def _leaf(obj: Any, dotted: str) -> Any:
    for part in dotted.split("."):
        obj = getattr(obj, part)
    return obj


def _with_leaf(model: Any, dotted: str, value: Any) -> Any:
    head, _, rest = dotted.partition(".")
    return model.model_copy(update={head: _with_leaf(getattr(model, head), rest, value) if rest else value})


def nested(dotted: str, value: Any) -> dict[str, Any]:
    """{'a': {'b': value}} for 'a.b'."""
    head, _, rest = dotted.partition(".")
    return {head: nested(rest, value) if rest else value}


def _plant_range(key: str) -> In | None:
    """The range of the number `key` names (dotted below plant:), None if it names none."""
    model: Any = PlantConfig
    for part in key.split("."):
        fields = model.model_fields if isinstance(model, type) and issubclass(model, BaseModel) else {}
        if part not in fields:
            return None
        info = fields[part]
        model = info.annotation
    return next((m for m in info.metadata if isinstance(m, In)), None) if model is float else None


def _divides(fine_s: float, coarse_s: float) -> bool:
    fine_ns, coarse_ns = fine_s * NS_PER_S, coarse_s * NS_PER_S
    if abs(fine_ns - round(fine_ns)) > 1e-6 * max(1.0, fine_ns):
        return abs(coarse_s / fine_s - round(coarse_s / fine_s)) < 1e-9
    return round(coarse_ns) % round(fine_ns) == 0 if round(fine_ns) > 0 else False


def _check_plant(plant: PlantConfig, config: MachineConfig, key: str) -> None:
    """`plant` (at `key`): positive body masses at every Y position, static >= kinetic friction, the Y travel
    inside the bridge span, and a physics period short enough for the stiffest element."""
    b = plant.bridge
    mx, mz = b.horizontal.modal_mass_kg, b.vertical.modal_mass_kg
    if plant.structure == "flexible" and not mz < mx:
        raise ValueError(f"'{key}.bridge.vertical.modal_mass_kg' = {mz:g} must be below "
                         f"'{key}.bridge.horizontal.modal_mass_kg' = {mx:g} (x-mode body m_x(a) − m_z(a) > 0)")
    if plant.structure == "flexible" and not mx / b.q_min < b.mass_kg:
        raise ValueError(f"'{key}.bridge.q_min' = {b.q_min:g} makes the bridge main body m_B − m_x/Q = "
                         f"{b.mass_kg - mx / b.q_min:g} kg <= 0 near the supports; allowed: q_min > m_x/m_B = "
                         f"{mx / b.mass_kg:.4g} (or a larger '{key}.bridge.mass_kg')")
    for axis, fr in zip("xyz", plant.friction.axes()):
        if fr.kinetic_n > fr.static_n:
            raise ValueError(f"'{key}.friction.{axis}.kinetic_n' = {fr.kinetic_n:g} must not exceed 'static_n' = "
                             f"{fr.static_n:g}")
    y0, y1 = config.travel.y_m
    if not (-b.span_m / 2.0 < y0 and y1 < b.span_m / 2.0):
        raise ValueError(f"'travel.y_m' = {list(config.travel.y_m)} must lie inside the bridge span "
                         f"(-{b.span_m / 2.0:g}, {b.span_m / 2.0:g}) m of '{key}.bridge.span_m'")
    dt, limit = config.timing.physics_period_s, plant.max_mode_step
    for q in (b.q_min, 1.0):
        for name, omega in plant.stiffness_bounds(q):
            if omega * dt > limit:
                raise ValueError(
                    f"'timing.physics_period_s' = {dt:g} is too long for the {name} "
                    f"(ω ≈ {omega:.4g} rad/s, {omega / (2 * math.pi):.4g} Hz at Q = {q:g}); allowed: "
                    f"physics_period_s <= {limit / omega:.3g} s ({key}.max_mode_step = {limit:g} rad per step)")


# --- loading ------------------------------------------------------------------------------------


def load_config(path: str | Path = DEFAULT_CONFIG, *, overrides: dict[str, Any] | None = None,
                overrides_source: str = "overrides") -> MachineConfig:
    """Load and validate a machine configuration; `overrides` (a scenario) is merged over it first."""
    path = Path(path)
    data = read_yaml_mapping(path)
    if overrides:
        return config_from_dict(merge(data, overrides), f"{path} + {overrides_source}")
    return config_from_dict(data, str(path))


def load_scenario(path: str | Path, base: str | Path = DEFAULT_CONFIG) -> MachineConfig:
    """The machine file with the scenario file's overrides merged over it."""
    return load_config(base, overrides=read_yaml_mapping(Path(path)), overrides_source=str(path))


class _YamlLoader(yaml.SafeLoader):
    """SafeLoader that also reads exponent floats without a sign or dot (`2.1e7`, `1e-4`) as numbers."""


_YamlLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)(?:[eE][-+]?[0-9]+)?$|^[-+]?\.(?:inf|Inf|INF)$"
               r"|^\.(?:nan|NaN|NAN)$"),
    list("-+0123456789."),
)


def parse_yaml(text: str) -> Any:
    return yaml.load(text, Loader=_YamlLoader)


def read_yaml_mapping(path: Path) -> dict[str, Any]:
    try:
        text = path.read_text()
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read configuration ({exc.strerror})") from None
    try:
        data = parse_yaml(text)
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML: {exc}") from None
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a mapping of configuration keys at top level")
    return data


def config_from_dict(data: dict[str, Any], source: str = "<config>") -> MachineConfig:
    try:
        return MachineConfig.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(f"{source}: {validation_message(exc)}") from None


def merge(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    """`over` merged into `base`, mappings key by key (a scenario over a machine file)."""
    out = dict(base)
    for key, value in over.items():
        out[key] = merge(out[key], value) if isinstance(value, dict) and isinstance(out.get(key), dict) else value
    return out


_MUST = {"bool_type": "must be true or false", "int_type": "must be an integer", "float_type": "must be a number",
         "string_type": "must be a string", "model_type": "must be a mapping", "dict_type": "must be a mapping",
         "list_type": "must be a list"}


def validation_message(exc: ValidationError, root: str = "") -> str:
    """The first error of `exc` as one line: the dotted key (below `root`), the value, what is allowed.

    An unknown key comes first: a misspelt key also leaves the right one missing."""
    error = min(exc.errors(), key=lambda e: e["type"] != "extra_forbidden")
    loc, raw, kind, ctx = error["loc"], error["input"], error["type"], error.get("ctx", {})
    key = root
    for part in loc:
        key += f"[{part}]" if isinstance(part, int) else f".{part}" if key else str(part)
    if kind == "extra_forbidden":
        return f"unknown key '{key}' (allowed: {', '.join(_model_at(exc.title, loc[:-1]).model_fields)})"
    if kind == "missing":
        return f"missing key '{key}'"
    if kind == "out_of_range":
        return In(**ctx).message(key, raw)
    if kind == "sequence":
        what = f"a list of {ctx['n']} numbers" if ctx["n"] else "a non-empty list" if ctx["non_empty"] else "a list"
        return f"'{key}' must be {what}, got {raw!r}"
    if kind == "literal_error":  # expected: "'a', 'b' or 'c'"
        choices = ctx["expected"].replace("'", "").replace(" or ", ", ")
        return f"'{key}' = {raw!r} is not one of {choices}"
    if kind == "finite_number":
        return f"'{key}' = {raw!r} is not a finite number"
    if kind == "value_error":
        return str(ctx["error"]).replace("{at}", key)
    return f"'{key or 'top level'}' {_MUST.get(kind, error['msg'].lower())}, got {raw!r}"


def _model_at(title: str, loc: tuple[int | str, ...]) -> type[BaseModel]:
    """The model class at `loc` below the model named `title`."""
    models = StrictModel.__subclasses__()
    model: Any = next(m for m in models if m.__name__ == title)
    for part in loc:
        if isinstance(part, str):
            model = next(a for a in _flatten(model.model_fields[part].annotation) if a in models)
    return model


def _flatten(hint: Any) -> list[Any]:
    return [hint, *(x for a in typing.get_args(hint) for x in _flatten(a))]
