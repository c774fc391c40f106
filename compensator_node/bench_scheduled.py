"""Off-centre accuracy of the fixed and the scheduled Kalman estimators (issue 7), and their residual budget.

Batch engine (hybridpos.engine.run), ideal scanner, sensor noise on with the configured seed; the figure is the
max contour error of DESIGN §9; "uncompensated" is the same run's tcp_true (the axes get the path either way).
Cases, placed at x = 0 and y = −0.8 / +0.8 m (hybridpos.programs): the mousehole at 21 m/min and the r18
corner at 50 m/min. Fixed = `kalman_acc` (models identified at the bridge centre); scheduled =
`kalman_acc_scheduled` (the grid of compensator_node.model_cache.SCHEDULE_Y_M, blended on the measured y).

Ablations (one source removed at a time) for the residual budget:
  noise   sensors.noise_enabled: false (the same models, relabelled for that configuration);
  model   the fixed strategy with the models identified at the row's own y ("exact model");
  both    noise off and exact model: what is left is neither (the estimator's structure, friction, the
          two-point PVA of the scanner command).
Model files are keyed by the configuration hash, so the ablation configurations get copies of the cached
models relabelled for them (`study_model_dir`); only sensor keys may differ from the cached configuration.
"""

from __future__ import annotations

import math
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import yaml
from hybridpos.config import MachineConfig, load_config
from hybridpos.contract import AXES
from hybridpos.engine import run
from hybridpos.programs import corner_gcode, mousehole_gcode
from hybridpos.scoring import score_recording

from compensator_node.model_cache import (
    SCHEDULE_Y_M,
    copy_model,
    identify_timings,
    model_dir_for,
    schedule_timing_path,
)
from compensator_node.statespace import model_stem
from compensator_node.strategies import StrategySettings
from compensator_node.timing import save_timings
from trajectory_node.gcode import Program, parse_program

ROW_Y_M = (-0.8, 0.8)
CASES = {"mousehole 21 m/min": (10.0, 20.0), "r18 corner 50 m/min": (50.0, 150.0)}  # (stretch, required) µm
TIMING_MISMATCH_S = 50e-6


def case_program(case: str, y_m: float, config: MachineConfig) -> Program:
    """The case's program placed at (0, y).

    The corner's rapid from the start (0, 0) to its first point is split into a Y move and an X move: the
    planner ends the 806 mm diagonal rapid 3 nm off its end point, beyond scoring's 1 nm window tolerance."""
    at_mm = (0.0, round(y_m * 1000.0, 6))
    if case.startswith("mousehole"):
        text = mousehole_gcode(21.0, at_mm)
    else:
        text = corner_gcode(18.0, 50.0, at_mm)
        first_rapid = next(line for line in text.splitlines() if line.startswith("G0 "))
        text = text.replace(first_rapid, f"G0 Y{at_mm[1]:g}\n{first_rapid}")
    return parse_program(text, f"{case.split()[0]}_y{y_m:+.2f}.ngc", travel=config.travel)


def max_contour_um(program: Program, settings: StrategySettings, config: MachineConfig) -> tuple[float, float]:
    """(max contour error, max uncompensated error of tcp_true) of one batch run, µm."""
    score = score_recording(run(program, settings, config).recording)
    return score.contour.max_m * 1e6, score.contour_true.max_m * 1e6


def _plant_side(config: MachineConfig) -> dict[str, Any]:
    return {k: v for k, v in config.to_dict().items() if k not in ("sensors", "scanner")}


def study_model_dir(config: MachineConfig, signal: str, directory: Path, source: MachineConfig | None = None,
                    source_dir: Path | None = None, centre_from_y_m: float | None = None) -> Path:
    """Copies of the cached models of `source` (default: the reference config) relabelled for `config`.

    The schedule's grid models and the centre models are copied; `centre_from_y_m` puts the models made at
    that y in place of the centre ones (the fixed strategy with the exact model). Refuses configurations whose
    plant differs (then the models do not describe it)."""
    source = load_config() if source is None else source
    if _plant_side(source) != _plant_side(config):
        raise ValueError("the study configuration changes more than the sensors: identify for it instead")
    src = model_dir_for(source, source_dir)
    directory.mkdir(parents=True, exist_ok=True)
    relabel = {"plant_config_hash": config.config_hash()}
    for axis in AXES:
        for y in SCHEDULE_Y_M:
            copy_model(src, model_stem(axis, signal, y), model_stem(axis, signal, y), directory, **relabel)
        centre = model_stem(axis, signal, centre_from_y_m) if centre_from_y_m is not None else model_stem(axis, signal)
        copy_model(src, centre, model_stem(axis, signal), directory, **relabel)
    timing = schedule_timing_path(src, signal)
    if timing.is_file():
        schedule_timing_path(directory, signal).write_text(timing.read_text())
    return directory


def _settings(strategy: str, model_dir: Path | None, **extra: Any) -> StrategySettings:
    return StrategySettings(strategy=strategy, model_dir="" if model_dir is None else str(model_dir), **extra)


