"""Model files: .npz (allow_pickle=False) + YAML metadata, refused for another period, axis, signal or plant."""

from pathlib import Path

import numpy as np
import pytest
from scipy.signal import cont2discrete

from compensator_node.statespace import ModelFileError, StateSpaceModel, load_model, model_stem, save_model
from compensator_node.synthetic import two_mass_drive

HASH = "0123456789abcdef"


def _saved(tmp_path: Path) -> tuple[StateSpaceModel, Path]:
    model = two_mass_drive().model.with_metadata(axis="x", signal="acc", plant_config_hash=HASH,
                                                 fit_percent={"lin": np.float64(99.5)})
    return model, save_model(model, tmp_path, model_stem("x", "acc"))


def test_saved_model_loads_back_bit_identical(tmp_path: Path) -> None:
    model, path = _saved(tmp_path)
    loaded = load_model(path, period_s=1e-3, axis="x", signal="acc", config_hash=HASH)
    for name in "ABCD":
        np.testing.assert_array_equal(getattr(loaded, name), getattr(model, name))
    assert loaded.output_names == ("lin", "acc", "tcp")
    assert loaded.metadata["fit_percent"] == {"lin": 99.5}
    assert path.name == "axis_x_acc.npz" and path.with_suffix(".yaml").is_file()


@pytest.mark.parametrize(("change", "word"), [({"period_s": 5e-4}, "period"), ({"axis": "y"}, "axis"),
                                              ({"signal": "current"}, "signal"),
                                              ({"config_hash": "ffffffffffffffff"}, "plant_config_hash")])
def test_model_for_another_run_is_refused_naming_the_difference(tmp_path: Path, change: dict, word: str) -> None:
    _, path = _saved(tmp_path)
    wanted = {"period_s": 1e-3, "axis": "x", "signal": "acc", "config_hash": HASH, **change}
    with pytest.raises(ModelFileError, match=word) as info:
        load_model(path, **wanted)
    assert str(path) in str(info.value)


def test_missing_model_file_names_the_file(tmp_path: Path) -> None:
    with pytest.raises(ModelFileError, match="axis_z_acc.npz: model file not found"):
        load_model(tmp_path / "axis_z_acc.npz", period_s=1e-3, axis="z", signal="acc", config_hash=HASH)


def test_pickled_arrays_are_refused(tmp_path: Path) -> None:
    _, path = _saved(tmp_path)
    obj = np.empty(1, dtype=object)
    obj[0] = {"not": "a matrix"}
    np.savez(path, A=obj, B=obj, C=obj, D=obj)
    with pytest.raises(ModelFileError, match="cannot read model"):
        load_model(path, period_s=1e-3, axis="x", signal="acc", config_hash=HASH)


def test_natural_frequency_and_frequency_response_of_a_discretised_oscillator() -> None:
    """ẍ + 2ζω ẋ + ω² x = ω² u at 40 Hz, ζ = 0.05: pole frequency 40 Hz, |G| = 1/(2ζ) at resonance."""
    w, zeta, T = 2 * np.pi * 40.0, 0.05, 1e-4
    A, B, C, D, _ = cont2discrete((np.array([[0, 1], [-w * w, -2 * zeta * w]]), np.array([[0], [w * w]]),
                                   np.array([[1.0, 0.0]]), np.zeros((1, 1))), T, method="bilinear")
    model = StateSpaceModel(A, B, C, D, T, ("u",), ("x",))
    assert model.natural_frequencies_hz() == pytest.approx([40.0], rel=1e-3)
    assert abs(model.frequency_response(np.array([40.0]))[0, 0, 0]) == pytest.approx(1 / (2 * zeta), rel=2e-3)
    assert abs(model.frequency_response(np.array([0.0]))[0, 0, 0]) == pytest.approx(1.0, rel=1e-12)
