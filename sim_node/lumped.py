"""An independent lumped mass–spring model of the gantry (drives locked), for checking the MuJoCo model.

Written from the configuration and the paper's Fig. 2/3 by hand, in absolute coordinates, with no MJCF:
every guide and bending spring acts along one machine axis, so the locked structure splits into three
chains of point masses (the nodes that move together along that axis):
    x: ground(main bridge, X drive locked) ─c_x(a)─ [x- and z-mode bodies: m_x(a)] ─c_yx─ [Y slide] ─c_zx─ [Z slide]
    y: ground ─c_gy─ [bridge m_B + Y slide (Y drive locked)] ─c_zy─ [Z slide]
    z: ground ─c_gz─ [main + x-mode body: m_B − m_z(a)] ─c_z(a)─ [z-mode body m_z(a)] ─c_yz─ [Y + Z slides]
Frequencies: eigenvalues of M⁻¹K per chain, f = √λ / 2π.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

from hybridpos.config import PlantConfig


def _chain_hz(masses_kg: list[float], springs_n_m: list[float]) -> np.ndarray:
    """Frequencies of a chain ground ─k0─ m0 ─k1─ m1 ─ … (spring i joins node i−1, or ground, to node i)."""
    n = len(masses_kg)
    k = np.zeros((n, n))
    for i, c in enumerate(springs_n_m):
        k[i, i] += c
        if i:
            k[i - 1, i - 1] += c
            k[i - 1, i] -= c
            k[i, i - 1] -= c
    omega2 = scipy.linalg.eigh(k, np.diag(masses_kg), eigvals_only=True)
    return np.asarray(np.sqrt(omega2) / (2 * np.pi), dtype=float)


def lumped_frequencies_hz(plant: PlantConfig, y_m: float) -> dict[str, np.ndarray]:
    """Per machine axis, the undamped frequencies (Hz) of the locked structure with the Y slide at y."""
    if plant.structure != "flexible" or plant.z_slide_model != "condensed":
        raise ValueError("the lumped model describes the flexible structure with the condensed Z slide")
    b, g = plant.bridge, plant.guides
    q = b.q(y_m)
    m_x, m_z = b.horizontal.modal_mass_kg / q, b.vertical.modal_mass_kg / q
    c_x, c_z = b.horizontal.stiffness_n_m / q, b.vertical.stiffness_n_m / q
    my, mz = plant.y_slide.mass_kg, plant.z_slide.mass_kg
    return {
        "x": _chain_hz([m_x, my, mz], [c_x, g.y_slide_x.stiffness_n_m, g.z_slide_x.stiffness_n_m]),
        "y": _chain_hz([b.mass_kg + my, mz], [g.gantry_y.stiffness_n_m, g.z_slide_y.stiffness_n_m]),
        "z": _chain_hz(
            [b.mass_kg - m_z, m_z, my + mz], [g.gantry_z.stiffness_n_m, c_z, g.y_slide_z.stiffness_n_m]
        ),
    }
