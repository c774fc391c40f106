"""A sweep gives the same rows on one process, the local pool and a dask.distributed cluster."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pandas as pd
import pytest
import yaml

from hybridpos.sweep import TIMING_COLUMNS, run_sweep
from hybridpos.sweep_spec import SweepSpec, load_spec

# three short corners (10 mm legs, ~0.3 s each): none, and frequency_split at two cut-offs
SPEC = {"parameters": {"strategy": ["none", "frequency_split"],
                       "program": [{"kind": "corner", "radius_mm": 5, "leg_mm": 10}],
                       "cutoff_frequency_hz": [3.0, 5.0]}}


@pytest.fixture(scope="module")
def spec(tmp_path_factory: pytest.TempPathFactory) -> SweepSpec:
    path = tmp_path_factory.mktemp("spec") / "spec.yaml"
    path.write_text(yaml.safe_dump(SPEC))
    return load_spec(path)


@pytest.fixture(scope="module")
def pooled(spec: SweepSpec, tmp_path_factory: pytest.TempPathFactory) -> pd.DataFrame:
    out = run_sweep(spec, tmp_path_factory.mktemp("pool"), workers=2, plot=False)
    assert out.n_run == 3 and out.n_failed == 0
    return out.results


def assert_same_rows(a: pd.DataFrame, b: pd.DataFrame) -> None:
    """Equal parameters and score figures, bit for bit; only the timings may differ."""
    assert list(a.columns) == list(b.columns)
    keep = [c for c in a.columns if c not in TIMING_COLUMNS]
    assert any(c.startswith("score.") for c in keep)
    pd.testing.assert_frame_equal(a[keep], b[keep], check_exact=True)


def test_the_local_pool_gives_the_same_rows_as_one_process(spec: SweepSpec, pooled: pd.DataFrame,
                                                            tmp_path: Path) -> None:
    assert_same_rows(run_sweep(spec, tmp_path, workers=1, plot=False).results, pooled)


def test_a_dask_cluster_gives_the_same_rows_as_the_local_pool(spec: SweepSpec, pooled: pd.DataFrame,
                                                              tmp_path: Path) -> None:
    from distributed import LocalCluster

    # threads (processes=False) start fast; the pool above already runs the cases in other processes
    def interrupt(row: dict[str, Any]) -> None:
        raise KeyboardInterrupt

    with LocalCluster(n_workers=2, processes=False, threads_per_worker=1, dashboard_address=":0") as cluster:
        with pytest.raises(KeyboardInterrupt):
            run_sweep(spec, tmp_path, scheduler=cluster.scheduler_address, on_row=interrupt)
        assert len(pd.read_parquet(tmp_path / "results.parquet")) == 1
        out = run_sweep(spec, tmp_path, scheduler=cluster.scheduler_address, plot=False)
    assert (out.n_skipped, out.n_run) == (1, 2)
    assert_same_rows(out.results, pooled)
    assert_same_rows(pd.read_parquet(tmp_path / "results.parquet"), pooled)


def test_an_unreachable_scheduler_is_bad_input(spec: SweepSpec, tmp_path: Path,
                                               monkeypatch: pytest.MonkeyPatch) -> None:
    from hybridpos import sweep
    from hybridpos.errors import BadInputError

    monkeypatch.setattr(sweep, "CONNECT_TIMEOUT_S", 1.0)
    with pytest.raises(BadInputError, match="--dask-scheduler tcp://127.0.0.1:9: cannot connect"):
        run_sweep(spec, tmp_path, scheduler="tcp://127.0.0.1:9", plot=False)
