"""Discrete-time state-space model of one axis, and its model files (ROS-free).

    x_{k+1} = A x_k + B u_k,     y_k = C x_k + D u_k,     sample period T = `period_s`.

A model file is a pair `<stem>.npz` (the matrices, saved and loaded with allow_pickle=False) and
`<stem>.yaml` (metadata: axis, signal, period, order, input/output names, fit %, plant config hash, and
extra numbers such as the fitted Stribeck parameters). The YAML ends with a `checksum` (sha256 over the
matrices and every other metadata entry), so the two files belong together: an .npz swapped with another
axis' or an edited YAML is refused, and since the metadata names axis and signal, a pair renamed to another
axis fails the axis check. `load_model` refuses a pair without checksum or whose checksum differs, a model
made for another period, axis, signal or plant configuration, with other input or output names than asked
for, with non-finite numbers or an unstable A (spectral radius >= 1), naming the file and what is wrong. A model
identified on a variation of this plant configuration (`identify --scenario`, DESIGN §10: its
`nominal_config_hash` is this one) is accepted.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numba
import numpy as np
import yaml

from hybridpos.errors import BadInputError

MODEL_FORMAT = 1  # the checksum was added without a format change: readers that ignore it still read the files
CHECKSUM_KEY = "checksum"
_MATRICES = ("A", "B", "C", "D")
_LAYOUT_KEYS = ("format", "period_s", "order", "inputs", "outputs", CHECKSUM_KEY)


class ModelFileError(BadInputError):
    """A model file is missing, unreadable, or made for another period, axis, signal or plant."""


@dataclass(frozen=True)
class StateSpaceModel:
    """(A, B, C, D) with period T, named inputs and outputs, and free-form metadata."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    period_s: float
    input_names: tuple[str, ...]
    output_names: tuple[str, ...]
    metadata: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        n, m, p = self.A.shape[0], self.B.shape[1], self.C.shape[0]
        shapes = {"A": (n, n), "B": (n, m), "C": (p, n), "D": (p, m)}
        for name, shape in shapes.items():
            if getattr(self, name).shape != shape:
                raise ValueError(f"{name} has shape {getattr(self, name).shape}, expected {shape}")
        if len(self.input_names) != m or len(self.output_names) != p:
            raise ValueError(f"{m} inputs / {p} outputs but names {self.input_names} / {self.output_names}")

    @property
    def order(self) -> int:
        return int(self.A.shape[0])

    def output_index(self, name: str) -> int:
        return self.output_names.index(name)

    def simulate(self, u: np.ndarray, x0: np.ndarray | None = None) -> np.ndarray:
        """Outputs y_k for inputs u of shape (N, m), from x_0 = x0 (default 0); shape (N, p)."""
        u = np.ascontiguousarray(np.asarray(u, dtype=float).reshape(len(u), -1))
        x = np.zeros(self.order) if x0 is None else np.array(x0, dtype=float)
        A, B, C, D = (np.ascontiguousarray(M, dtype=float) for M in (self.A, self.B, self.C, self.D))
        return np.asarray(_simulate(A, B, C, D, u, x))

    def frequency_response(self, frequency_hz: np.ndarray) -> np.ndarray:
        """G(e^{jωT}) = C (e^{jωT} I − A)^{-1} B + D, shape (len(f), p, m)."""
        eye = np.eye(self.order)
        z = np.exp(2j * np.pi * np.asarray(frequency_hz, dtype=float) * self.period_s)
        return np.array([self.C @ np.linalg.solve(zk * eye - self.A, self.B) + self.D for zk in z])

    def natural_frequencies_hz(self) -> np.ndarray:
        """Undamped natural frequencies of the poles (s = ln(z)/T), ascending, one per conjugate pair."""
        s = np.log(np.linalg.eigvals(self.A).astype(complex)) / self.period_s
        s = s[s.imag >= 0]
        return np.sort(np.abs(s) / (2 * np.pi))

    def with_metadata(self, **items: Any) -> StateSpaceModel:
        return StateSpaceModel(self.A, self.B, self.C, self.D, self.period_s, self.input_names,
                               self.output_names, {**self.metadata, **items})


