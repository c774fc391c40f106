"""The robustness rows of `hybridpos bench accuracy` (issue 12's Targets table): the machine differs from its model.

Batch engine, sensor noise on, models identified on the nominal machine (the cache), the machine varied by the
scenario keys of hybridpos.study.robustness (`Variation`). Rows as hybridpos.bench.accuracy_paper's
(`required_um`, `stretch_um`, `ours_um`, `met_stretch`, `result`) and bound rows of hybridpos.bench.bounds
(`label`, `measured`, `required`, `met_required`: `hybridpos bench accuracy` exits 1 on a row that misses its
required bound), each with the fixed-model strategy's figure beside (`fixed_um`). Relative targets (the current
variant, the cut from t = 0) carry their bound in µm, computed from the reference row named in `note`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from hybridpos.bench.accuracy_paper import accuracy_config
from hybridpos.bench.bounds import judge
from hybridpos.config import MachineConfig
from hybridpos.model_cache import ensure_models
from hybridpos.study.cases import Case, CaseResult
from hybridpos.study.robustness import Variation, cut_window_s, with_scenario
from hybridpos.study.runner import run_groups

UM = 1e6
NOMINAL = Variation("", 0)
MOUSEHOLE, CORNERS = ("mousehole", None, 21.0), [("corner", r, 21.0) for r in (2.0, 5.0, 10.0, 20.0)]
CORNERS.append(("corner", 18.0, 50.0))
T0_PLACEMENT = {"mousehole": (80.0, 0.0), "corner": (100.0, 0.0)}  # the cut starts at the origin: t = 0


@dataclass(frozen=True)
class Target:
    case: str
    program: tuple[str, float | None, float]
    machine: Variation
    strategy: str
    fixed: str | None  # the fixed-model strategy beside it
    required_um: float | None = None
    stretch_um: float | None = None
    relative_to: tuple[str, float, float] | None = None  # (row case, required ×, stretch ×) of another row
    t0: bool = False  # the same program placed to cut from t = 0


def targets() -> list[Target]:
    acc, cur = "kalman_acc_adaptive", "kalman_current_adaptive"
    rows = [Target("nominal", MOUSEHOLE, NOMINAL, acc, "kalman_acc", 10, 7)]
    rows += [Target(f"first mode {p:+d} %", MOUSEHOLE, Variation("first_mode", p), acc, "kalman_acc", 20, 10)
             for p in (-3, 3)]
    rows += [Target(f"first mode {p:+d} %", MOUSEHOLE, Variation("first_mode", p), acc, "kalman_acc", 40, 15)
             for p in (-5, 5)]
    rows += [Target("head mass +20 %", MOUSEHOLE, Variation("head_mass", 20), acc, "kalman_acc", 20, 10),
             Target("damping −30 %", MOUSEHOLE, Variation("damping", -30), acc, "kalman_acc", 15, 10),
             Target("first mode ramping −3 % over the cut", MOUSEHOLE, Variation("ramp", -3), acc, "kalman_acc",
                    25, 12),
             Target("current, nominal", MOUSEHOLE, NOMINAL, cur, "kalman_current")]
    rows += [Target(f"current, first mode {p:+d} %", MOUSEHOLE, Variation("first_mode", p), cur, "kalman_current",
                    relative_to=("current, nominal", 2.0, 1.3)) for p in (-3, 3)]
    for program in (MOUSEHOLE, CORNERS[1], CORNERS[4]):
        name = _program_name(program)
        rows += [Target(f"{name} after a rapid", program, NOMINAL, "kalman_acc", None),
                 Target(f"{name} cutting from t = 0", program, NOMINAL, "kalman_acc", None,
                        relative_to=(f"{name} after a rapid", 1.5, 1.1), t0=True)]
    rows += [Target(f"{_program_name(c)}, first mode −3 %", c, Variation("first_mode", -3), acc, "kalman_acc", 25, 12)
             for c in CORNERS]
    return rows


def _program_name(program: tuple[str, float | None, float]) -> str:
    kind, radius, feed = program
    return f"mousehole {feed:g} m/min" if kind == "mousehole" else f"corner r = {radius:g} mm {feed:g} m/min"


def _case(target: Target, strategy: str) -> Case:
    kind, radius, feed = target.program
    return Case("robustness bench", kind, strategy, feed_m_min=feed, radius_mm=radius,
                variation=target.machine.label, at_mm=T0_PLACEMENT[kind] if target.t0 else (0.0, 0.0))


def accuracy_rows_robust(config: MachineConfig | None = None,
                         progress: Callable[[str], None] = lambda message: None, jobs: int = 2,
                         ) -> list[dict[str, Any]]:
    """Run every target (grouped per program and machine, on `jobs` workers) and one row per target."""
    config = accuracy_config() if config is None else config
    rows = targets()
    for strategy in sorted({s for t in rows for s in (t.strategy, t.fixed) if s}):
        ensure_models(config, strategy, progress=progress)
    groups: dict[tuple[Any, ...], list[Case]] = {}
    machines: dict[tuple[Any, ...], MachineConfig] = {}
    for t in rows:
        key = (*t.program, t.t0, t.machine)
        first = _case(t, "none")
        machines.setdefault(key, with_scenario(config, t.machine.scenario(config, cut_window_s(first, config))))
        for strategy in (t.strategy, t.fixed):
            if strategy and _case(t, strategy) not in groups.setdefault(key, []):
                groups[key].append(_case(t, strategy))
    results = {r.case.key: r for r in run_groups([(groups[k], machines[k]) for k in groups], jobs=jobs,
                                                 progress=lambda n: progress(f"{n} run(s) done"))}
    out: dict[str, dict[str, Any]] = {}
    for t in rows:
        out[t.case] = _row(t, results[_case(t, t.strategy).key],
                           results[_case(t, t.fixed).key] if t.fixed else None, out)
    return list(out.values())


def _row(t: Target, result: CaseResult, fixed: CaseResult | None, done: dict[str, dict[str, Any]],
         ) -> dict[str, Any]:
    required, stretch, note = t.required_um, t.stretch_um, ""
    if t.relative_to is not None:
        reference, r_factor, s_factor = t.relative_to
        base = done[reference]["ours_um"]
        required, stretch = round(r_factor * base, 2), round(s_factor * base, 2)
        note = f"≤ {r_factor:g}× / {s_factor:g}× of '{reference}' ({base:.1f} µm)"
    ours = result.max_m * UM
    row: dict[str, Any] = {"case": t.case, "strategy": t.strategy, "ours_um": ours,
                           "fixed_um": None if fixed is None else fixed.max_m * UM,
                           "required_um": required, "stretch_um": stretch, "note": note,
                           **judge(f"robustness: {t.case}, {t.strategy}", ours, upper=required, digits=2)}
    if required is None:
        row.update(result="reported", met_stretch=None)
    else:
        met, met_stretch = ours <= required, stretch is not None and ours <= stretch
        row.update(result="pass (stretch)" if met and met_stretch else ("pass" if met else "FAIL"),
                   met_stretch=met_stretch)
    return row
