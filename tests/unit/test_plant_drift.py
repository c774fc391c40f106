"""`plant_drift` in the plant (DESIGN §10): the drifted value acts from the cycle it is reached, as a machine
built on that value would, and the compensator's inputs change only once the machine responds differently."""

from __future__ import annotations

import math

import numpy as np

from compensator_node.strategy import StrategySettings
from hybridpos import engine
from hybridpos.config import PROGRAM_DIR, load_config
from hybridpos.pva import PvaSegment
from sim_node.mjcf import BENDING_JOINTS
from sim_node.plant import Plant

F0 = load_config().plant.bridge.horizontal.frequency_hz
RAMP = {"key": "bridge.horizontal.frequency_hz", "to": 0.97 * F0, "from_s": 0.005, "to_s": 0.015}


def _hold(plant: Plant, cycles: int) -> list[float]:
    """Step the plant at rest; the x bending stiffness in each cycle."""
    T, joint = plant.config.timing.control_period_s, plant.model.joint(BENDING_JOINTS[0]).id
    out = []
    for k in range(cycles):
        plant.step(PvaSegment.hold(round(k * T * 1e9), T, np.zeros(3)))
        out.append(float(plant.model.jnt_stiffness[joint]))
    return out


def test_the_bridge_mode_drifts_linearly_at_the_control_rate() -> None:
    config = load_config(overrides={"plant_drift": [RAMP]})
    m0 = config.plant.bridge.horizontal.modal_mass_kg
    stiffness = _hold(Plant(config), 20)
    for k, c in enumerate(stiffness):
        u = min(max((k * 1e-3 - RAMP["from_s"]) / (RAMP["to_s"] - RAMP["from_s"]), 0.0), 1.0)
        f = F0 + (RAMP["to"] - F0) * u
        assert c == m0 * (2 * math.pi * f) ** 2  # Q = 1 at the bridge centre
    assert stiffness[0] == stiffness[5] and stiffness[15] == stiffness[19] < stiffness[0]


def test_after_the_ramp_the_model_is_that_of_a_machine_built_on_the_final_value() -> None:
    drifting = Plant(load_config(overrides={"plant_drift": [RAMP]}))
    built = Plant(load_config(overrides={"plant_actual": {"bridge": {"horizontal": {"frequency_hz": RAMP["to"]}}}}))
    _hold(drifting, 20), _hold(built, 20)
    for name in drifting.gantry._parameters:
        np.testing.assert_array_equal(getattr(drifting.model, name), getattr(built.model, name), err_msg=name)


def test_drifting_gains_keep_the_drive_state() -> None:
    key = "drives.x.velocity_gain_n_s_m"
    gain = load_config().plant.drives.x.velocity_gain_n_s_m
    plant = Plant(load_config(overrides={"plant_drift": [{"key": key, "to": 1.2 * gain, "from_s": 0.002,
                                                          "to_s": 0.004}]}))
    T = plant.config.timing.control_period_s
    for k in range(3):
        plant.step(PvaSegment.hold(round(k * T * 1e9), T, np.array([1e-4, 0.0, 0.0])))
    before = plant.drives.integral_a
    plant.follow_drift(0.004)
    np.testing.assert_array_equal(plant.drives.integral_a, before)
    assert plant.plant_now.drives.x.velocity_gain_n_s_m == 1.2 * gain


def test_the_compensator_inputs_are_identical_until_the_varied_machine_responds() -> None:
    """Same setpoints throughout; the same sensor frames up to the first cycle in which the varied machine
    responds differently, which is after its first move (at rest at t_0 both read the same)."""
    program, settings = PROGRAM_DIR / "corner_r5.ngc", StrategySettings("frequency_split")
    nominal = engine.run(program, settings, load_config()).recording
    varied = engine.run(program, settings, load_config(overrides={
        "plant_actual": {"bridge": {"horizontal": {"frequency_hz": 22.62}}}})).recording
    np.testing.assert_array_equal(nominal.setpoint.p0, varied.setpoint.p0)
    differs = np.zeros(len(nominal.setpoint.stamps_ns), dtype=bool)
    for series in ("scale_position", "scale_velocity", "specific_force", "drive_current"):
        differs |= (getattr(nominal, series).values != getattr(varied, series).values).any(axis=1)
    first = int(np.argmax(differs))
    assert differs.any() and first >= 1
    true_differs = (nominal.tcp_true.points_m != varied.tcp_true.points_m).any(axis=1)
    assert nominal.tcp_true.times_ns[int(np.argmax(true_differs))] < nominal.scale_position.stamps_ns[first]
