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
      noise_enabled: [true]              # sensors.noise_enabled
      seed: [1, 2, 3]                    # sensors.seed
      config.plant.bridge.horizontal.frequency_hz: [15, 20]   # any config key, dotted
    bags: false               # true: an MCAP bag per case; or {parameter: [values]}: for the matching cases

A parameter that does not apply to a case is None in it (cut-off and order unless `frequency_split`; feed and
placement for a program file; the seed without noise), and cases that become equal are dropped, so a grid
never runs the same case twice. A case's id is a hash of everything that determines its result: its
parameters, the resolved configuration (scanner and scenario keys included) and the program text.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from compensator_node.registry import STRATEGY_NAMES, validate
from compensator_node.strategy import SettingsError, StrategySettings, check_setting
from hybridpos.config import DEFAULT_CONFIG, MachineConfig, load_config, parse_yaml
from hybridpos.errors import BadInputError
from hybridpos.programs import LEG_MM, corner_gcode, mousehole_gcode

SPEC_KEYS = ("search", "samples", "random_seed", "config", "scenario", "parameters", "bags")
CONFIG_PREFIX = "config."
DEFAULT_FEED_M_MIN = 21.0
# result columns of a case's parameters (plus one `config.<key>` column per swept config key)
PARAMETER_COLUMNS = ("strategy", "program", "program_kind", "corner_radius_mm", "leg_mm", "feed_m_min", "at_x_mm",
                     "at_y_mm", "cutoff_frequency_hz", "filter_order", "noise_enabled", "seed")


class SpecError(BadInputError):
    """A sweep spec is invalid; the message names the file and the key."""


@dataclass(frozen=True)
class Range:
    """Numeric range: `num` values lin/geometric-spaced for a grid, uniform/log-uniform draws for random."""

    lo: float
    hi: float
    num: int | None
    log: bool
    integer: bool


@dataclass(frozen=True)
class ProgramChoice:
    """One program of the sweep: the mousehole or a corner (generated at the case's feed and placement) or a file."""

    kind: str  # "mousehole" | "corner" | "file"
    radius_mm: float | None = None
    leg_mm: float | None = None
    name: str = ""  # file programs: the file name
    text: str = ""  # file programs: the G-code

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


@dataclass(frozen=True)
class SweepSpec:
    path: Path
    search: str
    samples: int | None
    random_seed: int
    config_path: Path
    scenario: dict[str, Any]
    parameters: dict[str, list[Any] | Range]  # validated values (ProgramChoice for `program`)
    bags: bool | dict[str, list[Any]] = False  # which cases get a bag: all, none, or those matching

    def wants_bag(self, case: Case) -> bool:
        if isinstance(self.bags, bool):
            return self.bags
        return all(case.parameters.get(name) in values for name, values in self.bags.items())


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


# --- parameter values --------------------------------------------------------------------------


def _number(where: str, raw: Any, *, positive: bool = False) -> float:
    if isinstance(raw, bool) or not isinstance(raw, (int, float)) or not math.isfinite(raw):
        raise SpecError(f"{where} = {raw!r} must be a finite number")
    if positive and not raw > 0:
        raise SpecError(f"{where} = {raw!r} must be > 0")
    return float(raw)


def _integer(where: str, raw: Any) -> int:
    if isinstance(raw, bool) or not isinstance(raw, int) or raw < 0:
        raise SpecError(f"{where} = {raw!r} must be an integer >= 0")
    return raw


def _strategy(where: str, raw: Any) -> str:
    if raw not in STRATEGY_NAMES:
        raise SpecError(f"{where} = {raw!r} is not a strategy (known: {', '.join(STRATEGY_NAMES)})")
    return str(raw)


def _setting(name: str) -> Parser:
    """A strategy setting's value, checked by the one StrategySettings model (the same message everywhere)."""

    def parse(where: str, raw: Any) -> Any:
        try:
            return check_setting(name, raw)
        except SettingsError as exc:
            raise SpecError(f"{where}: {exc}") from None

    return parse


def _boolean(where: str, raw: Any) -> bool:
    if not isinstance(raw, bool):
        raise SpecError(f"{where} = {raw!r} must be true or false")
    return raw


def _at_mm(where: str, raw: Any) -> tuple[float, float]:
    if not isinstance(raw, (list, tuple)) or len(raw) != 2:
        raise SpecError(f"{where} = {raw!r} must be a placement [X, Y] in mm")
    return (_number(f"{where}[0]", raw[0]), _number(f"{where}[1]", raw[1]))


