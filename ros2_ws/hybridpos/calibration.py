"""Calibration of the values the paper does not give: the bridge's first bending frequencies.

Target (seed §2.5): the uncompensated mousehole at 21 m/min shows a maximum TCP contour error of 2.5 mm.
The error is run through the batch engine (strategy `none`: axes get the path, scanner 0) and scored
like every run (hybridpos.scoring: max XY distance of tcp_true to the programmed geometry over the
cutting time). The horizontal frequency f_0x is searched (the vertical one keeps its ratio to it): the
error falls roughly as f⁻², so a secant on log e over log f converges in a few runs.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from compensator_node.strategy import StrategySettings
from hybridpos import engine
from hybridpos.config import PROGRAM_DIR, MachineConfig, config_from_dict
from hybridpos.errors import RunFailed
from hybridpos.scoring import score_recording
from trajectory_node.gcode import load_program

MOUSEHOLE = PROGRAM_DIR / "mousehole.ngc"
TARGET_ERROR_M = 2.5e-3


@dataclass(frozen=True)
class Calibration:
    horizontal_hz: float
    vertical_hz: float
    error_m: float
    history: tuple[tuple[float, float], ...]  # (f_0x Hz, max contour error m) of every run


def uncompensated_error_m(config: MachineConfig, program: Path = MOUSEHOLE) -> float:
    """Maximum XY contour error of tcp_true on `program` with no compensation (strategy none)."""
    prog = load_program(program, travel=config.travel)
    result = engine.run(prog, StrategySettings("none"), config)
    score = score_recording(
        result.recording, prog.cutting_segments(), field_half_width_m=config.scanner.field_half_width_m
    )
    return float(score.contour_true.max_m)


def with_bridge_frequency(config: MachineConfig, horizontal_hz: float) -> MachineConfig:
    """The configuration with f_0x = horizontal_hz and f_0z scaled by the same factor."""
    data = config.to_dict()
    bridge = data["plant"]["bridge"]
    ratio = bridge["vertical"]["frequency_hz"] / bridge["horizontal"]["frequency_hz"]
    bridge["horizontal"]["frequency_hz"] = horizontal_hz
    bridge["vertical"]["frequency_hz"] = horizontal_hz * ratio
    return config_from_dict(data, "calibration")


def calibrate(
    config: MachineConfig,
    *,
    target_m: float = TARGET_ERROR_M,
    rel_tol: float = 0.02,
    max_runs: int = 12,
    program: Path = MOUSEHOLE,
    progress: Callable[[float, float], None] | None = None,
) -> Calibration:
    """Search f_0x so that the uncompensated error is target_m within rel_tol."""
    history: list[tuple[float, float]] = []

    def run(f_hz: float) -> float:
        error = uncompensated_error_m(with_bridge_frequency(config, f_hz), program)
        history.append((f_hz, error))
        if progress:
            progress(f_hz, error)
        return error

    f = config.plant.bridge.horizontal.frequency_hz
    e = run(f)
    slope = -2.0  # d log e / d log f of a quasi-static deflection a/ω²
    while abs(e / target_m - 1.0) > rel_tol:
        if len(history) >= max_runs:
            raise RunFailed(
                f"calibration did not reach {target_m * 1e3:g} mm ± {rel_tol:.0%} in {max_runs} runs: "
                + ", ".join(f"{fh:.3f} Hz -> {eh * 1e3:.3f} mm" for fh, eh in history)
            )
        f_new = f * math.exp(math.log(target_m / e) / slope)
        e_new = run(f_new)
        if e_new != e and f_new != f:
            slope = min(-0.2, (math.log(e_new) - math.log(e)) / (math.log(f_new) - math.log(f)))
        f, e = f_new, e_new
    best = with_bridge_frequency(config, f).plant.bridge
    return Calibration(best.horizontal.frequency_hz, best.vertical.frequency_hz, e, tuple(history))


def write_bridge_frequencies(path: Path, horizontal_hz: float, vertical_hz: float) -> None:
    """Set plant.bridge.{horizontal,vertical}.frequency_hz in a YAML file in place, keeping its comments."""
    text = path.read_text()
    for mode, value in (("horizontal", horizontal_hz), ("vertical", vertical_hz)):
        pattern = re.compile(rf"(^\s+{mode}:[^\n]*\n\s+frequency_hz:\s*)([0-9.eE+-]+)", re.MULTILINE)
        text, count = pattern.subn(lambda m, v=value: f"{m.group(1)}{v:.3f}", text, count=1)
        if count != 1:
            raise ValueError(f"{path}: no plant.bridge.{mode}.frequency_hz line to update")
    path.write_text(text)
