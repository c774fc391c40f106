"""Prediction-error refinement (output-error predictor) with scipy.optimize.least_squares."""

import numpy as np
import pytest
from scipy.linalg import expm, logm

from compensator_node.pem import _modal_form, modal_simulate, pem_refine
from compensator_node.statespace import StateSpaceModel
from compensator_node.subspace import nrmse_fit_percent
from compensator_node.synthetic import two_mass_drive

TRUE = two_mass_drive().model


def _data() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(1)
    u = np.repeat(rng.choice([-1e-3, 1e-3], size=600), 10)[:, None]
    y = TRUE.simulate(u)
    return u, y, y + rng.normal(0.0, 1.0, y.shape) * y.std(axis=0) * 0.01


def _detuned(factor: float) -> StateSpaceModel:
    """The true model with every continuous pole scaled by `factor` (frequencies off by factor − 1)."""
    T = TRUE.period_s
    return StateSpaceModel(expm(logm(TRUE.A).real * factor), TRUE.B, TRUE.C, TRUE.D, T,
                           TRUE.input_names, TRUE.output_names)


def test_modal_filter_simulation_equals_state_space_simulation() -> None:
    u, y, _ = _data()
    A, B, C, blocks = _modal_form(TRUE)
    assert blocks == (2, 2)
    assert np.abs(modal_simulate(A, B, C, TRUE.D, blocks, u) - y).max() < 1e-12 * np.abs(y).max()


def test_pem_recovers_frequencies_from_a_start_three_percent_off() -> None:
    u, y_clean, y = _data()
    start = _detuned(1.03)
    refined = pem_refine(start, u, y)
    assert refined.natural_frequencies_hz() == pytest.approx(TRUE.natural_frequencies_hz(), rel=1e-4)
    assert np.all(nrmse_fit_percent(y_clean, start.simulate(u)) < 95.0)
    assert np.all(nrmse_fit_percent(y_clean, refined.simulate(u)) > 99.9)


def test_pem_keeps_names_period_and_metadata() -> None:
    u, _, y = _data()
    refined = pem_refine(TRUE.with_metadata(axis="x"), u, y)
    assert (refined.period_s, refined.input_names, refined.output_names) == (
        TRUE.period_s, TRUE.input_names, TRUE.output_names)
    assert refined.metadata["axis"] == "x" and refined.metadata["modal_blocks"] == [2, 2]


def _two_input_system() -> StateSpaceModel:
    s = two_mass_drive()
    m = s.model
    return StateSpaceModel(m.A, np.column_stack([m.B[:, 0], s.disturbance_b]), m.C,
                           np.column_stack([m.D[:, 0], s.disturbance_d]), m.period_s, ("r", "f"), m.output_names)


def test_pem_with_two_inputs_recovers_frequencies_and_the_second_input_path() -> None:
    # the identification's case: (a*, v*) are two inputs; C is eliminated by least squares (variable projection)
    true = _two_input_system()
    rng = np.random.default_rng(4)
    u = np.column_stack([np.repeat(rng.choice([-1e-3, 1e-3], 500), 10),
                         np.repeat(rng.choice([-200.0, 200.0], 500), 10)])
    y_clean = true.simulate(u)
    y = y_clean + rng.normal(0.0, 1.0, y_clean.shape) * y_clean.std(axis=0) * 0.01
    T = true.period_s
    start = StateSpaceModel(expm(logm(true.A).real * 1.03), true.B, true.C, true.D, T, true.input_names,
                            true.output_names)
    refined = pem_refine(start, u, y)
    assert refined.natural_frequencies_hz() == pytest.approx(true.natural_frequencies_hz(), rel=5e-4)  # 1.3e-4
    only_force = np.column_stack([np.zeros(len(u)), u[:, 1]])
    assert np.all(nrmse_fit_percent(true.simulate(only_force), refined.simulate(only_force)) > 99.5)
    assert np.all(nrmse_fit_percent(y_clean, refined.simulate(u)) > 99.9)
