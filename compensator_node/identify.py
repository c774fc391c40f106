"""System identification of one axis (ROS-free math): measurement signals, subspace fit, model order, fits.

What the identification *runs* do to a plant (excitation, friction runs, validation, the mousehole) lives in
hybridpos.identification, which calls this module; the Kalman strategies use the same signal definitions.

Signals per cycle k (command segment k covers [t_k, t_k+1]; sensors stamped t_k), `axis_record`:
      u_k = (a*(t_k+1), v*(t_k+1))                          commanded acceleration and velocity, end of
                                                            segment k
      y_lin = scale − p*(t_k);  y_acc = specific force − a*(t_k) (− g on z);
      y_cur = current − F_fit(v_scale)/K_M (stribeck_fit.friction_current_a);  y_err = tcp_true(t_k) − p*(t_k)
    (PVA in error coordinates: the loop is translation invariant, so position enters through the outputs'
    reference; velocity is an input because the error has a part ∝ v* (a lag; the drives sampling the
    command at the start of each physics step is one candidate, not verified): on the x axis of the reference
    plant a* alone validates at 87 % on y_err, (a*, v*) at 99.5 %, (a*, F_fit(v*)) at 88 %, so it is not the
    friction slope), means removed.
Model (`fit_model`): PO-MOESP (compensator_node.subspace) with `block_rows`; every order up to `max_order` is
realised and simulated on the validation run; the smallest order within `order_tolerance_percent` of the best
mean fit is kept, then refined by PEM (compensator_node.pem) and kept if validation improves. NRMSE fit % per
output on the validation and identification runs go to the metadata (`fit_percent`).
Disturbance model for the Kalman filter (kalman_strategy): a quasi-static force, d metres of displacement of
carriage and TCP together (columns on y_lin and y_err), and a bias on the second output.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from compensator_node.model_store import INPUT_NAMES, OUTPUT_NAMES
from compensator_node.pem import pem_refine
from compensator_node.statespace import StateSpaceModel
from compensator_node.stribeck_fit import StribeckParams, friction_current_a
from compensator_node.subspace import Moesp, nrmse_fit_percent
from hybridpos.contract import AXES, GRAVITY_M_S2

SIGNALS = ("acc", "current")


@dataclass(frozen=True)
class IdentificationSettings:
    block_rows: int = 40
    max_order: int = 12
    order_tolerance_percent: float = 0.5
    excitation_s: float = 5.0
    validation_s: float = 3.0
    rise_s: float = 0.006  # smoothed-step duration: excites up to ≈ 1/rise_s
    dwell_s: tuple[float, float] = (0.02, 0.15)
    current_fraction: float = 0.4  # peak current / limit < 0.5
    travel_margin_m: float = 0.02
    friction_speeds: int = 10
    friction_min_speed_m_s: float = 0.003
    friction_hold_s: float = 0.3  # constant-velocity time per speed and direction
    friction_min_pass_s: float = 0.1  # the shortest hold of one pass (the travel limits the top speed)
    friction_ramp_s: float = 0.15  # shortest ramp to and from each speed
    friction_acceleration_m_s2: float = 20.0  # highest ramp acceleration (capped by the current budget)
    seed: int = 1
    # the v column's DC gain from the ±v0 runs' means (constrain_velocity_dc_gain); off = as fitted
    velocity_dc_from_both_runs: bool = False
    refine_pem: bool = True  # PEM after MOESP (kept only if validation improves)


# fields of IdentificationSettings that act on the model fit only (not on the excitation runs): fits that differ in
# nothing else can share one measurement (hybridpos.identification.identify_axis_fits)
FIT_ONLY_FIELDS = ("max_order", "order_tolerance_percent", "velocity_dc_from_both_runs", "refine_pem")


@dataclass(frozen=True)
class AxisRecord:
    """Per cycle of one run: inputs u (N, 2) and outputs y (N, 3) before mean removal."""

    u: np.ndarray
    y: np.ndarray


@dataclass(frozen=True)
class AxisIdentification:
    model: StateSpaceModel
    stribeck: StribeckParams | None
    fit_percent: dict[str, float]  # validation run, per output
    records: dict[str, AxisRecord] = field(default_factory=dict)  # per run (identification, validation, ...)


def axis_record(ends: np.ndarray, sensors: Any, axis: int, signal: str, stribeck: StribeckParams | None,
                motor_constant_n_a: float, standstill_m_s: float) -> AxisRecord:
    """The record of a run: per cycle k the command's end conditions `ends` (K, 6, 3) = [p, v, a at t_k;
    p, v, a at t_k+1] of the three axes, and the sensors stamped t_k (`sensors`: arrays (K, 3) scale_position_m,
    scale_velocity_m_s, specific_force_m_s2, drive_current_a and tcp_true_m (K, n, 3), as sim_node's PlantRun)."""
    seg_p, seg_a = ends[:, 0, axis], ends[:, 2, axis]
    u = np.column_stack([ends[:, 5, axis], ends[:, 4, axis]])
    scale = sensors.scale_position_m[:, axis]
    err = sensors.tcp_true_m[:, -1, axis] - seg_p
    if signal == "acc":
        second = sensors.specific_force_m_s2[:, axis] - seg_a
        second -= GRAVITY_M_S2 if AXES[axis] == "z" else 0.0
    else:
        assert stribeck is not None
        second = sensors.drive_current_a[:, axis] - friction_current_a(
            sensors.scale_velocity_m_s[:, axis], stribeck, motor_constant_n_a, standstill_m_s)
    return AxisRecord(u, np.column_stack([scale - seg_p, second, err]))


def fit_model(ident: AxisRecord, valid: AxisRecord, period_s: float, signal: str,
              settings: IdentificationSettings, progress: Callable[[str], None], moesp: Moesp | None = None,
              ) -> tuple[StateSpaceModel, dict[str, dict[str, float]]]:
    """The model of the identification run `ident`, validated on `valid`, and its fits; `moesp` is the
    identification run's subspace decomposition when already made (`identification_moesp`)."""
    names = OUTPUT_NAMES[signal]
    u_i, y_i = ident.u - ident.u.mean(axis=0), ident.y - ident.y.mean(axis=0)
    u_v, y_v = valid.u - valid.u.mean(axis=0), valid.y - valid.y.mean(axis=0)
    moesp = identification_moesp(ident, settings) if moesp is None else moesp
    burn = settings.block_rows

    def validation_fit(model: StateSpaceModel) -> float:
        if np.max(np.abs(np.linalg.eigvals(model.A))) >= 1.0:
            return -np.inf
        return float(np.mean(nrmse_fit_percent(y_v[burn:], model.simulate(u_v)[burn:])))

    target = velocity_dc_target(ident, valid) if settings.velocity_dc_from_both_runs else None

    def shaped(model: StateSpaceModel) -> StateSpaceModel:  # every candidate under the DC constraint, if set
        return model if target is None else constrain_velocity_dc_gain(model, target)

    candidates = {n: shaped(moesp.model(n, period_s, INPUT_NAMES, names)) for n in range(1, settings.max_order + 1)}
    scores = {n: validation_fit(m) for n, m in candidates.items()}
    best = max(scores.values())
    order = min(n for n, s in scores.items() if s >= best - settings.order_tolerance_percent)
    model = candidates[order]
    progress(f"  MOESP order {order} (singular-value suggestion {moesp.suggested_order(settings.max_order)}), "
             f"validation fit {scores[order]:.2f} %")
    if settings.refine_pem:
        refined = shaped(pem_refine(model, u_i, y_i, burn_in=burn))
        if validation_fit(refined) > scores[order]:
            model = refined
        progress(f"  after PEM: validation fit {validation_fit(model):.2f} %")
    fits = fit_percent(model, ident, valid, burn, names)
    meta = {"order": order, "singular_values": moesp.singular_values[:2 * settings.max_order].tolist()}
    return model.with_metadata(**meta), fits


def identification_moesp(ident: AxisRecord, settings: IdentificationSettings) -> Moesp:
    """PO-MOESP of the identification run (means removed), shared by fits that differ only in how they use it."""
    return Moesp(ident.u - ident.u.mean(axis=0), ident.y - ident.y.mean(axis=0), settings.block_rows)


def fit_percent(model: StateSpaceModel, ident: AxisRecord, valid: AxisRecord, burn: int,
                names: tuple[str, ...]) -> dict[str, dict[str, float]]:
    """NRMSE fit % per output on both runs (means removed, the first `burn` samples skipped)."""
    out = {}
    for name, r in (("identification", ident), ("validation", valid)):
        u, y = r.u - r.u.mean(axis=0), r.y - r.y.mean(axis=0)
        out[name] = dict(zip(names, nrmse_fit_percent(y[burn:], model.simulate(u)[burn:]).tolist()))
    return out


def velocity_dc_target(ident: AxisRecord, valid: AxisRecord) -> np.ndarray:
    """g* = (ȳ(+v0) − ȳ(−v0)) / (v̄(+v0) − v̄(−v0)): the DC gain of v per output from the two runs' means."""
    return np.asarray((ident.y.mean(axis=0) - valid.y.mean(axis=0)) / (ident.u[:, 1].mean() - valid.u[:, 1].mean()),
                      dtype=float)


def constrain_velocity_dc_gain(model: StateSpaceModel, target: np.ndarray, input_name: str = "v_cmd",
                               ) -> StateSpaceModel:
    """The model with the DC gain of input `v_cmd` set to `target` (one value per output) by `with_dc_gain`.

    Why: each run holds one velocity (+v0 or −v0) and its means are removed, so the records say almost
    nothing about the gain at DC; the fitted models put slow poles there at will (on the x axis at y = −0.8 m
    anything from −600 to +360 µm/(m/s) on y_err − y_lin, depending on the order). The two runs' means differ
    by the DC response to 2 v0, which fixes it: g* = (ȳ(+v0) − ȳ(−v0)) / (2 v0)."""
    return with_dc_gain(model, input_name, target).with_metadata(velocity_dc_constrained=True)


def dc_gain(model: StateSpaceModel, input_name: str) -> np.ndarray:
    """G(1) = C (I − A)⁻¹ b + d of one input column, one value per output."""
    j = model.input_names.index(input_name)
    return np.asarray(model.C @ np.linalg.solve(np.eye(model.order) - model.A, model.B[:, j]) + model.D[:, j])


def with_dc_gain(model: StateSpaceModel, input_name: str, target: np.ndarray) -> StateSpaceModel:
    """The model with the DC gain of one input set to `target` by the smallest change of its B column:
    b ← b + M⁺ (g* − M b − d),  M = C (I − A)⁻¹  (G(1) = M b + d)."""
    j = model.input_names.index(input_name)
    M = model.C @ np.linalg.inv(np.eye(model.order) - model.A)
    B = model.B.copy()
    B[:, j] += np.linalg.pinv(M) @ (np.asarray(target, dtype=float) - M @ B[:, j] - model.D[:, j])
    return StateSpaceModel(model.A, B, model.C, model.D, model.period_s, model.input_names, model.output_names,
                           dict(model.metadata))
