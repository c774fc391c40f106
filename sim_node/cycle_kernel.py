"""The physics steps of one control cycle as compiled code: drives, Stribeck drop and `mj_step`, no Python per step.

`run_cycle` evaluates, at every physics step i of the cycle, exactly the float operations of the law in
sim_node.drives (velocity-loop PI with clamped integral, current limit, first-order current loop whose mean
over the step is the applied current) and of the explicit Stribeck drop (sim_node.friction), writes them to
MuJoCo's `ctrl` and `qfrc_applied`, and calls MuJoCo's C `mj_step` on the model and data addresses, all in
one numba-compiled loop (the same `libmujoco` the Python bindings use, so the same model and state). After
each step it keeps the accelerometer's specific force (MuJoCo's sensors describe the state before the step)
and the focal point of the step before; `mj_kinematics` gives the last one. Compiled once per machine
(numba's on-disk cache next to this file).
"""

from __future__ import annotations

import math
import os
from typing import Any

import llvmlite.binding
import mujoco
import numba
import numpy as np
from numba import types

_LIBRARY = next(f for f in sorted(os.listdir(os.path.dirname(mujoco.__file__))) if f.startswith("libmujoco.so"))
llvmlite.binding.load_library_permanently(os.path.join(os.path.dirname(mujoco.__file__), _LIBRARY))
# const mjModel*, mjData*: passed as their addresses (MjModel._address, MjData._address)
_mj_step: Any = types.ExternalFunction("mj_step", types.void(types.intp, types.intp))
_mj_kinematics: Any = types.ExternalFunction("mj_kinematics", types.void(types.intp, types.intp))

# columns of the gain table (one row per axis), as sim_node.drives.CascadeDrives fills it
KV, KVP, KI_DT, ALPHA, MEAN, LIMIT, VFF, AFF = range(8)
# rows of the friction table (one column per axis): F_S − F_k, 1 / v_St, δ
DROP, INV_VST, DELTA = range(3)
# rows of the drive state (one column per axis): velocity-loop integral, motor current (A)
INTEGRAL, CURRENT = range(2)


@numba.njit(cache=True, nogil=True)
def run_cycle(model: int, data: int, qpos: np.ndarray, qvel: np.ndarray, ctrl: np.ndarray, applied: np.ndarray,
              sensordata: np.ndarray, site_xpos: np.ndarray, tcp_site: int, drive_qpos: np.ndarray,
              drive_dof: np.ndarray, command: np.ndarray, gains: np.ndarray, friction: np.ndarray,
              state: np.ndarray, acc_out: np.ndarray, tcp_out: np.ndarray) -> bool:
    """The n physics steps of one cycle under `command` ((3n, 3): p, v, a at every step start, stacked);
    updates `state` in place, fills acc_out and tcp_out (n, 3). False when the state is no longer finite."""
    n = acc_out.shape[0]
    for i in range(n):
        for a in range(3):
            p, v = qpos[drive_qpos[a]], qvel[drive_dof[a]]
            ref = gains[a, VFF] * command[n + i, a] + gains[a, KV] * command[i, a]
            ff = gains[a, AFF] * command[2 * n + i, a]
            limit = gains[a, LIMIT]
            e_v = ref - gains[a, KV] * p - v
            integral = min(max(state[INTEGRAL, a] + gains[a, KI_DT] * e_v, -limit), limit)
            state[INTEGRAL, a] = integral
            i_ref = min(max(gains[a, KVP] * e_v + integral + ff, -limit), limit)
            current = state[CURRENT, a]
            ctrl[a] = current + gains[a, MEAN] * (i_ref - current)
            state[CURRENT, a] = current + gains[a, ALPHA] * (i_ref - current)
            shape = 1.0 - math.exp(-((abs(v) * friction[INV_VST, a]) ** friction[DELTA, a]))
            applied[drive_dof[a]] = friction[DROP, a] * math.copysign(shape, v)
        _mj_step(model, data)
        for a in range(3):
            acc_out[i, a] = sensordata[a]
            if i:
                tcp_out[i - 1, a] = site_xpos[tcp_site, a]
    _mj_kinematics(model, data)
    for a in range(3):
        tcp_out[n - 1, a] = site_xpos[tcp_site, a]
    return bool(np.isfinite(qpos).all())


@numba.njit(cache=True, nogil=True)
def all_finite(values: np.ndarray) -> bool:
    return bool(np.isfinite(values).all())


@numba.njit(cache=True, nogil=True)
def within(p_m: np.ndarray, low_m: np.ndarray, high_m: np.ndarray) -> bool:
    """Every sampled position (n, 3) within [low, high] per axis."""
    for i in range(p_m.shape[0]):
        for a in range(3):
            if not low_m[a] <= p_m[i, a] <= high_m[a]:
                return False
    return True