def _config_value(where: str, raw: Any) -> Any:
    """Any YAML scalar or list; the config loader checks it when the cases are expanded."""
    if isinstance(raw, dict):
        raise SpecError(f"{where} = {raw!r} must be a value, not a mapping (use a dotted key)")
    return raw


PROGRAM_KEYS = {"mousehole": ("kind",), "corner": ("kind", "radius_mm", "leg_mm"), "file": ("kind", "path")}


def _program(spec_dir: Path) -> Callable[[str, Any], ProgramChoice]:
    def parse(where: str, raw: Any) -> ProgramChoice:
        entry = {"kind": raw} if isinstance(raw, str) else raw
        if not isinstance(entry, dict) or entry.get("kind") not in PROGRAM_KEYS:
            raise SpecError(f"{where} = {raw!r} must be mousehole, {{kind: corner, radius_mm: R[, leg_mm: L]}} "
                            "or {kind: file, path: FILE}")
        kind = entry["kind"]
        unknown = [k for k in entry if k not in PROGRAM_KEYS[kind]]
        if unknown:
            raise SpecError(f"{where}: unknown key '{unknown[0]}' for a {kind} "
                            f"(allowed: {', '.join(PROGRAM_KEYS[kind])})")
        if kind == "corner":
            if "radius_mm" not in entry:
                raise SpecError(f"{where}: a corner needs 'radius_mm'")
            radius = _number(f"{where}.radius_mm", entry["radius_mm"], positive=True)
            leg = _number(f"{where}.leg_mm", entry.get("leg_mm", LEG_MM), positive=True)
            if not radius < leg:
                raise SpecError(f"{where}: radius_mm = {radius:g} must be below leg_mm = {leg:g}")
            return ProgramChoice("corner", radius, leg)
        if kind == "file":
            if not isinstance(entry.get("path"), str):
                raise SpecError(f"{where}: a file program needs 'path' (relative to the spec)")
            path = spec_dir / entry["path"]
            try:
                text = path.read_text()
            except OSError as exc:
                raise SpecError(f"{where}.path: cannot read {path} ({exc.strerror})") from None
            return ProgramChoice("file", name=path.name, text=text)
        return ProgramChoice("mousehole")

    return parse


Parser = Callable[[str, Any], Any]


def _parsers(spec_dir: Path) -> dict[str, tuple[Parser, bool]]:
    """Parameter -> (value parser, numeric ranges allowed)."""
    return {
        "strategy": (_strategy, False),
        "program": (_program(spec_dir), False),
        "feed_m_min": (lambda w, v: _number(w, v, positive=True), True),
        "at_mm": (_at_mm, False),
        "cutoff_frequency_hz": (_setting("cutoff_frequency_hz"), True),
        "filter_order": (_setting("filter_order"), False),
        "noise_enabled": (_boolean, False),
        "seed": (_integer, True),
    }


def _range(where: str, raw: dict[str, Any], search: str, parse: Parser) -> Range:
    allowed = ("min", "max", "num", "log", "integer") if search == "grid" else ("min", "max", "log", "integer")
    unknown = [k for k in raw if k not in allowed]
    if unknown:
        raise SpecError(f"{where}: unknown key '{unknown[0]}' in a range for {search} search "
                        f"(allowed: {', '.join(allowed)})")
    for key in ("min", "max") + (("num",) if search == "grid" else ()):
        if key not in raw:
            raise SpecError(f"{where}: a range for {search} search needs '{key}'")
    lo, hi = _number(f"{where}.min", raw["min"]), _number(f"{where}.max", raw["max"])
    log = _boolean(f"{where}.log", raw.get("log", False))
    integer = _boolean(f"{where}.integer", raw.get("integer", False))
    if not lo <= hi or (log and not lo > 0):
        raise SpecError(f"{where}: needs min <= max{' and min > 0 (log)' if log else ''}, got {lo:g}, {hi:g}")
    num = None
    if search == "grid":
        num = raw["num"]
        if isinstance(num, bool) or not isinstance(num, int) or num < 1:
            raise SpecError(f"{where}.num = {num!r} must be an integer >= 1")
    for end in (lo, hi):
        parse(where, int(end) if integer else end)
    return Range(lo, hi, num, log, integer)


def _range_values(r: Range) -> list[float | int]:
    assert r.num is not None
    values = (np.geomspace if r.log else np.linspace)(r.lo, r.hi, r.num)
    return sorted({round(float(v)) for v in values}) if r.integer else [float(v) for v in values]


