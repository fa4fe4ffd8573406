"""The sweep's rows on disk: one parquet part per finished task in `parts/`, written as it arrives
(atomically: a part is whole or absent), and merged into `results.parquet` at the end.

Rows are keyed by their flight index: merging keeps one row per flight (a task flown twice, by a
rerun or a resume, cannot duplicate it) and sorts them in the sweep's order, so the result does not
depend on which task finished first.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from sitl_iasmc.sweep.task import FLIGHT

PARTS = "parts"
RESULTS = "results.parquet"
GROUPS = ("angles", "rates", "torque", "sliding", "gains", "ekf", "gyro_only", "flight")


def table(rows: list[dict[str, Any]]) -> pa.Table:
    """Rows (dicts, some missing columns) as a table with every column any row has, null elsewhere."""
    names = list(dict.fromkeys(k for r in rows for k in r))
    return pa.table({k: pa.array([r.get(k) for r in rows]) for k in names})


def write_part(out: Path, first: int, rows: list[dict[str, Any]]) -> Path:
    folder = out / PARTS
    folder.mkdir(exist_ok=True)
    path = folder / f"part-{first:09d}-{len(rows):06d}.parquet"
    tmp = path.with_suffix(".tmp")
    pq.write_table(table(rows), tmp)
    os.replace(tmp, path)  # whole or absent, if we are killed here
    return path


def part_paths(out: Path) -> list[Path]:
    return sorted((out / PARTS).glob("part-*.parquet")) if (out / PARTS).is_dir() else []


def remove_unfinished(out: Path) -> None:
    for tmp in (out / PARTS).glob("*.tmp") if (out / PARTS).is_dir() else []:
        tmp.unlink(missing_ok=True)


def done_flights(out: Path) -> set[int]:
    done: set[int] = set()
    for p in part_paths(out):
        done.update(pq.read_table(p, columns=[FLIGHT])[FLIGHT].to_pylist())
    return done


def _column_order(names: list[str], leading: list[str]) -> list[str]:
    """leading first, then metrics by group (GROUPS order), each in the order the metrics give them."""
    rest = [n for n in names if n not in leading and n != FLIGHT]
    rank = {g: i for i, g in enumerate(GROUPS)}
    return [n for n in leading if n in names] + sorted(
        rest, key=lambda n: (rank.get(n.split(".", 1)[0], len(GROUPS)), rest.index(n))
    )


def merge(paths: list[Path], leading: list[str]) -> tuple[pa.Table, np.ndarray]:
    """One row per flight in flight order, the columns in a fixed order, without the FLIGHT key; and
    the flight index of each row."""
    if not paths:
        return pa.table({}), np.zeros(0, dtype=np.int64)
    # parts in flight order first, so a column's place follows the first flight that has it
    parts = sorted((pq.read_table(p) for p in paths), key=lambda t: min(t[FLIGHT].to_pylist(), default=0))
    merged = pa.concat_tables(parts, promote_options="permissive")
    flights = merged[FLIGHT].to_numpy()
    _, first = np.unique(flights, return_index=True)  # sorted by flight; the first copy of each
    merged = merged.take(pa.array(first))
    return merged.select(_column_order(merged.column_names, leading)), flights[first]


def write_results(out: Path, t: pa.Table) -> Path:
    path = out / RESULTS
    tmp = path.with_suffix(".tmp")
    pq.write_table(t, tmp)
    os.replace(tmp, path)
    return path
