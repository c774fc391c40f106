"""Off-centre accuracy of the fixed and the scheduled Kalman estimators, and their residual budget.

Batch engine (hybridpos.engine.run), ideal scanner, sensor noise on with the configured seed; the figure is the
max contour error of DESIGN §9; "uncompensated" is the same run's tcp_true (the axes get the path either way).
Cases, placed at x = 0 and y = −0.8 / +0.8 m (hybridpos.programs): the mousehole at 21 m/min and the r18
corner at 50 m/min. Fixed = `kalman_acc` (models identified at the bridge centre); scheduled =
`kalman_acc_scheduled` (the grid of hybridpos.model_cache.SCHEDULE_Y_M, blended on the measured y).

Ablations (one source removed at a time) for the residual budget:
  noise   sensors.noise_enabled: false (the same models, relabelled for that configuration);
  model   the estimator on the one model identified at the row's own y ("exact model");
  both    noise off and exact model: what is left is neither (the estimator's structure, friction, the
          two-point PVA of the scanner command);
  timing  `timing_study`: the accelerometer's lag changed by ±50 µs after identification, before and after
          the identified timing is compensated.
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

from compensator_node.model_store import model_dir_for, schedule_timing_path
from compensator_node.sensor_timing import save_timings
from compensator_node.strategy import StrategySettings
from hybridpos.bench.bounds import judge
from hybridpos.config import MachineConfig, load_config
from hybridpos.engine import run
from hybridpos.model_cache import copy_model, ensure_models, identify_timings
from hybridpos.programs import corner_gcode, mousehole_gcode
from hybridpos.scoring import score_recording
from trajectory_node.gcode import Program, parse_program

ROW_Y_M = (-0.8, 0.8)
CASES = {"mousehole 21 m/min": (10.0, 20.0), "r18 corner 50 m/min": (50.0, 150.0)}  # (stretch, required) µm
GAIN_OVER_FIXED = {"mousehole 21 m/min": 2.0}  # scheduled at least 2x better than fixed there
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
                    source_dir: Path | None = None) -> Path:
    """Copies of every cached model for `signal` of `source` (default: the reference config), and its sensor
    timing file, relabelled for `config`. Refuses configurations whose plant differs (the models would not
    describe it)."""
    source = load_config() if source is None else source
    if _plant_side(source) != _plant_side(config):
        raise ValueError("the study configuration changes more than the sensors: identify for it instead")
    src = model_dir_for(source, source_dir)
    for npz in sorted(src.glob(f"axis_*_{signal}*.npz")):
        copy_model(src, npz.stem, npz.stem, directory, plant_config_hash=config.config_hash())
    timing = schedule_timing_path(src, signal)
    if timing.is_file():
        schedule_timing_path(directory, signal).write_text(timing.read_text())
    return directory


def _settings(strategy: str, model_dir: Path | None, **extra: Any) -> StrategySettings:
    return StrategySettings(strategy=strategy, model_dir="" if model_dir is None else str(model_dir), **extra)


def _scheduled_bound(label: str, case: str, scheduled_um: float, fixed_um: float) -> dict[str, Any]:
    """The requirement of a scheduled row: its case's limit and, where required, a gain over the fixed model."""
    bound = judge(label, scheduled_um, upper=CASES[case][1], digits=2)
    gain = GAIN_OVER_FIXED.get(case)
    if gain is not None:
        bound["required"] += f" and {gain:g}x better than kalman_acc ({fixed_um:.2f} µm)"
        bound["met_required"] = bound["met_required"] and gain * scheduled_um <= fixed_um
    return bound