def accuracy_rows_scheduled(y_values_m: Sequence[float] = ROW_Y_M) -> list[dict[str, Any]]:
    """Rows for `hybridpos bench accuracy`: fixed vs scheduled kalman_acc off-centre, uncompensated beside."""
    config = load_config()
    rows = []
    for case, (stretch, required) in CASES.items():
        for y in y_values_m:
            program = case_program(case, y, config)
            for strategy in ("kalman_acc", "kalman_acc_scheduled"):
                err, true = max_contour_um(program, _settings(strategy, None), config)
                rows.append({"case": case, "y_m": y, "strategy": strategy, "max_contour_um": round(err, 2),
                             "uncompensated_um": round(true, 1), "required_um": required if
                             strategy.endswith("scheduled") else None, "stretch_um": stretch})
    return rows


def residual_budget_rows(y_values_m: Sequence[float] = ROW_Y_M) -> list[dict[str, Any]]:
    """Per row: the error, and with noise off / exact model / both (ablations in the module doc), µm."""
    base = load_config()
    quiet = load_config(overrides={"sensors": {"noise_enabled": False}})
    rows = []
    with tempfile.TemporaryDirectory(prefix="hybridpos_budget_") as tmp:
        for y in y_values_m:
            exact = {name: study_model_dir(cfg, "acc", Path(tmp) / f"{name}_{y:+.2f}", centre_from_y_m=y)
                     for name, cfg in (("base", base), ("quiet", quiet))}
            quiet_dir = study_model_dir(quiet, "acc", Path(tmp) / f"quiet_sched_{y:+.2f}")
            for case in CASES:
                program = case_program(case, y, base)
                for strategy in ("kalman_acc", "kalman_acc_scheduled"):
                    full = max_contour_um(program, _settings(strategy, None), base)[0]
                    noise_off = max_contour_um(program, _settings(strategy, quiet_dir), quiet)[0]
                    model = max_contour_um(program, _settings("kalman_acc", exact["base"]), base)[0]
                    both = max_contour_um(program, _settings("kalman_acc", exact["quiet"]), quiet)[0]
                    rows.append({"case": case, "y_m": y, "strategy": strategy, "max_contour_um": round(full, 2),
                                 "noise_off_um": round(noise_off, 2), "exact_model_um": round(model, 2),
                                 "noise_off_exact_model_um": round(both, 2)})
    return rows


def mismatched_bandwidth_hz(config: MachineConfig, extra_lag_s: float = TIMING_MISMATCH_S) -> float:
    """The accelerometer bandwidth whose first-order lag 1/(2π f) is `extra_lag_s` longer than the configured."""
    return 1.0 / (2.0 * math.pi * (1.0 / (2.0 * math.pi * config.sensors.accelerometer_bandwidth_hz) + extra_lag_s))


def timing_study(case: str = "mousehole 21 m/min", y_m: float = -0.8,
                 mismatches_s: Sequence[float] = (TIMING_MISMATCH_S, -TIMING_MISMATCH_S)) -> dict[str, Any]:
    """The accelerometer's lag changed by ±50 µs after identification: error before and after compensation.

    Before: the scheduled strategy with the models as identified (their timing inside). After: the sensor's
    timing identified again on the changed machine (compensator_node.identify.identify_sensor_timing) and the
    difference compensated (StrategySettings.timing_file). Also the identified timings themselves."""
    base = load_config()
    program = case_program(case, y_m, base)
    result: dict[str, Any] = {"case": case, "y_m": y_m, "strategy": "kalman_acc_scheduled",
                              "nominal_um": round(max_contour_um(program, _settings("kalman_acc_scheduled", None),
                                                                 base)[0], 2),
                              "identified_timing_nominal": _timing_table(schedule_timing_path(
                                  model_dir_for(base, None), "acc")),
                              "mismatch": []}
    with tempfile.TemporaryDirectory(prefix="hybridpos_timing_") as tmp:
        for extra in mismatches_s:
            bandwidth = mismatched_bandwidth_hz(base, extra)
            cfg = load_config(overrides={"sensors": {"accelerometer_bandwidth_hz": bandwidth}})
            models = study_model_dir(cfg, "acc", Path(tmp) / f"models_{extra:+.0e}")
            timing_file = save_timings(Path(tmp) / f"timing_{extra:+.0e}.yaml", "acc", identify_timings(cfg, "acc"))
            before = max_contour_um(program, _settings("kalman_acc_scheduled", models), cfg)[0]
            after = max_contour_um(program, _settings("kalman_acc_scheduled", models,
                                                      timing_file=str(timing_file)), cfg)[0]
            result["mismatch"].append({"extra_lag_us": extra * 1e6, "accelerometer_bandwidth_hz": round(bandwidth, 1),
                                       "before_um": round(before, 2), "after_um": round(after, 2),
                                       "identified_timing": _timing_table(timing_file)})
    return result


def _timing_table(path: Path) -> dict[str, dict[str, float]]:
    axes = yaml.safe_load(path.read_text())["axes"]
    return {a: {"delay_us": round(v["delay_s"] * 1e6, 1), "bandwidth_hz": round(v["bandwidth_hz"], 1),
                "lag_us": round(v["lag_s"] * 1e6, 1)} for a, v in axes.items()}
