"""One sweep in its output folder: what is left to fly, the tasks for it, the finished rows written as
they arrive, and the merged results with their summary."""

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


class Sweep:
    def __init__(self, spec: Spec, out: Path):
        self.spec, self.out = spec, out
        self.leading = ["controller", "seed", *(c for a in spec.axes for c in a.columns())]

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
        """Write a finished task's rows (with their controller, seed and swept values) as one part;
        returns how many of its flights lost control and how many of those diverged."""
        full = []
        for row in rows:
            p, c, s = self.spec.flight(row[FLIGHT])
            full.append({FLIGHT: row[FLIGHT], "controller": c, "seed": s, **self.spec.points[p].columns, **row})
        store.write_part(self.out, min(r[FLIGHT] for r in rows), full)
        lost = sum(bool(r.get("flight.lost_control") or r.get("flight.diverged")) for r in rows)
        return lost, sum(bool(r.get("flight.diverged")) for r in rows)

    def merged(self) -> tuple[pa.Table, np.ndarray]:
        return store.merge(store.part_paths(self.out), self.leading)

    def finish(self) -> tuple[pa.Table, np.ndarray, list[stats.Summary]]:
        """results.parquet and summary.csv from every part; the results, their flights and summaries."""
        results, flights = self.merged()
        if len(flights) != self.spec.n_flights:  # pragma: no cover - the caller flew every block first
            raise RuntimeError(f"{len(flights)} of {self.spec.n_flights} flights on disk")
        store.write_results(self.out, results)
        summaries = stats.summarize(self.spec, results, flights, self.leading)
        header, rows = stats.csv_rows(self.spec, summaries)
        with open(self.out / SUMMARY, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(header)
            w.writerows(rows)
        return results, flights, summaries