def accuracy_rows_scheduled(y_values_m: Sequence[float] = ROW_Y_M) -> list[dict[str, Any]]:
    """Rows for `hybridpos bench accuracy`: fixed vs scheduled kalman_acc off-centre, uncompensated beside.

    Scheduled rows are bound rows (hybridpos.bench.bounds) with the off-centre requirement; fixed rows are reported.
    Models come from the cache (identified first when missing, as `run` does)."""
    config = load_config()
    for strategy in ("kalman_acc", "kalman_acc_scheduled"):
        ensure_models(config, strategy)
    rows = []
    for case, (stretch, required) in CASES.items():
        for y in y_values_m:
            program = case_program(case, y, config)
            fixed_um = math.nan
            for strategy in ("kalman_acc", "kalman_acc_scheduled"):
                err, true = max_contour_um(program, _settings(strategy, None), config)
                label = f"{case} at y = {y:+g} m, {strategy}"
                scheduled = strategy.endswith("scheduled")
                if scheduled:
                    bound = _scheduled_bound(label, case, err, fixed_um)
                else:
                    bound, fixed_um = judge(label, err, digits=2), err
                rows.append({"case": case, "y_m": y, "strategy": strategy, "max_contour_um": round(err, 2),
                             "uncompensated_um": round(true, 1), "required_um": required if scheduled else None,
                             "stretch_um": stretch, **bound})
    return rows


def residual_budget_rows(y_values_m: Sequence[float] = ROW_Y_M) -> list[dict[str, Any]]:
    """Per row: the error, and with noise off / exact model / both (ablations in the module doc), µm.

    The exact model is the scheduled estimator on the one grid model identified at the row's y."""
    base = load_config()
    quiet = load_config(overrides={"sensors": {"noise_enabled": False}})
    rows = []
    with tempfile.TemporaryDirectory(prefix="hybridpos_budget_") as tmp:
        quiet_dir = study_model_dir(quiet, "acc", Path(tmp) / "quiet")
        for y in y_values_m:
            exact = {"schedule_y_m": (y,)}
            for case in CASES:
                program = case_program(case, y, base)
                model = max_contour_um(program, _settings("kalman_acc_scheduled", None, **exact), base)[0]
                both = max_contour_um(program, _settings("kalman_acc_scheduled", quiet_dir, **exact), quiet)[0]
                for strategy in ("kalman_acc", "kalman_acc_scheduled"):
                    full = max_contour_um(program, _settings(strategy, None), base)[0]
                    noise_off = max_contour_um(program, _settings(strategy, quiet_dir), quiet)[0]
                    rows.append({"case": case, "y_m": y, "strategy": strategy, "max_contour_um": round(full, 2),
                                 "noise_off_um": round(noise_off, 2), "exact_model_um": round(model, 2),
                                 "noise_off_exact_model_um": round(both, 2)})
    return rows


DESIGN_CASES = (("mousehole 21 m/min", -0.8), ("mousehole 21 m/min", -0.6), ("r18 corner 50 m/min", -0.8),
                ("r18 corner 50 m/min", 0.8))
DESIGN_VARIANTS = {"fixed (centre model)": ("kalman_acc", {}),
                   "3-point blend": ("kalman_acc_scheduled", {"schedule_y_m": (-0.8, 0.0, 0.8)}),
                   "5-point blend": ("kalman_acc_scheduled", {}),
                   "5-point switch": ("kalman_acc_scheduled", {"schedule_mode": "switch"})}


def schedule_design_rows(cases: Sequence[tuple[str, float]] = DESIGN_CASES) -> list[dict[str, Any]]:
    """The scheduling variants side by side, with the model identified at the case's own y ("exact") beside."""
    config = load_config()
    rows = []
    for case, y in cases:
        program = case_program(case, y, config)
        row: dict[str, Any] = {"case": case, "y_m": y}
        variants = {**DESIGN_VARIANTS, "exact (model made at y)": ("kalman_acc_scheduled", {"schedule_y_m": (y,)})}
        for name, (strategy, extra) in variants.items():
            row[name] = round(max_contour_um(program, _settings(strategy, None, **extra), config)[0], 2)
        rows.append(row)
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
