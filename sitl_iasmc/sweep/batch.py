"""Any list of flights as the sweep's tasks: for a caller that makes its own flights (margins' rounds)
rather than a grid. The flights are numbered from `first`, cut into the plan's fixed blocks and runs of
blocks (plan.py), and flown by task.fly_chunk on the sweep's cluster (cluster.py), exactly as a sweep's.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

from sitl_iasmc.params import Params
from sitl_iasmc.sweep import plan
from sitl_iasmc.sweep.task import FLIGHT, Chunk


def chunks(flights: Sequence[tuple[Params, str, int]], chunk_flights: int, first: int = 0) -> list[Chunk]:
    """Tasks for (params, controller, seed) flights, numbered first, first + 1, ...; each distinct
    Params is sent once per task."""
    points: dict[Params, int] = {}
    index = [(first + i, points.setdefault(p, len(points)), c, s) for i, (p, c, s) in enumerate(flights)]
    by_point = {n: p for p, n in points.items()}
    out = []
    for run in plan.chunks(plan.blocks(len(flights)), chunk_flights):
        blocks = tuple(tuple(index[f] for f in b) for b in run)
        used = sorted({pt for b in blocks for _, pt, _, _ in b})
        out.append(Chunk(blocks, {pt: by_point[pt] for pt in used}))
    return out


def fly(
    client,
    flights: Sequence[tuple[Params, str, int]],
    token: str,
    workers: int,
    first: int = 0,
    progress: Callable[[int], None] | None = None,
) -> list[dict]:
    """Fly the flights on the client's cluster; their metric rows (task.flatten's columns, FLIGHT the
    flight's number), in the flights' order. `token` names the tasks on a shared scheduler."""
    from sitl_iasmc.sweep import cluster

    if not flights:
        return []
    steps = max(round(p.scenario.duration_s / p.scenario.control_dt_s) for p, _, _ in flights)
    size = plan.default_chunk(len(flights), steps, max(1, workers))
    rows: dict[int, dict] = {}

    def done(_chunk, got):
        rows.update((r[FLIGHT], r) for r in got)
        if progress is not None:
            progress(len(got))

    cluster.fly(client, chunks(flights, size, first), token, done)
    return [rows[first + i] for i in range(len(flights))]


def work_s(flights: Sequence[tuple[Params, str, int]], n_flights: int) -> float:
    """One core's seconds to fly `n_flights` flights like these, from the cost of a control step measured
    here on a short block of the first of them (task.step_cost): is a run worth a cluster?"""
    from sitl_iasmc.sweep.task import step_cost

    steps = max(round(p.scenario.duration_s / p.scenario.control_dt_s) for p, _, _ in flights)
    return step_cost(chunks(flights[: plan.BLOCK], plan.BLOCK)[0], steps) * n_flights * steps
