"""Model files: .npz (allow_pickle=False) + YAML metadata tied by a checksum, refused for another period, axis,
signal or plant, when the two files do not belong together, and when the model is not finite or not stable."""

import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml
from scipy.signal import cont2discrete

from compensator_node.model_store import load_axis_model
from compensator_node.statespace import (
    CHECKSUM_KEY,
    ModelFileError,
    StateSpaceModel,
    load_model,
    model_stem,
    save_model,
)
from compensator_node.synthetic import two_mass_drive
from hybridpos.config import load_config
from hybridpos.model_cache import copy_model, unusable_axes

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


def test_an_npz_swapped_with_another_axis_is_refused_naming_both_files(tmp_path: Path) -> None:
    """The swap that ran silently at 1689 µm: axis_x_acc.npz and axis_y_acc.npz exchanged, YAMLs left in place."""
    _, x = _saved(tmp_path)
    y_model = two_mass_drive(spring_n_m=0.6e7).model.with_metadata(axis="y", signal="acc", plant_config_hash=HASH)
    y = save_model(y_model, tmp_path, model_stem("y", "acc"))
    x.rename(tmp_path / "t.npz")
    y.rename(x)
    (tmp_path / "t.npz").rename(y)
    for path, axis in ((x, "x"), (y, "y")):
        with pytest.raises(ModelFileError, match="do not belong together") as info:
            load_model(path, period_s=1e-3, axis=axis, signal="acc", config_hash=HASH)
        assert str(path) in str(info.value) and path.with_suffix(".yaml").name in str(info.value)
        hint = f"identify again (hybridpos identify --signal acc --axis {axis} --model-dir {tmp_path})"
        assert hint in str(info.value)


def test_a_pair_renamed_to_another_axis_fails_the_axis_check(tmp_path: Path) -> None:
    _, x = _saved(tmp_path)
    for suffix in (".npz", ".yaml"):
        x.with_suffix(suffix).rename(tmp_path / f"axis_y_acc{suffix}")
    with pytest.raises(ModelFileError, match="made for axis = 'x', this run needs 'y'"):
        load_model(tmp_path / "axis_y_acc.npz", period_s=1e-3, axis="y", signal="acc", config_hash=HASH)


def test_a_grid_model_renamed_to_another_y_is_refused(tmp_path: Path) -> None:
    save_model(_two_input_model(at_y_m=0.4), tmp_path, model_stem("x", "acc", -0.4))
    save_model(_two_input_model(at_y_m=0.4), tmp_path, model_stem("x", "acc"))
    for at_y_m, said in ((-0.4, "y = -0.4 m"), (None, "y = None m")):
        with pytest.raises(ModelFileError, match=f"made at y = 0.4 m, this file name says {said}"):
            load_axis_model(tmp_path, load_config(), "x", "acc", at_y_m)


@pytest.mark.parametrize(("key", "value"), [("axis", "y"), ("signal", "current"), ("fit_percent", {"lin": 100.0})])
def test_edited_metadata_is_refused(tmp_path: Path, key: str, value: object) -> None:
    _, path = _saved(tmp_path)
    meta_path = path.with_suffix(".yaml")
    meta = yaml.safe_load(meta_path.read_text())
    meta_path.write_text(yaml.safe_dump({**meta, key: value}, sort_keys=False))
    with pytest.raises(ModelFileError, match="checksum mismatch"):
        load_model(path, period_s=1e-3, axis=value if key == "axis" else "x",
                   signal=value if key == "signal" else "acc", config_hash=HASH)


def test_a_model_file_without_checksum_is_refused_saying_to_identify_again(tmp_path: Path) -> None:
    """Files written before the checksum existed: refused (a silent accept would let a swapped pair through)."""
    _, path = _saved(tmp_path)
    meta_path = path.with_suffix(".yaml")
    meta = yaml.safe_load(meta_path.read_text())
    del meta[CHECKSUM_KEY]
    meta_path.write_text(yaml.safe_dump(meta, sort_keys=False))
    with pytest.raises(ModelFileError, match="no checksum tying it to axis_x_acc.npz.*identify again"):
        load_model(path, period_s=1e-3, axis="x", signal="acc", config_hash=HASH)


