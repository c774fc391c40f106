"""The report of `hybridpos identify` (reports/identify/): the fit a user can see before trusting a model, as
Klipper's calibrate_shaper.py draws the measured resonance with the chosen shaper.

Per identified model (file stem as the model's, e.g. `axis_x_acc_y-0.800`):
- `<stem>_bode.png`: per output (lin, acc | cur, err) the magnitude and phase of its response to the commanded
  acceleration a*, measured and modelled, and the coherence. Measured: the H1 estimate on the identification
  run, H(f) = S_a*y(f) / S_a*a*(f) (Welch cross and auto spectra, scipy.signal.csd/welch). Modelled: the
  model's frequency response with the run's velocity input folded in, G_a(f) + G_v(f) · S_a*v*(f) / S_a*a*(f)
  (v* is the integral of a* in the excitation, so the two inputs are not independent). Coherence
  γ²(f) = |S_a*y|² / (S_a*a* S_yy): where it is low, the run did not excite that output at that frequency.
- `<stem>_runs.png`: measured and simulated outputs (means removed, as the fit is computed) on the
  validation run, whole and around its largest step, and on the mousehole where the axis moves on it.
- `<stem>_fit.png`: the NRMSE fit % per output and run against the 80 % line.
- `index.md` and `index.json`: orders, the model's natural frequencies, fits and warnings, for all of them.
Every fit below FIT_WARNING_PERCENT gives a WARNING line saying which and what to do. The identification math
is compensator_node.identify's, unchanged; this module only reads what it returned.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy import signal as sps

from compensator_node.identify import AxisRecord
from compensator_node.statespace import StateSpaceModel, model_stem
from hybridpos.model_cache import IdentifiedAxis

FIT_WARNING_PERCENT = 80.0
SEGMENT_S = 1.0  # Welch segment: 1 Hz resolution
MAX_FREQUENCY_HZ = 200.0  # the smoothed steps (rise 6 ms) excite up to ≈ 1/rise
STEP_WINDOW_S = (-0.05, 0.25)
UNITS = {"lin": "m", "acc": "m/s²", "cur": "A", "err": "m"}
ADVICE = {
    "identification": "the model does not reproduce the run it was fitted to: compare measured and modelled in "
                      "{bode}; where they part at a resonance the order is too low or the excitation too short "
                      "(IdentificationSettings max_order, excitation_s); where the coherence is low the run did "
                      "not excite this output",
    "validation": "the model does not reproduce a run it was not fitted to (equal dwells, -v0): see {runs} and "
                  "{bode}; a model that fits its own run only is over-fitted (lower max_order) or misses a "
                  "velocity-dependent effect (friction: identify --signal current fits Stribeck first)",
    "mousehole": "the linear one-axis model misses what the mousehole does to this axis: the axis reverses there "
                 "(friction changes sign, which the constant-velocity excitation keeps out of the model) while the "
                 "other axis moves (cross-coupling): see {runs}; a Kalman strategy estimates these outputs poorly "
                 "on such contours at this position: score a run before relying on it (hybridpos run PROGRAM "
                 "--strategy kalman_acc), or use frequency_split, which needs no model",
}


@dataclass(frozen=True)
class Response:
    """Per output, at frequencies f (F,): measured and modelled response to a* (F, p), coherence (F, p)."""

    frequency_hz: np.ndarray
    measured: np.ndarray
    modelled: np.ndarray
    coherence: np.ndarray


def frequency_response(model: StateSpaceModel, record: AxisRecord) -> Response:
    """Measured (H1) and modelled response of every output to the commanded acceleration on `record`."""
    fs = 1.0 / model.period_s
    u, y = record.u - record.u.mean(axis=0), record.y - record.y.mean(axis=0)
    nperseg = min(len(u), round(SEGMENT_S * fs))
    f, s_aa = sps.welch(u[:, 0], fs=fs, nperseg=nperseg)
    _, s_av = sps.csd(u[:, 0], u[:, 1], fs=fs, nperseg=nperseg)
    keep = (f > 0) & (f <= MAX_FREQUENCY_HZ)
    measured, coherence = [], []
    for i in range(y.shape[1]):
        _, s_ay = sps.csd(u[:, 0], y[:, i], fs=fs, nperseg=nperseg)
        _, s_yy = sps.welch(y[:, i], fs=fs, nperseg=nperseg)
        measured.append(s_ay / s_aa)
        coherence.append(np.abs(s_ay) ** 2 / (s_aa * s_yy))
    g = model.frequency_response(f[keep])  # (F, p, m): columns a_cmd, v_cmd
    modelled = g[:, :, 0] + g[:, :, 1] * (s_av / s_aa)[keep, None]
    return Response(f[keep], np.array(measured).T[keep], modelled, np.array(coherence).T[keep])


def fits(row: IdentifiedAxis) -> dict[str, dict[str, float]]:
    """NRMSE fit % per run and output, as identification stored them in the model's metadata."""
    return {run: dict(values) for run, values in row.result.model.metadata.get("fit_percent", {}).items()}


