"""The reference plant: rest state, bad commands, config refusals, Y-dependent modes, force budget, condensed vs
3-body ram (the calibrated uncompensated mousehole: test_calibration.py)."""

import math

import numpy as np
import pytest

from hybridpos.config import load_config
from hybridpos.errors import ConfigError, RunFailed
from hybridpos.pva import Pva, PvaSegment
from sim_node.friction import stribeck_force_n
from sim_node.plant import Plant, PlantFault

QUIET = {"sensors": {"noise_enabled": False}}


def _hold(k: int, p: np.ndarray) -> PvaSegment:
    return PvaSegment.hold(k * 1_000_000, 1e-3, p)


def test_machine_at_rest_keeps_the_tcp_at_the_origin() -> None:
    plant = Plant(load_config(overrides=QUIET))
    out = plant.initial_output()
    for k in range(100):
        out = plant.step(_hold(k, np.zeros(3)))
    assert np.abs(out.tcp_true_m).max() < 1e-9
    assert np.abs(out.drive_current_a).max() < 1e-6
    assert out.tcp_true_m.shape == (10, 3)
    np.testing.assert_allclose(out.tcp_time_s, -1e-4 * np.arange(9, -1, -1), atol=1e-15)


def test_nan_command_is_a_plant_fault_naming_the_value() -> None:
    plant = Plant(load_config())
    bad = Pva(np.array([0.0, math.nan, 0.0]), np.zeros(3), np.zeros(3))
    with pytest.raises(PlantFault, match=r"stamped 5000000 ns: y end position is nan \(not finite\)"):
        plant.step(PvaSegment(5_000_000, 1e-3, Pva.rest(np.zeros(3)), bad))
    inf = Pva(np.zeros(3), np.array([0.0, 0.0, math.inf]), np.zeros(3))
    with pytest.raises(PlantFault, match="z start velocity is inf"):
        plant.step(PvaSegment(0, 1e-3, inf, Pva.rest(np.zeros(3))))
    assert issubclass(PlantFault, RunFailed)