def model_stem(axis: str, signal: str, at_y_m: float | None = None) -> str:
    """File stem of a model: `axis_x_acc`, or `axis_x_acc_y+0.800` for a model made at y = 0.8 m."""
    return f"axis_{axis}_{signal}" + ("" if at_y_m is None else f"_y{at_y_m:+.3f}")


def default_model_dir(config_hash: str) -> Path:
    """The model cache for one plant configuration: $HYBRIDPOS_CACHE (default ~/.cache/hybridpos)/models/<hash>."""
    root = Path(os.environ.get("HYBRIDPOS_CACHE", Path.home() / ".cache" / "hybridpos"))
    return root / "models" / config_hash


def model_checksum(matrices: Mapping[str, np.ndarray], meta: Mapping[str, Any]) -> str:
    """sha256 over the matrices (name, shape, float64 bytes) and the metadata other than the checksum itself
    (canonical JSON of the YAML as read back)."""
    digest = hashlib.sha256()
    for name in _MATRICES:
        matrix = np.ascontiguousarray(matrices[name], dtype="<f8")
        digest.update(f"{name}{matrix.shape}".encode())
        digest.update(matrix.tobytes())
    digest.update(json.dumps({k: v for k, v in meta.items() if k != CHECKSUM_KEY}, sort_keys=True).encode())
    return f"sha256:{digest.hexdigest()}"


def save_model(model: StateSpaceModel, directory: Path, stem: str) -> Path:
    """Write `<stem>.npz` and `<stem>.yaml` (with the checksum tying them) in `directory`; returns the .npz path."""
    directory.mkdir(parents=True, exist_ok=True)
    npz = directory / f"{stem}.npz"
    matrices: dict[str, np.ndarray] = {name: np.asarray(getattr(model, name), dtype=float) for name in _MATRICES}
    meta = {"format": MODEL_FORMAT, "period_s": float(model.period_s), "order": model.order,
            "inputs": list(model.input_names), "outputs": list(model.output_names),
            **{k: v for k, v in _plain(model.metadata).items() if k != CHECKSUM_KEY}}
    text = yaml.safe_dump(meta, sort_keys=False)
    text += yaml.safe_dump({CHECKSUM_KEY: model_checksum(matrices, yaml.safe_load(text))})
    np.savez(npz, **matrices)  # type: ignore[arg-type]  # numpy's stub types **kwds as its `allow_pickle`
    (directory / f"{stem}.yaml").write_text(text)
    return npz


def read_model(path: Path, *, identify_hint: str = "identify again") -> StateSpaceModel:
    """The model of a file pair (`path` = the .npz or its stem) whose checksum holds, with finite numbers and a
    stable A; ModelFileError otherwise (`identify_hint` says what to do)."""
    npz, meta_path = path.with_suffix(".npz"), path.with_suffix(".yaml")
    for p in (npz, meta_path):
        if not p.is_file():
            raise ModelFileError(f"{p}: model file not found (run `hybridpos identify` first)")
    try:
        meta = yaml.safe_load(meta_path.read_text())
        with np.load(npz, allow_pickle=False) as data:
            mats = {name: np.array(data[name], dtype=float) for name in _MATRICES}
    except (OSError, ValueError, KeyError, yaml.YAMLError) as exc:
        raise ModelFileError(f"{npz}: cannot read model ({exc}); {identify_hint}") from None
    if not isinstance(meta, dict) or meta.get("format") != MODEL_FORMAT:
        raise ModelFileError(f"{meta_path}: not a model metadata file of format {MODEL_FORMAT}")
    if CHECKSUM_KEY not in meta:
        raise ModelFileError(f"{meta_path}: no checksum tying it to {npz.name} (written by a hybridpos older than "
                             f"the checksum, or not by hybridpos); {identify_hint}")
    if meta[CHECKSUM_KEY] != model_checksum(mats, meta):
        raise ModelFileError(f"{npz} and {meta_path.name} do not belong together (checksum mismatch: one of them "
                             f"was replaced or edited); {identify_hint}")
    for name, matrix in mats.items():
        if not np.all(np.isfinite(matrix)):
            raise ModelFileError(f"{npz}: matrix {name} holds {int(np.sum(~np.isfinite(matrix)))} non-finite "
                                 f"values; {identify_hint}")
    try:
        model = StateSpaceModel(mats["A"], mats["B"], mats["C"], mats["D"], float(meta["period_s"]),
                                tuple(meta["inputs"]), tuple(meta["outputs"]),
                                {k: v for k, v in meta.items() if k not in _LAYOUT_KEYS})
    except (ValueError, KeyError, TypeError) as exc:
        raise ModelFileError(f"{npz}: inconsistent model ({exc}); {identify_hint}") from None
    radius = float(np.max(np.abs(np.linalg.eigvals(model.A)))) if model.order else 0.0
    if not radius < 1.0:
        raise ModelFileError(f"{npz}: unstable model (spectral radius of A = {radius:.6g} >= 1); {identify_hint}")
    return model