def stem(row: IdentifiedAxis) -> str:
    return model_stem(row.axis, row.signal, row.at_y_m)


def fit_warnings(row: IdentifiedAxis, out_dir: Path) -> list[str]:
    """One WARNING line per run with fits below FIT_WARNING_PERCENT: which outputs, and what to do."""
    where = f"axis {row.axis} ({row.signal}{'' if row.at_y_m is None else f', y = {row.at_y_m:+.3f} m'})"
    files = {"bode": out_dir / f"{stem(row)}_bode.png", "runs": out_dir / f"{stem(row)}_runs.png"}
    lines = []
    for run, outputs in fits(row).items():
        low = {name: value for name, value in outputs.items() if not value >= FIT_WARNING_PERCENT}
        if low:
            listed = ", ".join(f"{name} {value:.2f} %" for name, value in low.items())
            lines.append(f"WARNING: {where}: {run} fit below {FIT_WARNING_PERCENT:g} % ({listed}): "
                         + ADVICE.get(run, ADVICE["validation"]).format(**files))
    return lines


def _simulated(model: StateSpaceModel, record: AxisRecord) -> tuple[np.ndarray, np.ndarray]:
    """Measured and simulated outputs with the means removed (as fit_percent compares them)."""
    u, y = record.u - record.u.mean(axis=0), record.y - record.y.mean(axis=0)
    return y, model.simulate(u)


def _plot_bode(row: IdentifiedAxis, response: Response, path: Path) -> None:
    import matplotlib.pyplot as plt

    names = row.result.model.output_names
    fig, axes = plt.subplots(3, len(names), figsize=(5 * len(names), 8), sharex=True, squeeze=False)
    f = response.frequency_hz
    for j, name in enumerate(names):
        unit = f"{UNITS.get(name, '')}/(m/s²)"
        mag, ph, coh = axes[0, j], axes[1, j], axes[2, j]
        for values, label, style in ((response.measured[:, j], "measured (H1, identification run)", "-"),
                                     (response.modelled[:, j], f"model (order {row.order})", "--")):
            mag.semilogx(f, 20 * np.log10(np.abs(values) + 1e-300), style, label=label)
            ph.semilogx(f, np.degrees(np.unwrap(np.angle(values))), style)
        for fn in row.result.model.natural_frequencies_hz():
            if f[0] <= fn <= f[-1]:
                mag.axvline(fn, color="0.8", lw=0.8, zorder=0)
        coh.semilogx(f, response.coherence[:, j], color="0.3")
        coh.set_ylim(0, 1.05)
        mag.set_title(f"{name}: {unit}")
        mag.set_ylabel("magnitude, dB")
        ph.set_ylabel("phase, °")
        coh.set_ylabel("coherence")
        coh.set_xlabel("frequency, Hz")
        for ax in (mag, ph, coh):
            ax.grid(True, which="both", alpha=0.3)
    _save(fig, axes[0, 0], f"{stem(row)}: response to the commanded acceleration (grey lines: model natural "
          "frequencies)", path, dpi=110)


