"""One sweep in its output folder: what is left to fly, the tasks for it, the finished flights written as
they arrive, and the merged results with their summary.

parts/ holds one row per flight flown (its FLIGHT number, controller, seed and metrics); results.parquet
one row per grid point x controller x seed, each its flight's row with the point's swept values: a
flight shared by grid points (spec.py: a key outside a controller's sections) is the same row at each,
and FLIGHT_ID says which rows are one flight."""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa

from sitl_iasmc.sweep import plan, stats, store
from sitl_iasmc.sweep.spec import Spec
from sitl_iasmc.sweep.task import FLIGHT, Chunk

SUMMARY = "summary.csv"
FLIGHT_ID = "flight_id"  # results.parquet: the flight a row is; rows with the same one are one flight, shared


class Sweep:
    def __init__(self, spec: Spec, out: Path):
        self.spec, self.out = spec, out
        self.swept = [c for a in spec.axes for c in a.columns()]
        self.leading = ["controller", "seed", *self.swept, FLIGHT_ID]

    def steps_per_flight(self) -> int:
        return max(round(p.params.scenario.duration_s / p.params.scenario.control_dt_s) for p in self.spec.points)

    def todo(self) -> list[range]:
        """The blocks of flights not yet on disk (all of them for a new sweep)."""
        store.remove_unfinished(self.out)
        return plan.missing_blocks(self.spec.n_flights, store.done_flights(self.out))

    def chunks(self, todo: list[range], chunk_flights: int) -> list[Chunk]:
        out = []
        for run in plan.chunks(todo, chunk_flights):
            blocks = tuple(tuple((f, *self.spec.flight(f)) for f in b) for b in run)
            points = {p for b in blocks for _, p, _, _ in b}
            out.append(Chunk(blocks, {p: self.spec.points[p].params for p in sorted(points)}))
        return out

    def save(self, rows: list[dict[str, Any]]) -> int:
        """Write a finished task's rows (with their controller and seed) as one part; returns how many of
        its flights lost control and how many of those diverged."""
        full = []
        for row in rows:
            _, c, s = self.spec.flight(row[FLIGHT])
            full.append({FLIGHT: row[FLIGHT], "controller": c, "seed": s, **row})
        store.write_part(self.out, min(r[FLIGHT] for r in rows), full)
        lost = sum(bool(r.get("flight.lost_control") or r.get("flight.diverged")) for r in rows)
        return lost, sum(bool(r.get("flight.diverged")) for r in rows)

    def merged(self) -> tuple[pa.Table, np.ndarray]:
        """Every row of the sweep, in row order, and the row numbers: each flight's row (merged from the
        parts, one per flight) at every row that is that flight, with that row's point's swept values."""
        flown, flights = store.merge(store.part_paths(self.out), ["controller", "seed"])
        if len(flights) != self.spec.n_flights:  # pragma: no cover - the caller flew every block first
            raise RuntimeError(f"{len(flights)} of {self.spec.n_flights} flights on disk")
        of_row = np.array(self.spec.row_flights(), dtype=np.int64)
        rows = flown.drop_columns([n for n in ("controller", "seed") if n in flown.column_names])
        rows = rows.take(pa.array(np.searchsorted(flights, of_row)))
        keys = [self.spec.row(r) for r in range(self.spec.n_rows)]
        point_columns = [self.spec.points[p].columns for p, _, _ in keys]
        leading = {
            "controller": pa.array([c for _, c, _ in keys], pa.string()),
            "seed": pa.array([s for _, _, s in keys], pa.int64()),
            **{n: pa.array([cols[n] for cols in point_columns]) for n in self.swept},
            FLIGHT_ID: pa.array(of_row),
        }
        table = pa.table({**leading, **{n: rows[n] for n in rows.column_names}})
        return table, np.arange(self.spec.n_rows)

    def finish(self) -> tuple[pa.Table, np.ndarray, list[stats.Summary]]:
        """results.parquet and summary.csv from every part; the results, their row numbers and summaries."""
        results, flights = self.merged()
        store.write_results(self.out, results)
        summaries = stats.summarize(self.spec, results, flights, self.leading)
        header, rows = stats.csv_rows(self.spec, summaries)
        with open(self.out / SUMMARY, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(header)
            w.writerows(rows)
        return results, flights, summaries
