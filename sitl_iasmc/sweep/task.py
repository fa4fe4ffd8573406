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


def step_cost(chunk: Chunk, duration_s: float = 0.5) -> float:
    """Seconds per vehicle control step of the chunk's first block, flown here for `duration_s` (at most
    its own duration): what sizes the tasks. Nothing of it is kept (the sweep flies its flights whole).
    The engine is loaded first, by the same flights for one step: loading is once per process, not per
    step, and would otherwise count as flying."""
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

    fly(flights_of(None))
    flights = flights_of(duration_s)
    start = time.perf_counter()
    fly(flights)
    wall = time.perf_counter() - start
    steps = sum(round(f.params.scenario.duration_s / f.params.scenario.control_dt_s) for f in flights)
    return wall / max(1, steps)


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
