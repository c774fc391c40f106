"""Models of one axis with its structural mode moved in frequency, derived from the one identified model.

Why: a machine differs from the one identified (temperature, payload, wear, assembly) first of all in the
frequency of its lightly damped structural modes, and the Kalman estimate is very sensitive to it: on the
reference x axis (coupled bridge mode 15.9 Hz, ζ 0.078) every 0.1 % of mode frequency error costs ≈ 4 µm of
contour on the mousehole. compensator_node.adaptive runs a bank of these models and picks between them from the
data.

Structural modes (`structural_modes`): complex pole pairs λ of A whose continuous-time s = ln(λ)/T has a natural
frequency |s|/2π ≤ `max_frequency_hz` and a damping ratio −Re s/|s| ≤ `max_damping_ratio` (reference models: x
15.9 Hz, z 22.8 Hz; y none).

Member at frequency scale f (`moved_model`), in modal form A = V Λ V⁻¹, B_m = V⁻¹ B, C_m = C V:
    λ → exp(f s T)                    natural frequency × f, damping ratio kept;
    B_m row × f^−0.25                 (`RESIDUE_EXPONENT`) a base-excited mode q̈ + 2ζω q̇ + ω² q = −β ẍ has the
                                      residue −β/(2jω_d) at its pole, the displacement's residue going with 1/ω
                                      (f⁻¹); the coupled mode of the machine moves less (below);
    C_m column of the 2nd output × f²  acceleration (acc) or spring force (cur) of that displacement (∝ ω² q);
    then the velocity input's static gain restored to the identified one (identify.with_dc_gain): it comes from the
    ±v0 runs' means and the slow poles, not from the mode (the acceleration's static gain moves with the mode).
Chosen by measurement (kalman_acc's estimator on one member, batch engine, noise on, the plant's first bridge mode
−3 % / +3 %, max contour µm, mousehole 21 m/min and corner r5; the nominal model gives 169.6 / 90.4 and 158.2 on r5):
    residues kept (λ only), f = 0.97:                            146.3 / —
    B_m × f⁻², f = 0.97:                                         121.2 / —
    B_m × f⁻², 2nd output × f², f = 0.97 / 1.03:                  21.1 / 56.2
    the same, the velocity's static gain restored:               17.1 / 16.3,  r5 33.0
    B_m × f⁻¹, 2nd output × f², velocity's static gain:           8.9 /  8.8,  r5 17.3 (without the static gain
                                                                 restored 22.6 / —, r5 27.8; B_m × f⁻³: 26.6, r5 49.5)
    (mousehole ±5 % with f = 0.95 / 1.05: 14.7 / 13.6). kalman_current, f = 0.97 at −3 % / 1.03 at +3 %: 46.5 / 90.0
    (B_m × f⁻²: 48.8 / 141.3).
    The coupled mode is not quite a base-excited one: B_m × f^−0.5 matches the model identified on the −3 % plant
    better (its mode ×0.9726, residue on err ×1.013 and on acc ×0.958; f^−0.5 gives 1.014 / 0.959, f⁻¹ 1.028 /
    0.946) and its exact members are better (mousehole −5 % / +5 % 13.0 / 10.8, r5 12.4, r18 at 50 m/min 21.9,
    r2 22.1 µm against 14.7 / 13.6, 17.3, 29.6, 30.2), but in the adaptive bank it made the ramp −3 % 27.0 µm
    (memory 0.015–0.03 s: 26.8–28.6; with f⁻¹ 24.9) for corners r2–r20 18.5–8.9 µm and r18 at 50 m/min 27.7.
    In the bank with the tracker's drift correction (compensator_node.adaptive, memory 0.04 s), exponent
    −1 / −0.5 / −0.4 / −0.3 / −0.25 (this) / −0.2, at memory 0.025 s without the rate's low-pass except −0.25:
    r18 at 50 m/min −3 % 34.3 / 27.1 / 25.7 / 24.4 / 24.4 / 25.1 µm, ramp −3 % 18.3 / 20.4 / 20.9 / 21.4 / 19.3 /
    22.0, mousehole −3 % 16.1 / — / 17.5 / 17.7 / 11.6 / —; the corners gain most from a smaller exponent (r2 at
    −3 %: f⁻¹ 26.0, −0.3 23.8, −0.25 15.9 µm) and kalman_current_adaptive at ±3 % goes from 44.1 / 80.5 to
    66.0 / 47.0 µm (nominal 43.7).
Damping (the plant's bridge damping −30 %; its identified model D against the nominal one N, x axis): a member
with ζ × 0.866 (the ratio a model identified on the bridge-damping −30 % plant shows; its
response to a motion then matches that model's within 2 % from 3 to 80 Hz) gives 39.9 µm on that plant against
38.1 for the identified model (ζ × 0.6 / 0.7 / 0.8: 47.5 / 43.5 / 40.9 µm), while the model identified there
gives 8.9 µm (52.8 µm on the nominal plant): what it gets right is not the mode's response to the motion.
Measured on a fresh identification (fixed kalman_acc, mousehole: N 38.0 µm, D 8.5; D's x model alone in N's set
8.5, its y or z alone 38.0, so the x model carries it): D's mode 15.91 Hz ζ 0.068 against 15.87 Hz ζ 0.078; N
moved to f = 0.998–1.01 gives 37.5–51.6 (best at 1.001); keeping D's mode but with N's damping 43.9, N with
D's damping 52.3 (zeros of every channel kept: 39.5 µm). Moving one part of N's modal form towards D's (pole,
input row, output column of any one mode; the output column of the mode on err by 0.5 % or 0.5°, on lin by a
rotated deflection ±0.5–2°, on acc by a delay ±0.1–0.3 ms; its input row on a_cmd ±10 %, ±10°, on v_cmd ±2 %,
±2°) never went below 33.8 µm: N is a local optimum there in each of them, and D differs from it in a
coordinated way (D's modes 1–5 in N: 8.5; reverting any single part of modes 1–5 to N's: 8.1–1309 µm). The
difference the estimate shows is a 15.5 Hz ringing (N − D up to 53 µm) and the two steady-state estimators differ
in phase only (N over D at 15.5 Hz: scale path +1.15°, a steady 0.2 ms lead from 3 to 40 Hz; accelerometer path
−1.4°; input path −1.2°; gains within 0.5 %). Retuning N (σ_u 2e-4–2e-3, q_d, q_β; process noise on
v_cmd only) gave 34.0–53.5 µm (on a_cmd only: 232). So the family has one parameter, f.
"""

