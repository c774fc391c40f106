"""`hybridpos study robustness` (issue 12): max contour error when the machine differs from its model.

The simulated machine is varied by scenario keys (DESIGN §10: `plant_actual`, `plant_drift`); every strategy keeps
the models identified on the nominal machine (the study never identifies a varied plant). Variations, in % of the
nominal value:
  first_mode  plant.bridge.horizontal.frequency_hz (the first bridge mode)          −5 −3 −2 −1 0 +1 +2 +3 +5
  head_mass   plant.z_slide.mass_kg                                                   0 +10 +20 +30
  damping     plant.bridge.horizontal and .vertical.damping_n_s_m                     −50 −30 0 +30 +50
  friction    plant.friction.x|y|z: static_n, kinetic_n, viscous_n_s_m                −30 0 +30
  ramp        first_mode moving linearly to −3 % over the cut (plant_drift, the cut's first to last laser-on
              stamp: 0.28 → 0.87 s on the mousehole)
Programs: the mousehole and the r = 5 mm corner at 21 m/min. Strategies: none, frequency_split (order 1, 3 Hz),
kalman_acc(_adaptive), kalman_current(_adaptive), input_shaper_zv, input_shaper_ei; for the shapers the axis
command's own distance from the geometry (path deviation) as well.
Each (program, machine) group runs in one worker (hybridpos.study.runner.run_groups): one plant run is shared by
`none` and the Kalman strategies (their axes get the path), frequency_split and the shapers run their own.
Outputs in reports/robustness/: one PNG per parameter (error vs mismatch, log scale, the paper's 19 and 60 µm as
reference lines), report.md (the table) and results.json.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from tqdm import tqdm

from hybridpos.config import MachineConfig, config_from_dict, parse_yaml
from hybridpos.engine import last_cycle
from hybridpos.model_cache import ensure_models
from hybridpos.plots import DPI
from hybridpos.study.cases import Case, CaseResult, case_program
from hybridpos.study.runner import run_groups
from trajectory_node.planner import plan_path

UM = 1e6
STRATEGIES = ("none", "frequency_split", "kalman_acc", "kalman_acc_adaptive", "kalman_current",
              "kalman_current_adaptive", "input_shaper_zv", "input_shaper_ei")
PATH_SHAPING = ("frequency_split", "input_shaper_zv", "input_shaper_ei")  # the axes do not get the path
PROGRAMS = (("mousehole", None), ("corner", 5.0))
POINTS = {"first_mode": (-5, -3, -2, -1, 0, 1, 2, 3, 5), "head_mass": (0, 10, 20, 30),
          "damping": (-50, -30, 0, 30, 50), "friction": (-30, 0, 30), "ramp": (-3,)}
LABELS = {"first_mode": "first bridge mode frequency", "head_mass": "Z slide (head) mass",
          "damping": "bridge damping", "friction": "guide friction", "ramp": "first mode ramping over the cut"}
PAPER_UM = (19.0, 60.0)  # the paper's kalman_acc mousehole figures (Figs. 17 and 16)
RAMP_KEY = "bridge.horizontal.frequency_hz"


@dataclass(frozen=True)
class Variation:
    """One simulated machine: a parameter moved by `percent` of its nominal value (0: the nominal machine)."""

    parameter: str
    percent: float

    @property
    def label(self) -> str:
        return "nominal" if self.percent == 0 else f"{self.parameter}{self.percent:+g}pct"

    def scenario(self, config: MachineConfig, cut_s: tuple[float, float]) -> dict[str, Any]:
        """The scenario keys of this machine over `config` (DESIGN §10)."""
        if self.percent == 0:
            return {}
        plant, x = config.plant, 1.0 + self.percent / 100.0
        if self.parameter == "first_mode":
            return {"plant_actual": {"bridge": {"horizontal": {"frequency_hz": plant.bridge.horizontal.frequency_hz
                                                               * x}}}}
        if self.parameter == "head_mass":
            return {"plant_actual": {"z_slide": {"mass_kg": plant.z_slide.mass_kg * x}}}
        if self.parameter == "damping":
            b = plant.bridge
            return {"plant_actual": {"bridge": {"horizontal": {"damping_n_s_m": b.horizontal.damping_n_s_m * x},
                                                "vertical": {"damping_n_s_m": b.vertical.damping_n_s_m * x}}}}
        if self.parameter == "friction":
            return {"plant_actual": {"friction": {a: {"static_n": f.static_n * x, "kinetic_n": f.kinetic_n * x,
                                                      "viscous_n_s_m": f.viscous_n_s_m * x}
                                                  for a, f in zip("xyz", plant.friction.axes())}}}
        if self.parameter == "ramp":
            return {"plant_drift": [{"key": RAMP_KEY, "to": plant.bridge.horizontal.frequency_hz * x,
                                     "from_s": cut_s[0], "to_s": cut_s[1]}]}
        raise ValueError(f"unknown parameter {self.parameter!r}")


def variations() -> list[Variation]:
    """Every machine of the study once (the nominal one shared by the parameters)."""
    seen = {Variation(p, v) if v else Variation("", 0) for p, values in POINTS.items() for v in values}
    return sorted(seen, key=lambda v: (v.parameter, v.percent))


def cut_window_s(case: Case, config: MachineConfig) -> tuple[float, float]:
    """The cut as scoring sees it (DESIGN §9): the first control stamp with the laser on to the run's last
    stamp (the program ends at rest at the end of its last cut, so the settle time is inside), s."""
    path = plan_path(case_program(case, config), config.path_limits)
    T = config.timing.control_period_s
    first = next(k for k in range(last_cycle(path.duration_s, config) + 1) if path.status_at(k * T).laser_on)
    return round(first * T, 9), round(last_cycle(path.duration_s, config) * T, 9)


def with_scenario(config: MachineConfig, scenario: dict[str, Any]) -> MachineConfig:
    """`config` with scenario keys merged over it, validated by the loader."""
    data = parse_yaml(config.to_yaml())
    data.update(scenario)
    return config_from_dict(data, "robustness study")


def study_groups(config: MachineConfig, strategies: Sequence[str] = STRATEGIES,
                 machines: Sequence[Variation] | None = None) -> list[tuple[list[Case], MachineConfig]]:
    """(cases, configuration) per program and machine; in each, the strategies whose axes get the path first."""
    order = sorted(strategies, key=lambda s: s in PATH_SHAPING)
    groups = []
    for program, radius in PROGRAMS:
        base = Case("robustness", program, "none", radius_mm=radius)
        window = cut_window_s(base, config)
        for v in variations() if machines is None else machines:
            cases = [Case("robustness", program, s, radius_mm=radius, variation=v.label) for s in order]
            groups.append((cases, with_scenario(config, v.scenario(config, window))))
    return groups


@dataclass
class RobustnessResult:
    results: dict[str, CaseResult]
    wall_s: float = 0.0
    models_s: float = 0.0
    runs_s: float = 0.0
    files: list[Path] | None = None


def study_robustness(out_dir: Path, config: MachineConfig, *, jobs: int = 2, show_progress: bool = True,
                     strategies: Sequence[str] = STRATEGIES, machines: Sequence[Variation] | None = None,
                     log: Callable[[str], object] = print) -> RobustnessResult:
    """The whole study: nominal models (the cache, identified first when missing), runs, figures, report."""
    started = time.perf_counter()
    for strategy in strategies:
        ensure_models(config, strategy, progress=log)
    models = time.perf_counter()
    groups = study_groups(config, strategies, machines)
    with tqdm(total=sum(len(c) for c, _ in groups), desc="study robustness", unit="run",
              disable=not show_progress) as bar:
        results = {r.case.key: r for r in run_groups(groups, jobs=jobs, progress=bar.update)}
    study = RobustnessResult(results, models_s=models - started, runs_s=time.perf_counter() - models)
    out_dir.mkdir(parents=True, exist_ok=True)
    study.files = write_figures(study, out_dir, strategies)
    study.wall_s = time.perf_counter() - started
    study.files += write_report(study, out_dir, strategies, jobs)
    return study


def _key(program: str, radius: float | None, strategy: str, v: Variation) -> str:
    return Case("robustness", program, strategy, radius_mm=radius, variation=v.label).key


def _value(study: RobustnessResult, program: str, radius: float | None, strategy: str, parameter: str,
           percent: float, field: str = "max_m") -> float | None:
    result = study.results.get(_key(program, radius, strategy, Variation(parameter, percent) if percent
                                    else Variation("", 0)))
    value = None if result is None else getattr(result, field)
    return None if value is None else float(value) * UM


def _program_title(program: str, radius: float | None) -> str:
    return "mousehole 21 m/min" if radius is None else f"corner r = {radius:g} mm, 21 m/min"


def write_figures(study: RobustnessResult, out_dir: Path, strategies: Sequence[str]) -> list[Path]:
    """One PNG per parameter: max contour error (log) against the mismatch, one panel per program."""
    files = []
    for parameter, points in POINTS.items():
        fig = Figure(figsize=(12.5, 4.2), dpi=DPI)
        axes = fig.subplots(1, len(PROGRAMS), sharey=True)
        for ax, (program, radius) in zip(axes, PROGRAMS):
            for strategy in strategies:
                values = [_value(study, program, radius, strategy, parameter, p) for p in points]
                if parameter == "ramp":
                    nominal = _value(study, program, radius, strategy, "", 0)
                    xs, ys = [0, 1], [nominal, values[0]]
                else:
                    xs, ys = list(points), values
                ax.plot(xs, [np.nan if y is None else y for y in ys], marker="o", label=strategy)
            for ref, style in zip(PAPER_UM, (":", "--")):
                ax.axhline(ref, color="k", linestyle=style, linewidth=0.8)
                ax.text(ax.get_xlim()[0] if parameter != "ramp" else 0, ref * 1.08, f"paper {ref:g} µm", fontsize=7)
            ax.set_yscale("log")
            ax.set_title(_program_title(program, radius), fontsize=9)
            ax.set_xlabel("nominal (0) → ramped to −3 % over the cut (1)" if parameter == "ramp"
                          else f"{LABELS[parameter]} mismatch [%]")
            ax.grid(True, which="both", alpha=0.3)
        axes[0].set_ylabel("max contour error [µm]")
        handles, names = axes[0].get_legend_handles_labels()
        fig.legend(handles, names, fontsize=7, loc="center right")
        fig.suptitle(f"Robustness: {LABELS[parameter]} (models identified on the nominal machine)", fontsize=10)
        fig.tight_layout(rect=(0.0, 0.0, 0.84, 1.0))
        path = out_dir / f"robustness_{parameter}.png"
        fig.savefig(path)
        files.append(path)
    return files


def table_rows(study: RobustnessResult, strategies: Sequence[str]) -> list[dict[str, Any]]:
    """One row per program, parameter and mismatch: max contour µm per strategy, path deviation of the shapers."""
    rows = []
    for program, radius in PROGRAMS:
        for parameter, points in POINTS.items():
            for p in points:
                row: dict[str, Any] = {"program": _program_title(program, radius), "parameter": parameter,
                                       "mismatch_percent": p}
                for s in strategies:
                    row[s] = _value(study, program, radius, s, parameter, p)
                    if s in PATH_SHAPING:
                        row[f"{s} path deviation"] = _value(study, program, radius, s, parameter, p,
                                                            "path_deviation_m")
                rows.append(row)
    return rows


def _cell(value: Any) -> str:
    return "—" if value is None else f"{value:.1f}" if isinstance(value, float) else str(value)


def write_report(study: RobustnessResult, out_dir: Path, strategies: Sequence[str], jobs: int) -> list[Path]:
    rows = table_rows(study, strategies)
    columns = ["program", "parameter", "mismatch_percent", *strategies,
               *[f"{s} path deviation" for s in strategies if s in PATH_SHAPING]]
    lines = ["# Robustness: the machine differs from its model", "",
             "Max contour error (µm, DESIGN §9) on the batch engine with sensor noise on; every strategy uses the "
             "models identified on the nominal machine (hybridpos.study.robustness has the variations). "
             "'path deviation' is the shaped axis command's own largest distance from the programmed geometry.", "",
             f"Wall time {study.wall_s:.0f} s ({jobs} worker processes; models {study.models_s:.0f} s, runs "
             f"{study.runs_s:.0f} s).", "",
             *[f"![{p}](robustness_{p}.png)" for p in POINTS], "",
             "| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    lines += ["| " + " | ".join(_cell(r.get(c)) for c in columns) + " |" for r in rows]
    report = out_dir / "report.md"
    report.write_text("\n".join(lines) + "\n")
    data = out_dir / "results.json"
    data.write_text(json.dumps({"rows": rows, "wall_s": study.wall_s, "jobs": jobs}, indent=1) + "\n")
    return [report, data]
