"""How a sweep's flights are cut into work: blocks of flights flown together, and tasks of blocks.

The fleet engine's numbers for one vehicle can differ in the last bit with the batch it flies in (a
matrix product or FFT over several vehicles takes another code path for the last columns). So the
flights are cut into fixed blocks of BLOCK consecutive flights, decided by the spec alone, and each
block is always flown by one `fleet.fly` call: a flight's numbers are then the same whatever the chunk
size, the number of workers or the scheduler. A task (chunk) is a run of whole blocks.
"""

from __future__ import annotations

import math

BLOCK = 16  # flights flown together; the fleet engine is near its best per-vehicle speed here
COST_PER_STEP_S = 2.0e-6  # one control step of one vehicle: the guess when nothing was measured (task.step_cost)
TASK_S = (1.0, 4.0)  # a task's length, seconds: long enough to dwarf the scheduling, short to balance
TASKS_PER_WORKER = 4
# Seconds of one core's flying below which a sweep, tune or margins run flies in its own process
# (cluster.InProcess) unless told --workers or --scheduler: a LocalCluster's start and stop cost about
# 4-5 s of wall and 5-7 s of CPU here (2 cores: 2 worker processes importing and loading the engine;
# a 64-flight sweep took 2.3-2.5 s in process, 6.2-7.6 s on a LocalCluster),
# more than its second worker saves on anything shorter.
IN_PROCESS_S = 5.0


def blocks(n_flights: int) -> list[range]:
    return [range(a, min(a + BLOCK, n_flights)) for a in range(0, n_flights, BLOCK)]


def missing_blocks(n_flights: int, done: set[int]) -> list[range]:
    """The blocks with a flight not yet flown (a block is written whole, so: not yet written)."""
    return [b for b in blocks(n_flights) if not all(f in done for f in b)]


def default_chunk(n_flights: int, steps_per_flight: int, workers: int, cost_per_step_s: float = COST_PER_STEP_S) -> int:
    """Flights per task: about TASKS_PER_WORKER tasks per worker, each between TASK_S seconds at
    `cost_per_step_s` (measured: task.step_cost) per vehicle control step."""
    per_flight_s = max(1e-9, steps_per_flight * cost_per_step_s)
    lo, hi = (max(1, int(t / per_flight_s)) for t in TASK_S)
    balanced = math.ceil(n_flights / (TASKS_PER_WORKER * max(1, workers)))
    return max(1, min(n_flights, max(lo, min(hi, balanced))))


def chunks(todo: list[range], chunk_flights: int) -> list[list[range]]:
    """Runs of whole blocks, each about chunk_flights flights (rounded up to whole blocks)."""
    per = max(1, math.ceil(chunk_flights / BLOCK))
    return [todo[i : i + per] for i in range(0, len(todo), per)]
