"""Modal analysis of the linearised MuJoCo gantry vs the separately written lumped mass–spring model."""

import math

import numpy as np
import pytest

from hybridpos.config import load_config
from sim_node.lumped import lumped_frequencies_hz
from sim_node.modal import modes

Y_POSITIONS = (-0.8, 0.0, 0.8)  # 10, 50, 90 % of the Y travel


@pytest.mark.parametrize("y_m", Y_POSITIONS)
def test_mujoco_modes_match_lumped_model(y_m: float) -> None:
    config = load_config()
    mujoco_hz = modes(config.plant, config.timing.physics_period_s, y_m).frequency_hz
    lumped_hz = np.sort(np.concatenate(list(lumped_frequencies_hz(config.plant, y_m).values())))
    assert len(mujoco_hz) == len(lumped_hz) == 8
    np.testing.assert_allclose(mujoco_hz, lumped_hz, rtol=0.02)


def test_mode_directions_match_the_lumped_chains() -> None:
    config = load_config()
    m = modes(config.plant, config.timing.physics_period_s, 0.0)
    lumped = lumped_frequencies_hz(config.plant, 0.0)
    for axis in "xyz":
        assert m.first(axis) == pytest.approx(float(lumped[axis].min()), rel=0.02)


def test_coupled_bridge_mode_moves_with_the_slides_mass_on_c_of_a() -> None:
    """f(a) ≈ (1/2π) √(c0 / (m0 + Q(a) m_slides)) (DESIGN §6); higher near the supports than at the centre."""
    config = load_config()
    b, slides = config.plant.bridge, config.plant.y_slide.mass_kg + config.plant.z_slide.mass_kg
    first_x = {y: modes(config.plant, config.timing.physics_period_s, y).first("x") for y in Y_POSITIONS}
    for y, f in first_x.items():
        expected = math.sqrt(b.horizontal.stiffness_n_m / (b.horizontal.modal_mass_kg + b.q(y) * slides)) / (
            2 * math.pi
        )
        assert f == pytest.approx(expected, rel=0.01)
    assert first_x[0.8] == pytest.approx(first_x[-0.8], rel=1e-9)
    assert first_x[0.8] > 1.15 * first_x[0.0]


def test_loader_bound_covers_the_stiffest_mode() -> None:
    for overrides in ({}, {"plant": {"z_slide_model": "three_body"}, "timing": {"physics_period_s": 1e-6}}):
        config = load_config(overrides=overrides)
        bound = max(w for q in (config.plant.bridge.q_min, 1.0) for _, w in config.plant.stiffness_bounds(q))
        for y in (-1.0, 0.0):
            highest = modes(config.plant, config.timing.physics_period_s, y).frequency_hz.max() * 2 * math.pi
            assert highest <= bound


def test_the_readme_figures_of_the_modes_across_y() -> None:
    """README (`hybridpos machine`): first x mode 17.05 Hz at the bridge centre, 20.70 Hz at y = ±0.8 m (+21 %);
    first z mode 23.6 → 29.7 Hz; to the digits printed there."""
    config = load_config()
    centre, side = (modes(config.plant, config.timing.physics_period_s, y) for y in (0.0, 0.8))
    assert (round(centre.first("x"), 2), round(side.first("x"), 2)) == (17.05, 20.70)
    assert (round(centre.first("z"), 1), round(side.first("z"), 1)) == (23.6, 29.7)
    assert round(100 * (side.first("x") / centre.first("x") - 1)) == 21
