"""The summary plot of a sweep: maximum contour error against every swept parameter, one colour per strategy.

One panel per parameter that takes more than one value among the cases where it applies (numbers on a linear axis,
anything
else as categories); failed cases are counted in the title, not drawn. Units edge: errors in µm.
"""

from __future__ import annotations

import os
from pathlib import Path

import pandas as pd
from matplotlib.figure import Figure

from hybridpos.sweep_spec import CONFIG_PREFIX, PARAMETER_COLUMNS

UM_PER_M = 1e6
METRIC = "score.contour.max_m"
MAX_PANELS = 8
SKIPPED = ("program_kind",)  # implied by `program`


def _labels(values: pd.Series) -> pd.Series:
    """Values as category labels; a missing value (the parameter does not apply) is '–'."""
    return values.astype(object).map(lambda v: "–" if pd.isna(v) else str(v))


def swept_parameters(frame: pd.DataFrame) -> list[str]:
    """Parameter columns with more than one distinct value where they apply (not None)."""
    columns = [c for c in frame.columns
               if (c in PARAMETER_COLUMNS and c not in SKIPPED) or c.startswith(CONFIG_PREFIX)]
    return [c for c in columns if frame[c].astype(object).map(str, na_action="ignore").nunique() > 1]


def write_summary_plot(frame: pd.DataFrame, path: Path, *, title: str = "sweep") -> Path:
    """Write the PNG (atomically) and return its path."""
    ok = frame[frame["status"] == "ok"] if "status" in frame else frame.iloc[0:0]
    swept = swept_parameters(frame)[:MAX_PANELS] or ["program"]
    n_cols = min(len(swept), 3)
    n_rows = -(-len(swept) // n_cols)
    fig = Figure(figsize=(4.5 * n_cols, 3.4 * n_rows), layout="constrained")
    strategies = sorted(_labels(frame["strategy"]).unique()) if "strategy" in frame else []
    for i, name in enumerate(swept):
        ax = fig.add_subplot(n_rows, n_cols, i + 1)
        values = ok[name] if name in ok else pd.Series(dtype=object)
        numeric = pd.api.types.is_numeric_dtype(values) and not pd.api.types.is_bool_dtype(values)
        categories = sorted(_labels(frame[name]).unique()) if name in frame else []
        for strategy in strategies:
            sel = ok[_labels(ok["strategy"]) == strategy] if METRIC in ok else ok.iloc[0:0]
            if sel.empty:
                continue
            x = sel[name] if numeric else _labels(sel[name]).map(categories.index)
            ax.plot(x, sel[METRIC] * UM_PER_M, "o", alpha=0.7, label=strategy)
        if not numeric:
            ax.set_xticks(range(len(categories)), categories, rotation=20, fontsize=8)
        ax.set_xlabel(name)
        ax.set_ylabel("max contour error / µm")
        ax.grid(alpha=0.3)
        if i == 0 and strategies:
            ax.legend(fontsize=8)
    n_failed = len(frame) - len(ok)
    fig.suptitle(f"{title}: {len(ok)} cases ok, {n_failed} failed")
    tmp = path.with_name(f".{path.name}.tmp.png")
    fig.savefig(tmp, dpi=110)
    os.replace(tmp, path)
    return path