def test_out_of_travel_command_is_a_plant_fault_naming_value_and_travel() -> None:
    plant = Plant(load_config())
    with pytest.raises(PlantFault, match=r"x position 1.6 m is outside the travel \[-1.5, 1.5\] m"):
        plant.step(_hold(0, np.array([1.6, 0.0, 0.0])))


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        (
            {"plant": {"y_slide": {"mass_kg": -5.0}}},
            r"'plant.y_slide.mass_kg' = -5.0 is out of range \[0.1, 100000\] kg",
        ),
        (
            {"plant": {"bridge": {"q_min": 0.2}}},
            r"m_B − m_x/Q = -150 kg <= 0 near the supports; allowed: q_min > m_x/m_B = 0.25",
        ),
        (
            {"plant": {"bridge": {"vertical": {"modal_mass_kg": 150.0}}}},
            r"must be below 'plant.bridge.horizontal",
        ),
        (
            {"plant": {"z_slide_model": "three_body"}},
            r"physics_period_s' = 0.0001 is too long for the Z slide thirds "
            r".*allowed: physics_period_s <= 1.5\d*e-06 s",
        ),
        ({"plant": {"guides": {"z_slide_x": {"stiffness_n_m": 5e9}}}}, r"too long for the Y slide along x"),
        ({"travel": {"y_m": [-1.3, 1.0]}}, r"'travel.y_m' = \[-1.3, 1.0\] must lie inside the bridge span"),
    ],
)
def test_inconsistent_plant_config_is_refused_with_the_allowed_range(overrides: dict, message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        load_config(overrides=overrides)


def test_bridge_modes_follow_the_y_slide_at_the_control_rate() -> None:
    config = load_config(overrides=QUIET)
    plant, b = Plant(config), config.plant.bridge
    for k in range(200):  # Y from 0 to 0.8 m in 0.2 s, then hold (smoothstep)
        u0, u1 = min(k / 200, 1.0), min((k + 1) / 200, 1.0)
        pos = [
            Pva(
                np.array([0.0, 0.8 * (3 * u**2 - 2 * u**3), 0.0]),
                np.array([0.0, 0.8 * 6 * (u - u**2) / 0.2, 0.0]),
                np.array([0.0, 0.8 * (6 - 12 * u) / 0.04, 0.0]),
            )
            for u in (u0, u1)
        ]
        plant.step(PvaSegment(k * 1_000_000, 1e-3, pos[0], pos[1]))
    y_start = float(plant.data.qpos[plant.gantry.drive_qpos[1]])  # the scale position Q is set from
    plant.step(_hold(200, np.array([0.0, 0.8, 0.0])))
    assert y_start == pytest.approx(0.8, abs=5e-3)
    q = plant.gantry.q
    assert q == b.q(y_start)
    assert b.q(0.8) == pytest.approx(16 * (2.0 / 2.4) ** 2 * (0.4 / 2.4) ** 2, rel=1e-12)
    masses = plant.model.body_mass[[plant.model.body(n).id for n in ("gantry", "bend_x", "bend_z")]]
    np.testing.assert_allclose(
        masses,
        [
            b.mass_kg - b.horizontal.modal_mass_kg / q,
            (b.horizontal.modal_mass_kg - b.vertical.modal_mass_kg) / q,
            b.vertical.modal_mass_kg / q,
        ],
        rtol=1e-12,
    )
    assert masses.sum() == pytest.approx(b.mass_kg, rel=1e-12)
    stiffness = plant.model.jnt_stiffness[[plant.model.joint(n).id for n in ("bx", "bz")]]
    np.testing.assert_allclose(
        stiffness, [b.horizontal.stiffness_n_m / q, b.vertical.stiffness_n_m / q], rtol=1e-12
    )
    assert b.q(1.0) == b.q_min and b.q(0.0) == 1.0


def test_force_budget_allows_the_paper_cases_at_constant_feed() -> None:
    """r = 2 mm at 21 m/min (61 m/s²) and r = 18 mm at 50 m/min in XY: m a + F_fric(v) within 90 % of K_M I_max."""
    plant = load_config().plant
    for feed_m_min, radius_m in ((21.0, 0.002), (50.0, 0.018)):
        v = feed_m_min / 60.0
        for mass, drive, friction in list(
            zip(plant.axis_masses_kg(), plant.drives.axes(), plant.friction.axes())
        )[:2]:
            needed = mass * v * v / radius_m + float(stribeck_force_n(v, friction))
            assert needed < 0.9 * drive.motor_constant_n_a * drive.current_limit_a


@pytest.mark.slow
def test_condensed_ram_tcp_matches_three_body_ram_on_the_mousehole() -> None:
    """Both at 1 µs (what the 5e9 N·m/rad joints need): the TCPs differ by < 1 µm over the whole run."""
    from compensator_node.strategy import StrategySettings
    from hybridpos import engine
    from hybridpos.calibration import MOUSEHOLE
    from trajectory_node.gcode import load_program

    fine = {"timing": {"physics_period_s": 1e-6}, **QUIET}
    tcps = []
    for model in ("condensed", "three_body"):
        config = load_config(overrides={**fine, "plant": {"z_slide_model": model}})
        result = engine.run(load_program(MOUSEHOLE, travel=config.travel), StrategySettings("none"), config)
        tcps.append(result.recording.tcp_true.points_m)
    assert np.abs(tcps[0] - tcps[1]).max() < 1e-6


def _wobble(cycles: int) -> np.ndarray:
    """End conditions (cycles, 6, 3) of a smooth x-z motion: per cycle [p, v, a at t_k; p, v, a at t_k+1]."""
    t = 1e-3 * np.arange(cycles + 1)
    p = np.column_stack([2e-3 * np.sin(40 * t), np.zeros_like(t), 1e-3 * np.sin(25 * t)])
    v = np.column_stack([80e-3 * np.cos(40 * t), np.zeros_like(t), 25e-3 * np.cos(25 * t)])
    a = np.column_stack([-3.2 * np.sin(40 * t), np.zeros_like(t), -0.625 * np.sin(25 * t)])
    return np.stack([p[:-1], v[:-1], a[:-1], p[1:], v[1:], a[1:]], axis=1)


@pytest.mark.parametrize("overrides", [{}, {"faults": [{"axis": "x", "signal": "linear_scale", "kind": "bias",
                                                        "value": 1e-4, "start_s": 0.1}]}])
def test_run_gives_the_numbers_of_as_many_steps(overrides: dict) -> None:
    """Plant.run (open-loop command sequences) equals `step` per cycle, bit for bit, noise and faults included."""
    config = load_config(overrides=overrides)
    ends, stepped, ran = _wobble(300), Plant(config), Plant(config)
    stepped.initial_output(), ran.initial_output()
    outputs = [stepped.step(PvaSegment(k * 1_000_000, 1e-3, Pva(*e[:3]), Pva(*e[3:]))) for k, e in enumerate(ends)]
    first, rest = ran.run(0, ends[:120]), ran.run(120_000_000, ends[120:])
    for name in ("scale_position_m", "scale_velocity_m_s", "specific_force_m_s2", "drive_current_a", "tcp_true_m"):
        np.testing.assert_array_equal(np.concatenate([getattr(first, name), getattr(rest, name)]),
                                      np.array([getattr(o, name) for o in outputs]), err_msg=name)
    bad = ends[:3].copy()
    bad[2, 3, 0] = 1.6
    with pytest.raises(PlantFault, match=r"stamped 2000000 ns: x position .* is outside the travel"):
        Plant(config).run(0, bad)