from __future__ import annotations

import numpy as np

from compensator_node.identify import dc_gain, with_dc_gain
from compensator_node.statespace import StateSpaceModel

MAX_FREQUENCY_HZ = 100.0
MAX_DAMPING_RATIO = 0.3
RESIDUE_EXPONENT = -0.25  # B_m row × f^RESIDUE_EXPONENT (module doc)


def continuous_poles(model: StateSpaceModel) -> tuple[np.ndarray, np.ndarray]:
    """(λ, s = ln(λ)/T) of A, complex."""
    lam = np.linalg.eigvals(model.A).astype(complex)
    return lam, np.log(lam) / model.period_s


def structural_modes(model: StateSpaceModel, max_frequency_hz: float = MAX_FREQUENCY_HZ,
                     max_damping_ratio: float = MAX_DAMPING_RATIO) -> list[tuple[float, float]]:
    """(natural frequency Hz, damping ratio) of each lightly damped pole pair, ascending in frequency."""
    _, s = continuous_poles(model)
    modes = [(abs(x) / (2 * np.pi), -x.real / abs(x)) for x in s if x.imag > 0]
    return sorted((f, z) for f, z in modes if f <= max_frequency_hz and z <= max_damping_ratio)


def moved_model(model: StateSpaceModel, frequency_scale: float, max_frequency_hz: float = MAX_FREQUENCY_HZ,
                max_damping_ratio: float = MAX_DAMPING_RATIO) -> StateSpaceModel:
    """The family member at frequency scale f (module doc); f = 1 is the model itself."""
    if frequency_scale == 1.0:
        return model
    T, f = model.period_s, frequency_scale
    lam, V = np.linalg.eig(model.A)
    V_inv = np.linalg.inv(V)
    B_m, C_m, lam = V_inv @ model.B, model.C.astype(complex) @ V, lam.astype(complex)
    second = 1  # the second output: the accelerometer or the current (compensator_node.identify.OUTPUT_NAMES)
    for i, s in enumerate(np.log(lam) / T):
        if abs(s.imag) == 0.0 or abs(s) / (2 * np.pi) > max_frequency_hz or -s.real / abs(s) > max_damping_ratio:
            continue
        lam[i] = np.exp(f * s * T)
        B_m[i] *= f**RESIDUE_EXPONENT
        C_m[second, i] *= f**2
    moved = StateSpaceModel((V @ np.diag(lam) @ V_inv).real, (V @ B_m).real, (C_m @ V_inv).real, model.D, T,
                            model.input_names, model.output_names, dict(model.metadata))
    velocity = model.input_names[1]
    return with_dc_gain(moved, velocity, dc_gain(model, velocity)).with_metadata(frequency_scale=f)


def accelerometer_lag_s(model: StateSpaceModel, frequency_hz: float) -> float:
    """The accelerometer's lag τ the model holds, at one frequency: with u_k = (a*, v*)(t_k+1) and
    y_acc = sf − a*(t_k), sf(t) = a_tcp(t − τ) = (a* + ë)(t − τ) gives e^(−jωτ) = (1 + G_acc)/(1 − ω² G_err),
    G the response to a consistent (a*, v* = a*/jω) motion (reference x model at its 15.9 Hz mode: 0.212 ms)."""
    w = 2 * np.pi * frequency_hz
    z = np.exp(1j * w * model.period_s)
    G = model.frequency_response(np.array([frequency_hz]))[0]
    total = z * (G[:, 0] + G[:, 1] / (1j * w))
    ratio = (1 + total[model.output_index("acc")]) / (1 - w**2 * total[model.output_index("err")])
    return float(-np.angle(ratio) / w)