def _two_input_model(A: np.ndarray | None = None, outputs: tuple[str, ...] = ("lin", "acc", "err"),
                     signal: str = "acc", **meta: object) -> StateSpaceModel:
    """An (a*, v*) → `outputs` model as the Kalman strategies load, for the reference configuration."""
    base = two_mass_drive().model
    config = load_config()
    return StateSpaceModel(base.A if A is None else A, np.hstack([base.B, base.B]), base.C, np.zeros((3, 2)),
                           config.timing.control_period_s, ("a_cmd", "v_cmd"), outputs,
                           {"axis": "x", "signal": signal, "plant_config_hash": config.config_hash(), **meta})


@pytest.mark.parametrize(("A", "message"), [
    (np.where(np.eye(4) > 0, np.nan, two_mass_drive().model.A), "matrix A holds 4 non-finite values"),
    (np.where(np.eye(4) > 0, np.inf, two_mass_drive().model.A), "matrix A holds 4 non-finite values"),
    (two_mass_drive().model.A * 1.5, "unstable model \\(spectral radius of A = "),
    (np.diag([1.0, 0.5, 0.5, 0.5]), "spectral radius of A = 1 >= 1"),
])
def test_a_non_finite_or_unstable_model_is_refused(tmp_path: Path, A: np.ndarray, message: str) -> None:
    path = save_model(_two_input_model(A), tmp_path, model_stem("x", "acc"))
    with pytest.raises(ModelFileError, match=message) as info:
        load_axis_model(tmp_path, load_config(), "x", "acc")
    assert str(path) in str(info.value) and "identify again" in str(info.value)


def test_a_model_whose_outputs_are_another_signals_is_refused(tmp_path: Path) -> None:
    save_model(_two_input_model(outputs=("lin", "cur", "err")), tmp_path, model_stem("x", "acc"))
    with pytest.raises(ModelFileError, match="model outputs are lin, cur, err; a acc model for axis x has lin, acc, "
                                             "err"):
        load_axis_model(tmp_path, load_config(), "x", "acc")
    save_model(_two_input_model(), tmp_path / "ok", model_stem("x", "acc"))
    assert load_axis_model(tmp_path / "ok", load_config(), "x", "acc").order == 4


def test_the_cache_reports_why_a_model_is_unusable(tmp_path: Path) -> None:
    config = load_config()
    for axis, spring_n_m in zip("xyz", (1.2e7, 0.6e7, 0.9e7), strict=True):
        save_model(_two_input_model(two_mass_drive(spring_n_m=spring_n_m).model.A, axis=axis), tmp_path,
                   model_stem(axis, "acc"))
    shutil.copy(tmp_path / "axis_y_acc.npz", tmp_path / "axis_x_acc.npz")
    (tmp_path / "axis_z_acc.yaml").unlink()
    reasons = unusable_axes(config, "acc", tmp_path)
    assert list(reasons) == ["x", "z"]
    assert "do not belong together" in reasons["x"] and "model file not found" in reasons["z"]


def test_a_copied_model_gets_its_new_metadata_and_a_valid_checksum(tmp_path: Path) -> None:
    _, path = _saved(tmp_path)
    copied = copy_model(tmp_path, path.stem, path.stem, tmp_path / "copy", plant_config_hash="ffffffffffffffff")
    loaded = load_model(copied, period_s=1e-3, axis="x", signal="acc", config_hash="ffffffffffffffff")
    np.testing.assert_array_equal(loaded.A, two_mass_drive().model.A)


def test_natural_frequency_and_frequency_response_of_a_discretised_oscillator() -> None:
    """ẍ + 2ζω ẋ + ω² x = ω² u at 40 Hz, ζ = 0.05: pole frequency 40 Hz, |G| = 1/(2ζ) at resonance."""
    w, zeta, T = 2 * np.pi * 40.0, 0.05, 1e-4
    A, B, C, D, _ = cont2discrete((np.array([[0, 1], [-w * w, -2 * zeta * w]]), np.array([[0], [w * w]]),
                                   np.array([[1.0, 0.0]]), np.zeros((1, 1))), T, method="bilinear")
    model = StateSpaceModel(A, B, C, D, T, ("u",), ("x",))
    assert model.natural_frequencies_hz() == pytest.approx([40.0], rel=1e-3)
    assert abs(model.frequency_response(np.array([40.0]))[0, 0, 0]) == pytest.approx(1 / (2 * zeta), rel=2e-3)
    assert abs(model.frequency_response(np.array([0.0]))[0, 0, 0]) == pytest.approx(1.0, rel=1e-12)