def _save(fig: Any, legend_axis: Any, title: str, path: Path, *, dpi: int) -> None:
    """Legend on one panel, the title, and the figure written to `path` and closed."""
    import matplotlib.pyplot as plt

    legend_axis.legend(fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    plt.close(fig)


def _plot_runs(row: IdentifiedAxis, path: Path) -> None:
    import matplotlib.pyplot as plt

    model, records, run_fits = row.result.model, row.result.records, fits(row)
    runs = [r for r in ("validation", "mousehole") if r in records]
    names = model.output_names
    fig, axes = plt.subplots(len(names), 2 * len(runs), figsize=(6 * len(runs) * 2, 2.6 * len(names)),
                             squeeze=False)
    for c, run in enumerate(runs):
        measured, simulated = _simulated(model, records[run])
        t = np.arange(len(measured)) * model.period_s
        step = int(np.argmax(np.abs(records[run].u[:, 0])))
        window = slice(max(0, step + round(STEP_WINDOW_S[0] / model.period_s)),
                       step + round(STEP_WINDOW_S[1] / model.period_s))
        for i, name in enumerate(names):
            for k, (part, label) in enumerate(((slice(None), "whole run"), (window, "largest step"))):
                ax = axes[i, 2 * c + k]
                ax.plot(t[part], measured[part, i], lw=0.9, label="measured")
                ax.plot(t[part], simulated[part, i], "--", lw=0.9, label="model")
                fit = run_fits.get(run, {}).get(name)
                ax.set_title(f"{run}, {label}: {name}" + ("" if fit is None else f" (fit {fit:.1f} %)"), fontsize=9)
                ax.set_ylabel(UNITS.get(name, ""))
                ax.grid(True, alpha=0.3)
        axes[-1, 2 * c].set_xlabel("t, s")
    _save(fig, axes[0, 0], f"{stem(row)}: measured and simulated outputs (means removed)", path, dpi=100)


def _plot_fits(row: IdentifiedAxis, path: Path) -> None:
    import matplotlib.pyplot as plt

    run_fits = fits(row)
    names = row.result.model.output_names
    fig, ax = plt.subplots(figsize=(7, 3.5))
    width = 0.8 / max(1, len(run_fits))
    for k, (run, values) in enumerate(run_fits.items()):
        x = np.arange(len(names)) + k * width
        ax.bar(x, [values.get(n, np.nan) for n in names], width, label=run)
    ax.axhline(FIT_WARNING_PERCENT, color="r", lw=1, ls="--", label=f"{FIT_WARNING_PERCENT:g} %")
    ax.set_xticks(np.arange(len(names)) + 0.4 - width / 2, names)
    ax.set_ylim(min(0.0, *(v for values in run_fits.values() for v in values.values())), 105)
    ax.set_ylabel("NRMSE fit, %")
    ax.set_title(f"{stem(row)}: fit per output and run")
    ax.legend(fontsize=8)
    ax.grid(True, axis="y", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def write_report(rows: Sequence[IdentifiedAxis], out_dir: Path) -> list[str]:
    """Figures per model and index.md/.json in out_dir (merged with the models reported there before);
    returns the warning lines."""
    import matplotlib

    matplotlib.use("Agg")
    out_dir.mkdir(parents=True, exist_ok=True)
    index_path = out_dir / "index.json"
    index: dict[str, Any] = json.loads(index_path.read_text()) if index_path.is_file() else {}
    lines = []
    for row in rows:
        name = stem(row)
        response = frequency_response(row.result.model, row.result.records["identification"])
        _plot_bode(row, response, out_dir / f"{name}_bode.png")
        _plot_runs(row, out_dir / f"{name}_runs.png")
        _plot_fits(row, out_dir / f"{name}_fit.png")
        found = fit_warnings(row, out_dir)
        lines += found
        index[name] = {"axis": row.axis, "signal": row.signal, "at_y_m": row.at_y_m, "order": row.order,
                       "model_file": str(row.path), "fit_percent": fits(row),
                       "natural_frequencies_hz": [round(float(f), 2)
                                                  for f in row.result.model.natural_frequencies_hz()],
                       "warnings": found}
    index_path.write_text(json.dumps(dict(sorted(index.items())), indent=2) + "\n")
    (out_dir / "index.md").write_text(_markdown(index))
    return lines


def _markdown(index: dict[str, Any]) -> str:
    out = ["# hybridpos identify", "",
           f"NRMSE fit % per run and output (WARNING below {FIT_WARNING_PERCENT:g} %); figures beside this file.", "",
           "| model | order | natural frequencies, Hz | identification | validation | mousehole |",
           "|---|---|---|---|---|---|"]
    for name, entry in index.items():
        runs = entry["fit_percent"]
        cells = [", ".join(f"{k} {v:.1f}" for k, v in runs.get(run, {}).items()) or "-"
                 for run in ("identification", "validation", "mousehole")]
        freqs = ", ".join(f"{f:g}" for f in entry["natural_frequencies_hz"][:4])
        out.append(f"| [{name}]({name}_bode.png) | {entry['order']} | {freqs} | " + " | ".join(cells) + " |")
    warned = [w for entry in index.values() for w in entry["warnings"]]
    return "\n".join(out + ([""] + [f"- {w}" for w in warned] if warned else []) + [""])

