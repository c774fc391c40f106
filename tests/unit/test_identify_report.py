"""`hybridpos identify`'s report: measured and modelled frequency response, fits, warnings below 80 %.

A known discrete system (a 20 Hz mode on the error output, the acceleration and velocity inputs of the real
excitation) stands in for the plant, so the measured response has a known answer.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from scipy.signal import cont2discrete

from compensator_node.excitation import axis_excitation
from compensator_node.identify import OUTPUT_NAMES, AxisIdentification, AxisRecord, fit_percent
from compensator_node.statespace import StateSpaceModel
from hybridpos.identify_report import fit_warnings, frequency_response, write_report
from hybridpos.model_cache import IdentifiedAxis

T = 1e-3
BURN = 40


def mode(frequency_hz: float) -> StateSpaceModel:
    """x'' + 2ζω x' + ω² x = a* + 0.1 v* observed on lin (x), acc (x'') and err (−x), ζ = 0.05."""
    w = 2 * np.pi * frequency_hz
    a = np.array([[0.0, 1.0], [-w * w, -0.1 * w]])
    b = np.array([[0.0, 0.0], [1.0, 0.1]])
    c = np.array([[1.0, 0.0], a[1], [-1.0, 0.0]])
    d = np.vstack([np.zeros(2), b[1], np.zeros(2)])
    ad, bd, cd, dd, _ = cont2discrete((a, b, c, d), T)
    return StateSpaceModel(ad, bd, cd, dd, T, ("a_cmd", "v_cmd"), OUTPUT_NAMES["acc"])


def record(system: StateSpaceModel, seed: int | None, sign: float, rng: np.random.Generator) -> AxisRecord:
    profile = axis_excitation(T, 0.0, sign * 0.25, sign * 1.86e-4, 0.006, 0.3, 0.3, 3.0, (0.02, 0.15), seed)
    k = np.arange(profile.excitation.start, profile.excitation.stop)
    u = np.column_stack([profile.a_m_s2[k + 1], profile.v_m_s[k + 1]])
    y = system.simulate(u - u.mean(axis=0))
    return AxisRecord(u, y + 1e-3 * y.std(axis=0) * rng.normal(size=y.shape))


@pytest.fixture(scope="module")
def runs() -> dict[str, AxisRecord]:
    rng = np.random.default_rng(3)
    truth = mode(20.0)
    return {"identification": record(truth, 1, 1.0, rng), "validation": record(truth, None, -1.0, rng)}


def identified(model: StateSpaceModel, runs: dict[str, AxisRecord], at_y_m: float | None = None) -> IdentifiedAxis:
    fits = fit_percent(model, runs["identification"], runs["validation"], BURN, model.output_names)
    model = model.with_metadata(fit_percent=fits)
    return IdentifiedAxis("x", model.order, fits["validation"], Path("axis_x_acc.npz"), None, "acc", at_y_m,
                          AxisIdentification(model, None, fits["validation"], runs))


def test_the_measured_response_is_the_models_where_the_run_excites_it(runs: dict[str, AxisRecord]) -> None:
    response = frequency_response(mode(20.0), runs["identification"])
    band = (response.frequency_hz >= 5) & (response.frequency_hz <= 100)  # 1 s segments: biased below
    for j, name in enumerate(OUTPUT_NAMES["acc"]):
        good = band & (response.coherence[:, j] > 0.99)
        assert good.sum() > 20, name
        ratio_db = 20 * np.log10(np.abs(response.measured[good, j] / response.modelled[good, j]))
        assert np.max(np.abs(ratio_db)) < 1.0, name
    peak = response.frequency_hz[np.argmax(np.abs(response.measured[:, 2]))]
    assert peak == pytest.approx(20.0, abs=1.5)
    shifted = frequency_response(mode(24.0), runs["identification"])  # a model 20 % off: it parts at the mode
    at_mode = np.argmin(np.abs(response.frequency_hz - 20.0))
    assert abs(20 * np.log10(abs(shifted.measured[at_mode, 2] / shifted.modelled[at_mode, 2]))) > 6.0


def test_a_fit_below_80_percent_warns_with_what_to_do_and_a_good_one_does_not(runs: dict[str, AxisRecord],
                                                                              tmp_path: Path) -> None:
    assert fit_warnings(identified(mode(20.0), runs), tmp_path) == []
    lines = fit_warnings(identified(mode(24.0), runs, at_y_m=-0.8), tmp_path)
    assert lines and all(line.startswith("WARNING: axis x (acc, y = -0.800 m): ") for line in lines)
    validation = next(line for line in lines if ": validation fit below 80 % (" in line)
    assert "err " in validation and "axis_x_acc_y-0.800_runs.png" in validation


def test_write_report_draws_each_model_and_indexes_them(runs: dict[str, AxisRecord], tmp_path: Path) -> None:
    lines = write_report([identified(mode(20.0), runs), identified(mode(24.0), runs, at_y_m=-0.8)], tmp_path)
    for stem in ("axis_x_acc", "axis_x_acc_y-0.800"):
        for kind in ("bode", "runs", "fit"):
            assert (tmp_path / f"{stem}_{kind}.png").stat().st_size > 10_000, (stem, kind)
    index = json.loads((tmp_path / "index.json").read_text())
    assert set(index) == {"axis_x_acc", "axis_x_acc_y-0.800"} and index["axis_x_acc"]["warnings"] == []
    assert index["axis_x_acc_y-0.800"]["warnings"] == lines
    assert index["axis_x_acc"]["natural_frequencies_hz"][0] == pytest.approx(20.0, abs=0.1)
    markdown = (tmp_path / "index.md").read_text()
    assert "| [axis_x_acc](axis_x_acc_bode.png) | 2 |" in markdown and lines[0] in markdown