def load_model(path: Path, *, period_s: float, axis: str, signal: str, config_hash: str,
               at_y_m: float | None = None, inputs: Sequence[str] | None = None,
               outputs: Sequence[str] | None = None) -> StateSpaceModel:
    """Read a model file pair (`path` = the .npz or its stem, see `read_model`) and check it fits this run:
    period, axis, signal, plant configuration, the y it was made at (None: the centre model) and, when given,
    the input and output names."""
    hint = (f"identify again (hybridpos identify --signal {signal} --axis {axis}"
            + ("" if at_y_m is None else f" --at-y-m {at_y_m:g}") + f" --model-dir {path.parent})")
    model = read_model(path, identify_hint=hint)
    npz = path.with_suffix(".npz")
    expected = {"axis": axis, "signal": signal, "plant_config_hash": config_hash}
    if model.metadata.get("nominal_config_hash") == config_hash:  # identified on a variation of this machine
        expected.pop("plant_config_hash")
    for key, want in expected.items():
        if model.metadata.get(key) != want:
            raise ModelFileError(f"{npz}: model was made for {key} = {model.metadata.get(key)!r}, this run needs "
                                 f"{want!r}; identify again for this configuration")
    made_at = model.metadata.get("at_y_m")
    same_y = made_at is None if at_y_m is None else made_at is not None and abs(float(made_at) - at_y_m) <= 5e-4
    if not same_y:
        raise ModelFileError(f"{npz}: model was made at y = {made_at} m, this file name says y = {at_y_m} m "
                             f"(None: the centre model); {hint}")
    if abs(model.period_s - period_s) > 1e-12:
        raise ModelFileError(f"{npz}: model period {model.period_s} s differs from the control period "
                             f"{period_s} s; identify again")
    for kind, names, want_names in (("inputs", model.input_names, inputs), ("outputs", model.output_names, outputs)):
        if want_names is not None and names != tuple(want_names):
            raise ModelFileError(f"{npz}: model {kind} are {', '.join(names)}; a {signal} model for axis {axis} "
                                 f"has {', '.join(want_names)}; {hint}")
    return model


def read_model_metadata(path: Path) -> dict[str, Any]:
    """The metadata of the model file pair `path` (.npz, .yaml or stem); empty when there is none."""
    meta_path = path.with_suffix(".yaml")
    try:
        meta = yaml.safe_load(meta_path.read_text())
    except (OSError, yaml.YAMLError):
        return {}
    return meta if isinstance(meta, dict) else {}


def _plain(value: Any) -> Any:
    """Metadata as YAML-safe builtins (numpy scalars and arrays become floats and lists)."""
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple, np.ndarray)):
        return [_plain(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


@numba.njit(cache=True, nogil=True)
def _simulate(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray, u: np.ndarray,
              x: np.ndarray) -> np.ndarray:
    """StateSpaceModel.simulate's recursion, compiled: y_k = C x_k + D u_k, x_k+1 = A x_k + B u_k (x updated)."""
    n, m, p = A.shape[0], B.shape[1], C.shape[0]
    y = np.empty((u.shape[0], p))
    x_next = np.empty(n)
    for k in range(u.shape[0]):
        for i in range(p):
            y[k, i] = _dot(C[i], x, n) + _dot(D[i], u[k], m)
        for i in range(n):
            x_next[i] = _dot(A[i], x, n) + _dot(B[i], u[k], m)
        x[:] = x_next
    return y


@numba.njit(cache=True, nogil=True, inline="always")
def _dot(a: np.ndarray, b: np.ndarray, count: int) -> float:
    total = 0.0
    for j in range(count):
        total += a[j] * b[j]
    return total
