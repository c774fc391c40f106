"""Sweep results on disk: an append-only staging file and the Parquet/CSV tables rewritten atomically.

`results.jsonl` gets one JSON row per finished case, flushed as it arrives, so an interrupted sweep loses at most
the row being written (a torn last line is dropped when the file is opened again). `results.parquet` and
`results.csv` hold the rows of the current spec's cases in case order; they are written to a temporary file
and moved over the old one (`os.replace`), so a reader sees either the old or the new table, never half of one.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

import pandas as pd

STAGING = "results.jsonl"
PARQUET = "results.parquet"
CSV = "results.csv"


class ResultStore:
    """The rows of one output directory, keyed by case id (the last row of a case wins)."""

    def __init__(self, out_dir: Path) -> None:
        self.out_dir = out_dir
        out_dir.mkdir(parents=True, exist_ok=True)
        self.staging = out_dir / STAGING
        self.rows: dict[str, dict[str, Any]] = {}
        if self.staging.exists():
            self._load()
        self._file = self.staging.open("a", encoding="utf-8")

    def _load(self) -> None:
        data = self.staging.read_bytes()
        complete = data[: data.rfind(b"\n") + 1]
        if len(complete) != len(data):
            with self.staging.open("r+b") as f:  # drop a torn last line, so the next row starts on its own line
                f.truncate(len(complete))
        for line in complete.decode("utf-8").splitlines():
            if line.strip():
                row = json.loads(line)
                self.rows[row["case_id"]] = row

    def finished(self, *, include_failed: bool = True) -> set[str]:
        """Ids of the cases with a row (only those that succeeded unless `include_failed`)."""
        return {cid for cid, row in self.rows.items() if include_failed or row.get("status") == "ok"}

    def add(self, row: dict[str, Any]) -> None:
        self._file.write(json.dumps(row) + "\n")
        self._file.flush()
        os.fsync(self._file.fileno())
        self.rows[row["case_id"]] = row

    def close(self) -> None:
        self._file.close()

    def table(self, case_ids: Iterable[str]) -> pd.DataFrame:
        """The rows of `case_ids` that exist, in that order."""
        return pd.DataFrame([self.rows[cid] for cid in case_ids if cid in self.rows])

    def write_tables(self, case_ids: Iterable[str]) -> pd.DataFrame:
        """Rewrite results.parquet and results.csv with the rows of `case_ids` (atomically, each)."""
        frame = self.table(case_ids)
        _replace(self.out_dir / PARQUET, lambda p: frame.to_parquet(p, engine="pyarrow", index=False))
        _replace(self.out_dir / CSV, lambda p: frame.to_csv(p, index=False))
        return frame


def _replace(path: Path, write: Callable[[Path], object]) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    write(tmp)
    os.replace(tmp, path)
