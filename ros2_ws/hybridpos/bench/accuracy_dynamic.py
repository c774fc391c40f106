"""The paper-case accuracy rows of `hybridpos bench accuracy` repeated with the dynamic scanner.

Scanner: `scanner.mode: dynamic` with the reference values of reference_machine.yaml (a 30 mm aperture galvo
head of the SCANLAB intelliSCAN/hurrySCAN 30 class with a focus shifter): natural frequency 800/800/200 Hz,
damping ratio 0.7, transport delay 50 µs, i.e. a tracking error τ + 2ζ/ω of 0.33 ms in x, y (1.2 ms in z).
Every row runs twice on the batch engine, without and with `scanner_precompensation` (the inverse scanner
model in compensator_node.precompensation); the uncompensated machine error (tcp_true) is given beside it.
Kalman models are the cache's: the scanner is not part of the plant config hash, so ideal and dynamic runs
share them. Required (bound rows of hybridpos.bench.bounds): with pre-compensation, each row meets the limit of
the same case with the ideal scanner (hybridpos.bench.accuracy_paper.paper_cases); `none`, which has no scanner
command, meets the calibration band on its plain figure.
"""

from __future__ import annotations

from typing import Any

from hybridpos.bench.accuracy_paper import paper_case_of
from hybridpos.bench.bounds import judge
from hybridpos.config import MachineConfig, load_config
from hybridpos.study.cases import Case, CaseResult
from hybridpos.study.runner import run_all

DYNAMIC = {"scanner": {"mode": "dynamic"}}


def accuracy_cases() -> list[tuple[str, Case]]:
    """(row name, case) of the accuracy table: mousehole and corners at the bridge centre."""
    rows = [("mousehole 21 m/min, none", Case("accuracy", "mousehole", "none")),
            ("mousehole 21 m/min, frequency_split order 1, 3 Hz", Case("accuracy", "mousehole", "frequency_split")),
            ("mousehole 21 m/min, kalman_acc", Case("accuracy", "mousehole", "kalman_acc")),
            ("mousehole 21 m/min, kalman_current", Case("accuracy", "mousehole", "kalman_current"))]
    rows += [(f"corner r = {r:g} mm at 21 m/min, kalman_acc", Case("accuracy", "corner", "kalman_acc", radius_mm=r))
             for r in (2.0, 5.0, 10.0, 20.0)]
    rows.append(("r18 corner at 50 m/min, kalman_acc",
                 Case("accuracy", "corner", "kalman_acc", feed_m_min=50.0, radius_mm=18.0)))
    return rows


def _bound(name: str, case: Case, plain: CaseResult, pre: CaseResult | None) -> dict[str, Any]:
    ideal = paper_case_of(case)
    assert ideal is not None, case.key
    figure = plain if pre is None else pre
    label = name + ("" if pre is None else ", pre-compensated")
    upper, lower = (None if m is None else round(m * 1e6, 6) for m in (ideal.required_m, ideal.lower_m))
    return judge(label, figure.max_m * 1e6, upper=upper, lower=lower, digits=2)


def _row(name: str, case: Case, plain: CaseResult, pre: CaseResult | None, config: MachineConfig) -> dict[str, Any]:
    sc = config.scanner
    return {"case": name, "scanner": f"dynamic {sc.natural_frequency_hz[0]:g} Hz, zeta {sc.damping_ratio[0]:g}, "
                                      f"delay {sc.delay_s * 1e6:g} us",
            "max_um": round(plain.max_m * 1e6, 2),
            "max_precompensated_um": None if pre is None else round(pre.max_m * 1e6, 2),
            "uncompensated_um": round(plain.max_true_m * 1e6, 1),
            "saturation_s": plain.saturation_s,
            "saturation_precompensated_s": None if pre is None else pre.saturation_s,
            **_bound(name, case, plain, pre)}


def accuracy_rows_dynamic(jobs: int = 2, config: MachineConfig | None = None) -> list[dict[str, Any]]:
    """One dict per accuracy row: max contour error with the dynamic scanner, without and with pre-compensation
    (µm), and the uncompensated machine figure. `none` has no scanner command to pre-compensate."""
    from hybridpos.model_cache import ensure_models

    config = config or load_config(overrides=DYNAMIC)
    named = accuracy_cases()
    for strategy in sorted({case.strategy for _, case in named}):
        ensure_models(config, strategy)
    pre = {case.key: Case(case.figure, case.program, case.strategy, case.feed_m_min, case.radius_mm,
                          case.cutoff_frequency_hz, case.filter_order, True)
           for _, case in named if case.strategy != "none"}
    results, _ = run_all([case for _, case in named] + list(pre.values()), config, friction_speeds_m_min=(),
                         jobs=jobs)
    return [_row(name, case, results[case.key], results[pre[case.key].key] if case.key in pre else None, config)
            for name, case in named]