def _draw(r: Range, rng: np.random.Generator) -> float | int:
    u = rng.uniform(math.log(r.lo), math.log(r.hi)) if r.log else rng.uniform(r.lo, r.hi)
    value = math.exp(u) if r.log else u
    return round(value) if r.integer else float(value)


# --- the spec file -----------------------------------------------------------------------------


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
    if not isinstance(data, dict):
        raise SpecError(f"{path}: expected a mapping with keys {', '.join(SPEC_KEYS)}")
    unknown = [k for k in data if k not in SPEC_KEYS]
    if unknown:
        raise SpecError(f"{path}: unknown key '{unknown[0]}' (allowed: {', '.join(SPEC_KEYS)})")
    search = data.get("search", "grid")
    if search not in ("grid", "random"):
        raise SpecError(f"{path}: 'search' = {search!r} must be grid or random")
    samples = None
    if search == "random":
        if "samples" not in data:
            raise SpecError(f"{path}: random search needs 'samples' (the number of draws)")
        samples = _integer(f"{path}: samples", data["samples"])
    elif "samples" in data or "random_seed" in data:
        raise SpecError(f"{path}: 'samples' and 'random_seed' are for search: random")
    random_seed = _integer(f"{path}: random_seed", data.get("random_seed", 0))
    config_path = path.parent / data["config"] if "config" in data else DEFAULT_CONFIG
    scenario = data.get("scenario", {})
    if isinstance(scenario, str):
        scenario_path = path.parent / scenario
        try:
            scenario = parse_yaml(scenario_path.read_text())
        except (OSError, yaml.YAMLError) as exc:
            raise SpecError(f"{path}: 'scenario': cannot read {scenario_path} ({exc})") from None
    if not isinstance(scenario, dict):
        raise SpecError(f"{path}: 'scenario' must be a mapping of config overrides or a YAML file")
    raw_parameters = data.get("parameters", {})
    if not isinstance(raw_parameters, dict):
        raise SpecError(f"{path}: 'parameters' must be a mapping of parameter -> values")
    parsers = _parsers(path.parent)
    parameters: dict[str, list[Any] | Range] = {}
    for name, raw in raw_parameters.items():
        where = f"{path}: parameters.{name}"
        if name in parsers:
            parse, ranges = parsers[name]
        elif isinstance(name, str) and name.startswith(CONFIG_PREFIX) and len(name) > len(CONFIG_PREFIX):
            parse, ranges = _config_value, True
        else:
            raise SpecError(f"{path}: unknown parameter parameters.{name} (allowed: {', '.join(parsers)}, "
                            f"or {CONFIG_PREFIX}<dotted config key>)")
        if isinstance(raw, dict) and ranges:
            parameters[name] = _range(where, raw, search, parse)
        elif isinstance(raw, list) and raw:
            parameters[name] = [parse(f"{where}[{i}]", v) for i, v in enumerate(raw)]
        else:
            kind = "a non-empty list" + (" or a range {min, max, ...}" if ranges else "")
            raise SpecError(f"{where} must be {kind}, got {raw!r}")
    spec = SweepSpec(path, search, samples, random_seed, config_path, scenario, parameters,
                     _bags(data.get("bags", False), path))
    base_config(spec)
    return spec


def _bags(raw: Any, path: Path) -> bool | dict[str, list[Any]]:
    if isinstance(raw, bool):
        return raw
    if not isinstance(raw, dict):
        raise SpecError(f"{path}: bags = {raw!r} must be true, false or a mapping parameter -> [values]")
    for name, values in raw.items():
        if name not in PARAMETER_COLUMNS and not str(name).startswith(CONFIG_PREFIX):
            raise SpecError(f"{path}: bags.{name}: unknown parameter (allowed: {', '.join(PARAMETER_COLUMNS)}, "
                            f"{CONFIG_PREFIX}<key>)")
        if not isinstance(values, list):
            raise SpecError(f"{path}: bags.{name} = {values!r} must be a list of values")
    return raw


def base_config(spec: SweepSpec) -> MachineConfig:
    """The machine file with the spec's scenario merged over it."""
    return load_config(spec.config_path, overrides=spec.scenario, overrides_source=f"{spec.path}: 'scenario'")


# --- expansion ---------------------------------------------------------------------------------


def _choices(spec: SweepSpec) -> list[dict[str, Any]]:
    """Raw parameter choices, one dict per grid point or random draw (before defaults and normalisation)."""
    if spec.search == "grid":
        names = list(spec.parameters)
        axes = [v if isinstance(v, list) else _range_values(v) for v in spec.parameters.values()]
        return [dict(zip(names, combo)) for combo in itertools.product(*axes)]
    rng = np.random.default_rng(spec.random_seed)
    assert spec.samples is not None
    draws = []
    for _ in range(spec.samples):
        draws.append({name: (_draw(v, rng) if isinstance(v, Range) else v[int(rng.integers(len(v)))])
                      for name, v in spec.parameters.items()})
    return draws


