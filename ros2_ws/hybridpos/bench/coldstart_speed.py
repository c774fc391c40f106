"""`hybridpos bench identify` and `hybridpos bench study`: cold start into an empty temporary model cache.

identify: every model the Kalman strategies use, as `hybridpos identify` makes them, timed step by step:
  1. acc and current on all axes (`identify --axis all` for both signals; the centre models bring the
     schedule's y = 0 models along, from the same runs),
  2. the acc schedule (`identify --schedule`: the other grid positions and the sensor timing),
  3. the current schedule (`identify --schedule --signal current`), reported only.
  Required (a bound row): 1 + 2 <= 60 s.
study: `hybridpos study paper` from an empty cache (identification of its models included), quiet.
  Required (a bound row): <= 45 s.
The cache is a fresh temporary directory ($HYBRIDPOS_CACHE for the duration of the bench, restored after): the
user's cache is never read or written. The plant's compiled cycle is loaded before the timing starts (once per
process; sim_node.cycle_kernel). Wall times: the pools use every core.
"""

from __future__ import annotations

import os
import tempfile
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from hybridpos.bench.bounds import judge
from hybridpos.config import MachineConfig, load_config
from hybridpos.model_cache import default_workers, ensure_all
from hybridpos.pva import PvaSegment
from sim_node.plant import Plant


@contextmanager
def empty_cache() -> Iterator[Path]:
    """A fresh temporary model cache as $HYBRIDPOS_CACHE; the previous value is restored after."""
    before = os.environ.get("HYBRIDPOS_CACHE")
    with tempfile.TemporaryDirectory(prefix="hybridpos_cold_") as tmp:
        os.environ["HYBRIDPOS_CACHE"] = tmp
        try:
            yield Path(tmp)
        finally:
            if before is None:
                del os.environ["HYBRIDPOS_CACHE"]
            else:
                os.environ["HYBRIDPOS_CACHE"] = before


def _load_plant(config: MachineConfig) -> None:
    """One cycle of a throwaway plant: the compiled cycle is loaded (forked workers inherit it)."""
    plant = Plant(config)
    plant.step(PvaSegment.hold(0, config.timing.control_period_s, plant.initial_output().scale_position_m))


def _timed(call: Callable[[], Any]) -> tuple[float, Any]:
    started = time.perf_counter()
    value = call()
    return time.perf_counter() - started, value


def bench_identify(config: MachineConfig | None = None) -> dict[str, Any]:
    """Cold identification of every model (see the module doc)."""
    config = config or load_config()
    quiet: Callable[[str], None] = lambda message: None  # noqa: E731
    _load_plant(config)
    with empty_cache():
        steps = {}
        for name, strategies in (("acc_and_current_all_axes", ["kalman_acc", "kalman_current"]),
                                 ("acc_schedule", ["kalman_acc_scheduled"]),
                                 ("current_schedule", ["kalman_current_scheduled"])):
            wall_s, rows = _timed(lambda s=strategies: ensure_all(config, s, progress=quiet))
            steps[name] = {"wall_s": round(wall_s, 1), "models": len(rows)}
    total_s = steps["acc_and_current_all_axes"]["wall_s"] + steps["acc_schedule"]["wall_s"]
    return {"workers": default_workers(), **steps, "acc_current_and_acc_schedule_s": round(total_s, 1),
            "required": [judge("cold identification: acc + current on all axes, and the acc schedule", total_s,
                               upper=60.0, unit="s")]}


def bench_study(config: MachineConfig | None = None) -> dict[str, Any]:
    """`study paper` from an empty model cache (see the module doc)."""
    from hybridpos.study.paper import study_paper

    config = config or load_config()
    _load_plant(config)
    with empty_cache(), tempfile.TemporaryDirectory(prefix="hybridpos_study_") as out:
        wall_s, study = _timed(lambda: study_paper(Path(out), config, show_progress=False, log=lambda m: None))
    return {"workers": default_workers(), "wall_s": round(wall_s, 1),
            "identification_s": round(study.identification_s, 1), "runs_s": round(study.runs_s, 1),
            "figures_s": round(study.figures_s, 1),
            "required": [judge("study paper from an empty model cache", wall_s, upper=45.0, unit="s")]}
