"""What one task does on a worker: fly its blocks of flights with the fleet engine, return metric rows.

A task is idempotent (the same blocks give the same rows), so a task the scheduler reruns after losing
its worker returns what the lost one would have. It returns only small rows, never records.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from sitl_iasmc.params import Params

AXES = ("roll", "pitch", "yaw")
RUN_FIELDS = ("scenario", "controller", "seed", "mode", "duration_s", "control_dt_s")  # not metrics
FLIGHT = "_flight"  # the flight's index in the sweep: its key while parts are merged


@dataclass(frozen=True)
class Chunk:
    """A task's work: blocks of (flight index, point index, controller, seed), and the points' params."""

    blocks: tuple[tuple[tuple[int, int, str, int], ...], ...]
    params: dict[int, Params]

    @property
    def flights(self) -> list[int]:
        return [f[0] for b in self.blocks for f in b]


def flatten(run: dict[str, Any]) -> dict[str, Any]:
    """A metrics.json RUN as columns named by path; 3-lists split as .roll, .pitch, .yaw (rates too).
    A null group (a diverged flight's) gives no columns: they read as null in the table."""
    row: dict[str, Any] = {}
    for group, values in run.items():
        if group in RUN_FIELDS or group == "timing" or not isinstance(values, dict):
            continue
        for key, v in values.items():
            if isinstance(v, list):
                names = AXES if len(v) == 3 else [str(i) for i in range(len(v))]
                row.update({f"{group}.{key}.{a}": x for a, x in zip(names, v)})
            else:
                row[f"{group}.{key}"] = v
    return row


def fly_chunk(chunk: Chunk, threads: int = 1) -> list[dict[str, Any]]:
    """Fly each block with one `fleet.fly` call (on `threads` threads: the same numbers); one row per
    flight: its index and its metrics."""
    from sitl_iasmc.fleet import Flight, fly

    rows = []
    for block in chunk.blocks:
        results = fly([Flight(chunk.params[p], c, s) for _, p, c, s in block], threads=threads)
        rows += [{FLIGHT: f, **flatten(r.run)} for (f, *_), r in zip(block, results)]
    return rows


def step_cost(chunk: Chunk, steps_per_flight: int, duration_s: float = 0.5) -> float:
    """Seconds per vehicle control step of flights `steps_per_flight` long like the chunk's first block:
    what sizes the tasks, and says whether a run is worth a cluster. Measured here on that block: a
    flight costs a fixed part (its constants, its filter, its metrics: ~0.45 ms here) and a part per step
    (~4 us), so the block is flown for one step and for `duration_s` (at most its own duration), and the
    two combine for the length asked. The engine is loaded first, by the one-step flights flown once
    untimed (loading is once per process). Nothing of it is kept (the sweep flies its flights whole)."""
    import dataclasses
    import time

    from sitl_iasmc.fleet import Flight, fly

    def flights_of(seconds: float | None) -> list[Flight]:
        out = []
        for _, p, c, s in chunk.blocks[0]:
            params = chunk.params[p]
            sc = params.scenario
            d = sc.control_dt_s if seconds is None else min(sc.duration_s, seconds)
            out.append(Flight(params.replace(scenario=dataclasses.replace(sc, duration_s=d)), c, s))
        return out

    def timed(flights: list[Flight]) -> tuple[float, int]:
        start = time.perf_counter()
        fly(flights)
        wall = time.perf_counter() - start
        return wall, sum(round(f.params.scenario.duration_s / f.params.scenario.control_dt_s) for f in flights)

    one = flights_of(None)
    fly(one)
    fixed, n = timed(one)  # n flights of one step: what a flight costs whatever its length
    wall, steps = timed(flights_of(duration_s))
    per_step = max(0.0, wall - fixed) / max(1, steps - n)
    return (fixed / max(1, n)) / max(1, steps_per_flight) + per_step


def warm_up(controllers: tuple[str, ...] = ("iasmc",)) -> str:
    """Load (or compile) the fleet engine of these controllers in this process; its version, for the
    client to compare."""
    import dataclasses

    from sitl_iasmc import __version__
    from sitl_iasmc.fleet import Flight, fly
    from sitl_iasmc.params import load_params

    p = load_params("paper-attitude")
    p = p.replace(scenario=dataclasses.replace(p.scenario, duration_s=0.05))
    fly([Flight(p, c, 1) for c in controllers])
    return __version__


def version() -> str:
    from sitl_iasmc import __version__

    return __version__