def _nested(dotted: str, value: Any) -> dict[str, Any]:
    out: dict[str, Any] = {}
    node = out
    keys = dotted.split(".")
    for key in keys[:-1]:
        node = node.setdefault(key, {})
    node[keys[-1]] = value
    return out


def _merge(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for key, value in over.items():
        out[key] = _merge(out[key], value) if isinstance(value, dict) and isinstance(out.get(key), dict) else value
    return out


def _canonical(value: Any) -> str:
    return json.dumps(value, sort_keys=True, separators=(",", ":"), default=repr)


def _case_parameters(choice: dict[str, Any], base: MachineConfig) -> dict[str, Any]:
    """The result columns of one choice: defaults filled in, None where a parameter does not apply."""
    strategy = choice.get("strategy", "none")
    program: ProgramChoice = choice.get("program", ProgramChoice("mousehole"))
    generated = program.kind != "file"
    at = choice.get("at_mm", (0.0, 0.0))
    split = strategy == "frequency_split"
    noise = choice.get("noise_enabled", base.sensors.noise_enabled)
    params = {
        "strategy": strategy, "program": program.label, "program_kind": program.kind,
        "corner_radius_mm": program.radius_mm, "leg_mm": program.leg_mm,
        "feed_m_min": float(choice.get("feed_m_min", DEFAULT_FEED_M_MIN)) if generated else None,
        "at_x_mm": float(at[0]) if generated else None, "at_y_mm": float(at[1]) if generated else None,
        "cutoff_frequency_hz": float(choice.get("cutoff_frequency_hz", StrategySettings.cutoff_frequency_hz))
        if split else None,
        "filter_order": int(choice.get("filter_order", StrategySettings.filter_order)) if split else None,
        "noise_enabled": noise, "seed": choice.get("seed", base.sensors.seed) if noise else None,
        **{name: value for name, value in choice.items() if name.startswith(CONFIG_PREFIX)},
    }
    assert tuple(params)[: len(PARAMETER_COLUMNS)] == PARAMETER_COLUMNS
    return params


def _config_overrides(params: dict[str, Any]) -> dict[str, Any]:
    """The case's config overrides: noise, seed (where noise is on) and the `config.<key>` parameters."""
    overrides = _nested("sensors.noise_enabled", params["noise_enabled"])
    if params["noise_enabled"]:
        overrides = _merge(overrides, _nested("sensors.seed", params["seed"]))
    for name, value in params.items():
        if name.startswith(CONFIG_PREFIX):
            overrides = _merge(overrides, _nested(name[len(CONFIG_PREFIX):], value))
    return overrides


def expand_cases(spec: SweepSpec) -> list[Case]:
    """The spec's cases in grid (or draw) order, duplicates after normalisation dropped."""
    base = base_config(spec)
    configs: dict[str, MachineConfig] = {}
    cases: dict[str, Case] = {}
    for choice in _choices(spec):
        params = _case_parameters(choice, base)
        merged = _merge(spec.scenario, _config_overrides(params))
        key = _canonical(merged)
        if key not in configs:
            configs[key] = load_config(spec.config_path, overrides=merged,
                                       overrides_source=f"{spec.path}: 'scenario' + 'parameters'")
        config = configs[key]
        program: ProgramChoice = choice.get("program", ProgramChoice("mousehole"))
        at = None if params["at_x_mm"] is None else (params["at_x_mm"], params["at_y_mm"])
        text = program.gcode(params["feed_m_min"], at)
        case_id = hashlib.sha256(_canonical({
            "parameters": params, "config_sha256": hashlib.sha256(config.to_yaml().encode()).hexdigest(),
            "program_sha256": hashlib.sha256(text.encode()).hexdigest()}).encode()).hexdigest()[:16]
        if case_id not in cases:
            settings = StrategySettings(params["strategy"], params["filter_order"] or StrategySettings.filter_order,
                                        params["cutoff_frequency_hz"] or StrategySettings.cutoff_frequency_hz)
            try:
                validate(settings, config)
            except SettingsError as exc:
                raise SpecError(f"{spec.path}: parameters: {exc}") from None
            name = program.name if program.kind == "file" else f"{program.label}.ngc"
            cases[case_id] = Case(case_id, params, name, text, settings, config)
    return list(cases.values())
