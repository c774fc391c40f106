"""Sweep specifications (`hybridpos sweep SPEC.yaml`): parsing, validation and expansion into cases.

A spec is a YAML mapping:

    search: grid              # grid (every combination) | random (`samples` draws)
    samples: 20               # random only: number of draws
    random_seed: 0            # random only: seed of the sampler
    config: ../reference_machine.yaml   # machine file (default: the reference machine), relative to the spec
    scenario: {...} | FILE    # config overrides for every case (same keys as the config)
    parameters:               # parameter -> list of values, or a range {min, max, num (grid) | log, integer}
      strategy: [none, frequency_split]
      program: [mousehole, {kind: corner, radius_mm: 5, leg_mm: 20}, {kind: file, path: my.ngc}]
      feed_m_min: [15, 21]
      at_mm: [[0, 0], [0, -250]]         # program placement (the bridge position is its y)
      cutoff_frequency_hz: {min: 1, max: 5, num: 3}
      filter_order: [1, 2]
      kalman_acc_input_std_m_s2: {min: 1e-4, max: 2e-3, num: 4, log: true}   # any Kalman tuning setting
      noise_enabled: [true]              # sensors.noise_enabled
      seed: [1, 2, 3]                    # sensors.seed
      config.plant.bridge.horizontal.frequency_hz: [15, 20]   # any config key, dotted
    bags: false               # true: an MCAP bag per case; or {parameter: [values]}: for the matching cases

A parameter that does not apply to a case is None in it (cut-off and order unless `frequency_split`; a
`kalman_acc_*` / `kalman_current_*` tuning unless a strategy on that signal; feed and placement for a program
file; the seed without noise), and cases that become equal are dropped, so a grid
never runs the same case twice. A case's id is a hash of everything that determines its result: its
parameters, the resolved configuration (scanner and scenario keys included) and the program text.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
import yaml
from pydantic import (
    AfterValidator,
    BeforeValidator,
    Field,
    TypeAdapter,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_validator,
)

from compensator_node.kalman_strategy import KalmanTuning
from compensator_node.registry import KALMAN_SIGNALS, STRATEGY_NAMES, validate
from compensator_node.strategy import SettingsError, StrategySettings, check_setting
from hybridpos.config import (
    DEFAULT_CONFIG,
    In,
    MachineConfig,
    Pair,
    Some,
    StrictModel,
    load_config,
    merge,
    nested,
    parse_yaml,
    validation_message,
)
from hybridpos.errors import BadInputError
from hybridpos.programs import LEG_MM, corner_gcode, mousehole_gcode

CONFIG_PREFIX = "config."
DEFAULT_FEED_M_MIN = 21.0
# result columns of a case's parameters (plus one `config.<key>` column per swept config key)
TUNING_PARAMETERS = tuple(f.name for f in fields(KalmanTuning))
PARAMETER_COLUMNS = ("strategy", "program", "program_kind", "corner_radius_mm", "leg_mm", "feed_m_min", "at_x_mm",
                     "at_y_mm", "cutoff_frequency_hz", "filter_order", *TUNING_PARAMETERS, "noise_enabled", "seed")


class SpecError(BadInputError):
    """A sweep spec is invalid; the message names the file and the key."""


Count = Annotated[int, In(0, math.inf)]
PositiveMm = Annotated[float, In(0.0, math.inf, "mm", lo_open=True)]


class Range(StrictModel):
    """Numeric range: `num` values lin/geometric-spaced for a grid, uniform/log-uniform draws for random."""

    min: float
    max: float
    num: Annotated[int, In(1, math.inf)] | None = None  # grid only
    log: bool = False
    integer: bool = False

    @model_validator(mode="after")
    def _check(self, info: ValidationInfo) -> Range:
        search = info.context["search"]
        if search == "grid" and self.num is None:
            raise ValueError("'{at}': a range for grid search needs 'num'")
        if search == "random" and self.num is not None:
            raise ValueError("'{at}': unknown key 'num' in a range for random search (allowed: min, max, log, integer)")
        if not self.min <= self.max or (self.log and not self.min > 0):
            raise ValueError(f"'{{at}}': needs min <= max{' and min > 0 (log)' if self.log else ''}, got "
                             f"{self.min:g}, {self.max:g}")
        return self

    def values(self) -> list[float | int]:
        assert self.num is not None
        values = (np.geomspace if self.log else np.linspace)(self.min, self.max, self.num)
        return sorted({round(float(v)) for v in values}) if self.integer else [float(v) for v in values]

    def draw(self, rng: np.random.Generator) -> float | int:
        u = rng.uniform(math.log(self.min), math.log(self.max)) if self.log else rng.uniform(self.min, self.max)
        value = math.exp(u) if self.log else u
        return round(value) if self.integer else float(value)


PROGRAM_KEYS = {"mousehole": ("kind",), "corner": ("kind", "radius_mm", "leg_mm"), "file": ("kind", "path")}


class ProgramChoice(StrictModel):
    """One program of the sweep: the mousehole or a corner (generated at the case's feed and placement) or a file
    (`path` relative to the spec, read into `name` and `text`)."""

    kind: Literal["mousehole", "corner", "file"]
    radius_mm: PositiveMm | None = None
    leg_mm: PositiveMm | None = None
    name: str = ""  # file programs: the file name
    text: str = ""  # file programs: the G-code

    @model_validator(mode="before")
    @classmethod
    def _read(cls, raw: Any, info: ValidationInfo) -> Any:
        entry = {"kind": raw} if isinstance(raw, str) else raw
        kind = entry.get("kind") if isinstance(entry, dict) else None
        if kind not in PROGRAM_KEYS:
            raise ValueError(f"'{{at}}' = {raw!r} must be mousehole, {{kind: corner, radius_mm: R[, leg_mm: L]}} "
                             "or {kind: file, path: FILE}")
        unknown = [k for k in entry if k not in PROGRAM_KEYS[kind]]
        if unknown:
            raise ValueError(f"unknown key '{{at}}.{unknown[0]}' for a {kind} "
                             f"(allowed: {', '.join(PROGRAM_KEYS[kind])})")
        if kind == "corner":
            return {"leg_mm": LEG_MM, **entry}
        if kind == "file":
            if not isinstance(entry.get("path"), str):
                raise ValueError("'{at}': a file program needs 'path' (relative to the spec)")
            path = info.context["path"].parent / entry["path"]
            try:
                return {"kind": kind, "name": path.name, "text": path.read_text()}
            except OSError as exc:
                raise ValueError(f"'{{at}}.path': cannot read {path} ({exc.strerror})") from None
        return entry

    @model_validator(mode="after")
    def _check_corner(self) -> ProgramChoice:
        if self.kind == "corner" and self.radius_mm is None:
            raise ValueError("'{at}': a corner needs 'radius_mm'")
        if self.kind == "corner" and not self.radius_mm < self.leg_mm:  # type: ignore[operator]
            raise ValueError(f"'{{at}}': radius_mm = {self.radius_mm:g} must be below leg_mm = {self.leg_mm:g}")
        return self

    @property
    def label(self) -> str:
        if self.kind == "corner":
            leg = "" if self.leg_mm == LEG_MM else f"_l{self.leg_mm:g}"
            return f"corner_r{self.radius_mm:g}{leg}"
        return f"file:{self.name}" if self.kind == "file" else self.kind

    def gcode(self, feed_m_min: float | None, at_mm: tuple[float, float] | None) -> str:
        if self.kind == "file":
            return self.text
        assert feed_m_min is not None and at_mm is not None
        if self.kind == "mousehole":
            return mousehole_gcode(feed_m_min, at_mm)
        assert self.radius_mm is not None and self.leg_mm is not None
        return corner_gcode(self.radius_mm, feed_m_min, at_mm, self.leg_mm)


MOUSEHOLE = ProgramChoice(kind="mousehole")


def _strategy(name: str) -> str:
    if name not in STRATEGY_NAMES:
        raise ValueError(f"'{{at}}' = {name!r} is not a strategy (known: {', '.join(STRATEGY_NAMES)})")
    return name


def _setting(name: str) -> BeforeValidator:
    """A strategy setting's value, checked by the one StrategySettings model (the same message everywhere)."""

    def check(raw: Any) -> Any:
        try:
            return check_setting(name, raw)
        except SettingsError as exc:
            raise ValueError(f"'{{at}}': {exc}") from None

    return BeforeValidator(check)


def _config_value(raw: Any) -> Any:
    """Any YAML scalar or list; the config loader checks it when the cases are expanded."""
    if isinstance(raw, dict):
        raise ValueError(f"'{{at}}' = {raw!r} must be a value, not a mapping (use a dotted key)")
    return raw


# parameter -> (the type of one value, a numeric range allowed); `config.<key>` takes any value but a mapping
PARAMETERS: dict[str, tuple[Any, bool]] = {
    "strategy": (Annotated[str, AfterValidator(_strategy)], False),
    "program": (ProgramChoice, False),
    "feed_m_min": (Annotated[float, In(0.0, math.inf, "m/min", lo_open=True)], True),
    "at_mm": (Pair[float], False),
    "cutoff_frequency_hz": (Annotated[Any, _setting("cutoff_frequency_hz")], True),
    "filter_order": (Annotated[Any, _setting("filter_order")], False),
    **{name: (Annotated[Any, _setting(name)], True) for name in TUNING_PARAMETERS},
    "noise_enabled": (bool, False),
    "seed": (Count, True),
}
CONFIG_PARAMETER = (Annotated[Any, AfterValidator(_config_value)], True)


class SweepSpec(StrictModel):
    """A sweep spec (the keys of the module docstring), validated with the context {"path": the spec file}."""

    search: Literal["grid", "random"] = "grid"
    samples: Count | None = None
    random_seed: Count = 0
    config: str | None = None
    scenario: Any = Field(default_factory=dict)  # config overrides, or a YAML file of them relative to the spec
    parameters: dict[str, Any] = Field(default_factory=dict)  # validated: values (tuple) or a Range
    bags: Any = False

    @field_validator("scenario")
    @classmethod
    def _read_scenario(cls, raw: Any, info: ValidationInfo) -> dict[str, Any]:
        if isinstance(raw, str):
            path = info.context["path"].parent / raw
            try:
                raw = parse_yaml(path.read_text())
            except (OSError, yaml.YAMLError) as exc:
                raise ValueError(f"'scenario': cannot read {path} ({exc})") from None
        if not isinstance(raw, dict):
            raise ValueError("'scenario' must be a mapping of config overrides or a YAML file")
        return raw

    @field_validator("parameters")
    @classmethod
    def _check_parameters(cls, raw: dict[str, Any], info: ValidationInfo) -> dict[str, tuple[Any, ...] | Range]:
        out: dict[str, tuple[Any, ...] | Range] = {}
        for name, values in raw.items():
            at = f"parameters.{name}"
            configured = isinstance(name, str) and name.startswith(CONFIG_PREFIX) and len(name) > len(CONFIG_PREFIX)
            if name not in PARAMETERS and not configured:
                raise ValueError(f"unknown parameter {at} (allowed: {', '.join(PARAMETERS)}, or "
                                 f"{CONFIG_PREFIX}<dotted config key>)")
            item, ranges = PARAMETERS.get(name, CONFIG_PARAMETER)
            context = {**info.context, "search": info.data.get("search", "grid")}
            if isinstance(values, dict) and ranges:
                out[name] = r = _valid(Range, values, at, context)
                for end in ("min", "max"):
                    _valid(item, int(getattr(r, end)) if r.integer else getattr(r, end), f"{at}.{end}", context)
            elif isinstance(values, list) and values:
                out[name] = _valid(Some[item], values, at, context)  # type: ignore[valid-type]
            else:
                raise ValueError(f"'{at}' must be a non-empty list{' or a range {min, max, ...}' * ranges}, "
                                 f"got {values!r}")
        return out

    @field_validator("bags")
    @classmethod
    def _check_bags(cls, raw: Any) -> bool | dict[str, list[Any]]:
        if not isinstance(raw, bool | dict):
            raise ValueError(f"'bags' = {raw!r} must be true, false or a mapping parameter -> [values]")
        for name, values in (raw.items() if isinstance(raw, dict) else ()):
            if name not in PARAMETER_COLUMNS and not str(name).startswith(CONFIG_PREFIX):
                raise ValueError(f"'bags.{name}': unknown parameter (allowed: {', '.join(PARAMETER_COLUMNS)}, "
                                 f"{CONFIG_PREFIX}<key>)")
            if not isinstance(values, list):
                raise ValueError(f"'bags.{name}' = {values!r} must be a list of values")
        return raw

    @model_validator(mode="after")
    def _check_search(self) -> SweepSpec:
        if self.search == "random" and self.samples is None:
            raise ValueError("random search needs 'samples' (the number of draws)")
        if self.search == "grid" and {"samples", "random_seed"} & self.model_fields_set:
            raise ValueError("'samples' and 'random_seed' are for search: random")
        return self

    def model_post_init(self, context: Any) -> None:
        self._path: Path = context["path"]

    @property
    def path(self) -> Path:
        return self._path

    @property
    def config_path(self) -> Path:
        """The machine file: `config` relative to the spec, default the reference machine."""
        return DEFAULT_CONFIG if self.config is None else self.path.parent / self.config

    def wants_bag(self, case: Case) -> bool:
        """Whether `case` gets a bag: all, none, or those matching `bags`."""
        if isinstance(self.bags, bool):
            return self.bags
        return all(case.parameters.get(name) in values for name, values in self.bags.items())


def _valid(kind: Any, raw: Any, at: str, context: dict[str, Any]) -> Any:
    """`raw` validated as `kind` (strict); the first error as ValueError naming `at`."""
    try:
        if isinstance(kind, type) and issubclass(kind, StrictModel):
            return kind.model_validate(raw, context=context)
        return TypeAdapter(kind, config=StrictModel.model_config).validate_python(raw, context=context)
    except ValidationError as exc:
        raise ValueError(validation_message(exc, at)) from None


@dataclass(frozen=True)
class Case:
    """One run of a sweep; picklable and self-contained (where it runs, it only writes its bag, if asked)."""

    case_id: str
    parameters: dict[str, Any]  # result column -> value; None where it does not apply
    program_name: str
    program_text: str
    settings: StrategySettings
    config: MachineConfig
    bag_dir: str = ""  # write the program and an MCAP bag of the run here ("" = no bag)


def load_spec(path: str | Path) -> SweepSpec:
    """Read and validate a sweep spec; every error names the file and the key."""
    path = Path(path)
    try:
        data = parse_yaml(path.read_text())
    except OSError as exc:
        raise SpecError(f"{path}: cannot read the sweep spec ({exc.strerror})") from None
    except yaml.YAMLError as exc:
        raise SpecError(f"{path}: not valid YAML: {exc}") from None
    return spec_from_dict(data, path)


def spec_from_dict(data: Any, path: Path) -> SweepSpec:
    try:
        spec = SweepSpec.model_validate(data, context={"path": path})
    except ValidationError as exc:
        raise SpecError(f"{path}: {validation_message(exc)}") from None
    base_config(spec)
    return spec


def base_config(spec: SweepSpec) -> MachineConfig:
    """The machine file with the spec's scenario merged over it."""
    return load_config(spec.config_path, overrides=spec.scenario, overrides_source=f"{spec.path}: 'scenario'")


# --- expansion ---------------------------------------------------------------------------------


def _choices(spec: SweepSpec) -> list[dict[str, Any]]:
    """Raw parameter choices, one dict per grid point or random draw (before defaults and normalisation)."""
    if spec.search == "grid":
        names = list(spec.parameters)
        axes = [v.values() if isinstance(v, Range) else v for v in spec.parameters.values()]
        return [dict(zip(names, combo)) for combo in itertools.product(*axes)]
    rng = np.random.default_rng(spec.random_seed)
    assert spec.samples is not None
    draws = []
    for _ in range(spec.samples):
        draws.append({name: (v.draw(rng) if isinstance(v, Range) else v[int(rng.integers(len(v)))])
                      for name, v in spec.parameters.items()})
    return draws


def _canonical(value: Any) -> str:
    return json.dumps(value, sort_keys=True, separators=(",", ":"), default=repr)


def _case_parameters(choice: dict[str, Any], base: MachineConfig) -> dict[str, Any]:
    """The result columns of one choice: defaults filled in, None where a parameter does not apply."""
    strategy = choice.get("strategy", "none")
    program: ProgramChoice = choice.get("program", MOUSEHOLE)
    generated = program.kind != "file"
    at = choice.get("at_mm", (0.0, 0.0))
    split = strategy == "frequency_split"
    tuned = KalmanTuning.names(KALMAN_SIGNALS[strategy]) if strategy in KALMAN_SIGNALS else ()
    noise = choice.get("noise_enabled", base.sensors.noise_enabled)
    params = {
        "strategy": strategy, "program": program.label, "program_kind": program.kind,
        "corner_radius_mm": program.radius_mm, "leg_mm": program.leg_mm,
        "feed_m_min": float(choice.get("feed_m_min", DEFAULT_FEED_M_MIN)) if generated else None,
        "at_x_mm": float(at[0]) if generated else None, "at_y_mm": float(at[1]) if generated else None,
        "cutoff_frequency_hz": float(choice.get("cutoff_frequency_hz", StrategySettings.cutoff_frequency_hz))
        if split else None,
        "filter_order": int(choice.get("filter_order", StrategySettings.filter_order)) if split else None,
        **{name: float(choice.get(name, getattr(StrategySettings, name))) if name in tuned else None
           for name in TUNING_PARAMETERS},
        "noise_enabled": noise, "seed": choice.get("seed", base.sensors.seed) if noise else None,
        **{name: value for name, value in choice.items() if name.startswith(CONFIG_PREFIX)},
    }
    assert tuple(params)[: len(PARAMETER_COLUMNS)] == PARAMETER_COLUMNS
    return params


def _config_overrides(params: dict[str, Any]) -> dict[str, Any]:
    """The case's config overrides: noise, seed (where noise is on) and the `config.<key>` parameters."""
    overrides = nested("sensors.noise_enabled", params["noise_enabled"])
    if params["noise_enabled"]:
        overrides = merge(overrides, nested("sensors.seed", params["seed"]))
    for name, value in params.items():
        if name.startswith(CONFIG_PREFIX):
            overrides = merge(overrides, nested(name[len(CONFIG_PREFIX):], value))
    return overrides


def expand_cases(spec: SweepSpec) -> list[Case]:
    """The spec's cases in grid (or draw) order, duplicates after normalisation dropped."""
    base = base_config(spec)
    configs: dict[str, MachineConfig] = {}
    cases: dict[str, Case] = {}
    for choice in _choices(spec):
        params = _case_parameters(choice, base)
        merged = merge(spec.scenario, _config_overrides(params))
        key = _canonical(merged)
        if key not in configs:
            configs[key] = load_config(spec.config_path, overrides=merged,
                                       overrides_source=f"{spec.path}: 'scenario' + 'parameters'")
        config = configs[key]
        program: ProgramChoice = choice.get("program", MOUSEHOLE)
        at = None if params["at_x_mm"] is None else (params["at_x_mm"], params["at_y_mm"])
        text = program.gcode(params["feed_m_min"], at)
        case_id = hashlib.sha256(_canonical({
            "parameters": params, "config_sha256": hashlib.sha256(config.to_yaml().encode()).hexdigest(),
            "program_sha256": hashlib.sha256(text.encode()).hexdigest()}).encode()).hexdigest()[:16]
        if case_id not in cases:
            settings = StrategySettings(params["strategy"], params["filter_order"] or StrategySettings.filter_order,
                                        params["cutoff_frequency_hz"] or StrategySettings.cutoff_frequency_hz,
                                        **{n: params[n] for n in TUNING_PARAMETERS if params[n] is not None})
            try:
                validate(settings, config)
            except SettingsError as exc:
                raise SpecError(f"{spec.path}: parameters: {exc}") from None
            name = program.name if program.kind == "file" else f"{program.label}.ngc"
            cases[case_id] = Case(case_id, params, name, text, settings, config)
    return list(cases.values())
