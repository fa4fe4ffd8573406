"""The fleet engine's driver: groups flights into fleets, draws their noise, runs the kernel chunk by
chunk, and accumulates their metrics (sitl_iasmc.metrics.FlightMetrics) as they fly.

Memory is bounded by the chunk, not the flight: per vehicle the state, one chunk of noise and of
record rows, and the float32 torque series after 3 s that the 20 Hz share needs.

`threads` > 1 splits each batch into that many parts flown side by side (the kernel releases the GIL,
and so do numpy's draws and array arithmetic); every part keeps the block and chunk sizes of the whole
batch, so each flight's numbers are the same bits whatever the thread count.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from sitl_iasmc import metrics
from sitl_iasmc.control import loop
from sitl_iasmc.control.spec import MAX_STATE
from sitl_iasmc.estimation.spec import MAX_STATE as EST_STATE
from sitl_iasmc.fleet import compose, kernel
from sitl_iasmc.fleet import constants as K
from sitl_iasmc.params import ParamError, Params
from sitl_iasmc.record import FlightRecord
from sitl_iasmc.sim import record_meta
from sitl_iasmc.truth import group as truth_group
from sitl_iasmc.truth import perturbed
from vehicle.disturbance import start as disturbance_start
from vehicle.noise import generators as noise_generators

NOISE_BYTES = 128 << 20  # one block of noise, for the whole batch
RECORD_CACHE_BYTES = 16 << 20  # one chunk of record rows, for the whole batch
BATCH_VEHICLES = 8192  # vehicles flown together by one kernel call
_STREAMS = ("disturbance", "gyro_noise", "gyro_bias_walk", "attitude_noise")  # the ones the fleet draws


@dataclass(frozen=True)
class Flight:
    """One flight to fly: its parameters, its inner-loop controller and its noise seed (an integer >= 0,
    as --seed: a ParamError naming it otherwise, before anything flies)."""

    params: Params
    controller: str = "iasmc"
    seed: int = 1

    def __post_init__(self) -> None:
        if isinstance(self.seed, bool) or not isinstance(self.seed, int | np.integer) or self.seed < 0:
            raise ParamError(f"Flight seed must be an integer >= 0 (got {self.seed!r}, controller {self.controller})")


@dataclass
class FlightResult:
    run: dict  # one RUN of metrics.json, without `timing` (the fleet's is for the whole fleet)
    record: FlightRecord | None = None  # the per-step record, when asked for


@dataclass
class _Batch:
    flights: list[tuple[int, Flight]]  # (index in the caller's list, flight)
    grid: tuple[int, int, int, float, float]
    records: set[int] = field(default_factory=set)  # positions in this batch to record
    kinds: tuple = ((), ())  # the kernel's controllers and estimators (fleet/compose.py)
    kernel: Any = kernel  # the module whose fly_chunk flies them
    sink: Any = None  # every flight's record handed on as it flies (fly's record_sink)


def fly(
    flights: Sequence[Flight],
    records: Sequence[int] = (),
    progress: Callable[[int], None] | None = None,
    batch_vehicles: int = BATCH_VEHICLES,
    threads: int = 1,
    record_sink: Any = None,
) -> list[FlightResult]:
    """Fly every flight; one result per flight, in order. `records`: indices of flights whose per-step
    record to keep. `progress(n)` is called as n more flights finish. `threads`: parts of each batch
    flown at once (the same numbers for any count). `record_sink` (record.RecordWriters), given, is
    handed every flight's record as it flies, from the thread flying it: `add(ns, columns)` a chunk of
    flights ns (columns shaped (steps, len(ns), ...)) and `end(n, rows)` as flight n ends, its record
    the first `rows` rows (a diverged flight's later rows are not)."""
    if isinstance(threads, bool) or not isinstance(threads, int) or threads < 1:
        raise ParamError(f"threads must be an integer >= 1 (got {threads!r})")
    wanted = set(records)
    kinds = compose.kinds_for({f.controller for f in flights}, {f.params.scenario.estimator for f in flights})
    fleet_kernel = compose.kernel_for(kinds)
    groups: dict[tuple, list[tuple[int, Flight]]] = {}
    for n, f in enumerate(flights):
        groups.setdefault((K.time_grid(f.params), f.params.lost_control), []).append((n, f))
    results: list[FlightResult | None] = [None] * len(flights)
    cache: dict[tuple[Params, str], tuple[np.ndarray, np.ndarray]] = {}
    for (grid, _), members in groups.items():
        for start in range(0, len(members), batch_vehicles):
            part = members[start : start + batch_vehicles]
            flown = _fly_parts(part, grid, wanted, kinds, fleet_kernel, cache, threads, record_sink)
            for (n, _), result in zip(part, flown):
                results[n] = result
            if progress:
                progress(len(part))
    return results  # type: ignore[return-value]


def _fly_parts(part, grid, wanted, kinds, fleet_kernel, cache, threads: int, sink=None) -> list[FlightResult]:
    """One batch's results, its flights split into `threads` parts flown at once, each with the whole
    batch's block and chunk sizes (what the metrics' sums depend on)."""
    sizes = _block_steps(len(part), grid[1], grid[2])
    k = max(1, min(threads, len(part)))
    bounds = [len(part) * i // k for i in range(k + 1)]
    batches = [
        _Batch(
            part[a:b],
            grid,
            {j - a for j, (n, _) in enumerate(part) if a <= j < b and n in wanted},
            kinds,
            fleet_kernel,
            sink,
        )
        for a, b in zip(bounds, bounds[1:])
    ]
    if k == 1:
        return _fly_batch(batches[0], cache, sizes)
    stop = threading.Event()  # set on Ctrl-C (or a part's error): the other parts end at their next chunk
    pool = ThreadPoolExecutor(max_workers=k, thread_name_prefix="fleet")
    try:
        futures = [pool.submit(_fly_batch, b, cache, sizes, stop) for b in batches]
        done = [f.result() for f in futures]
    except BaseException:
        stop.set()
        raise
    finally:
        pool.shutdown(wait=True)
    return [r for rs in done for r in rs]


class _Stopped(Exception):
    """A part told to stop (another part failed, or the caller was interrupted)."""


def _rows(batch: _Batch, cache: dict) -> tuple[np.ndarray, np.ndarray]:
    C = np.empty((len(batch.flights), K.N_FLOATS))
    I = np.empty((len(batch.flights), K.N_INTS), dtype=np.int64)
    for j, (_, f) in enumerate(batch.flights):
        # (a flight whose vehicle is drawn per seed has constants of its own)
        key = (f.params, f.controller, f.seed if perturbed(f.params) else None)
        if key not in cache:
            cache[key] = K.constants_row(f.params, f.controller, f.seed, batch.kinds)
        C[j], I[j] = cache[key]
    return C, I


def _block_steps(n: int, substeps: int, steps: int) -> tuple[int, int]:
    """(noise block, record chunk) in control steps: noise is drawn a block at a time (a numpy call per
    vehicle and stream: big blocks); the kernel fills record rows a chunk at a time, small enough to
    stay in the CPU's cache while the metrics read them."""
    noise_bytes = 8 * 3 * (substeps + 3)  # per vehicle and step: disturbance, gyro, walk, attitude
    block = max(16, min(256, NOISE_BYTES // max(1, n * noise_bytes)))
    chunk = max(4, min(64, RECORD_CACHE_BYTES // max(1, n * 8 * kernel.RECORD_WIDTH)))
    block = max(chunk, block // chunk * chunk)
    return min(block, steps), min(chunk, steps)


def _fly_batch(
    batch: _Batch, cache: dict, sizes: tuple[int, int] | None = None, stop: threading.Event | None = None
) -> list[FlightResult]:
    dt_us, substeps, steps, pdt, control_dt_s = batch.grid
    pdt_us = dt_us // substeps
    n = len(batch.flights)
    C, I = _rows(batch, cache)
    gens = []
    for _, f in batch.flights:
        g = noise_generators(f.seed)
        gens.append([g[s] for s in _STREAMS])

    VS = np.zeros((n, kernel.N_VS))
    VS[:, kernel.VS_X : kernel.VS_X + 13] = C[:, K.C_X0 : K.C_X0 + 13]
    VS[:, kernel.VS_WRENCH : kernel.VS_WRENCH + 4] = C[:, K.C_WRENCH0 : K.C_WRENCH0 + 4]
    VS[:, kernel.VS_TARGET : kernel.VS_TARGET + 4] = C[:, K.C_TARGET0 : K.C_TARGET0 + 4]
    VS[:, kernel.VS_SPEEDS : kernel.VS_SPEEDS + 4] = C[:, K.C_SPEEDS0 : K.C_SPEEDS0 + 4]
    for j, (_, f) in enumerate(batch.flights):  # the disturbance at t = 0, as the scalar vehicle starts it
        model = f.params.disturbance.model
        draw = gens[j][0]
        VS[j, kernel.VS_DIST : kernel.VS_DIST + 3] = disturbance_start(
            model, tuple(C[j, K.C_DIST_SIGMA : K.C_DIST_SIGMA + 3]), lambda d=draw: tuple(d.standard_normal(3).tolist())
        )
    VI = np.zeros((n, kernel.N_VI), dtype=np.int64)
    VI[:, kernel.VI_DIVERGED] = -1
    q_cap = int(I[:, K.I_DELAY_US].max()) // dt_us + 3
    QT = np.zeros((n, q_cap), dtype=np.int64)
    QSQ = np.zeros((n, q_cap, 4))
    # the controller's state at the start: the step's own as FlightController starts it, then the rate
    # loop's and the estimator's initial state from their rows
    cs0, ci0 = loop.initial_state()
    CS = np.zeros((n, kernel.N_CS))
    CS[:, : len(cs0)] = cs0
    CS[:, kernel.CS_RL : kernel.CS_RL + MAX_STATE] = C[:, K.C_RL0 : K.C_RL0 + MAX_STATE]
    CS[:, kernel.CS_EST : kernel.CS_EST + EST_STATE] = C[:, K.C_EST0 : K.C_EST0 + EST_STATE]
    CI = np.empty((n, kernel.N_CI), dtype=np.int64)
    CI[:] = ci0

    block, chunk = sizes or _block_steps(n, substeps, steps)
    out = np.zeros((chunk, n, kernel.RECORD_WIDTH))
    per_step_dist = np.select([I[:, K.I_DISTURBANCE] == 0, I[:, K.I_DISTURBANCE] == 1], [substeps, 1], 0)
    walks = np.any(C[:, K.C_WALK_STEP : K.C_WALK_STEP + 3] != 0.0, axis=1)  # (a zero walk adds 0 * n: not drawn)
    acc = metrics.FlightMetrics(n, control_dt_s, batch.flights[0][1].params.lost_control)  # (one rule a batch)
    kept: dict[int, list[np.ndarray]] = {j: [] for j in batch.records}
    ns = [n for n, _ in batch.flights]
    nz_at = np.zeros((n, kernel.N_NZ), dtype=np.int64)
    period = I[:, K.I_ATT_PERIOD_US]
    with np.errstate(all="ignore"):  # a diverged vehicle's rows are garbage; its metrics are dropped
        for block0 in range(0, steps, block):
            nb = min(block, steps - block0)
            ks = np.arange(block0, block0 + nb, dtype=np.int64)
            t_us = ks * dt_us
            # the attitude sensor is due where its sample count (times of multiples of its period) grows
            f_now = t_us[None, :] // period[:, None]
            f_prev = np.where(ks[None, :] == 0, -1, (t_us[None, :] - dt_us) // period[:, None])
            counts = [per_step_dist * nb, np.full(n, nb), np.where(walks, nb, 0), (f_now > f_prev).sum(axis=1)]
            noise = tuple(np.zeros((n, max(1, int(c.max())), 3)) for c in counts)
            for j in range(n):
                if VI[j, kernel.VI_DIVERGED] < 0:
                    for s, c in enumerate(counts):
                        if c[j]:
                            gens[j][s].standard_normal(out=noise[s][j, : c[j]])
            nz_at[:] = 0
            for step0 in range(block0, block0 + nb, chunk):
                if stop is not None and stop.is_set():
                    raise _Stopped
                k = min(chunk, block0 + nb - step0)
                _fly_chunk(
                    batch, C, I, step0, k, dt_us, substeps, pdt_us, pdt, VS, VI, QT, QSQ, CS, CI, noise, nz_at, out
                )
                rows = out[:k]
                columns = _columns(rows)
                acc.add(columns, np.arange(step0, step0 + k, dtype=np.int64) * dt_us * 1e-6)
                for j in kept:
                    kept[j].append(rows[:, j].copy())
                if batch.sink is not None:
                    batch.sink.add(ns, columns)
    results = []
    for j, (_, f) in enumerate(batch.flights):
        diverged = bool(VI[j, kernel.VI_DIVERGED] >= 0)
        sc = f.params.scenario
        run = {
            "scenario": sc.name,
            "controller": f.controller,
            "seed": int(f.seed),
            "mode": "inprocess",
            "duration_s": float(steps * sc.control_dt_s),
            "control_dt_s": float(sc.control_dt_s),
        }
        groups = acc.groups(j)
        run.update({g: None for g in groups} if diverged else groups)
        flown = int(VI[j, kernel.VI_DIVERGED]) + 1 if diverged else steps
        run["flight"] = {
            "completed": not diverged,
            "steps": flown,
            "failsafe_steps": 0,
            "diverged": diverged,
            **metrics.flight_keys(acc.lost_control(j, flown if diverged else None)),
        }
        if (drawn := truth_group(f.params, f.seed)) is not None:
            run["truth"] = drawn
        if batch.sink is not None:
            batch.sink.end(ns[j], flown)
        record = None
        if j in kept:
            table = np.concatenate(kept[j])[:flown]
            record = FlightRecord(*record_meta(f.params, f.controller, int(f.seed)), _columns(table))
        results.append(FlightResult(run, record))
    return results


def _fly_chunk(batch: _Batch, *args: Any) -> None:
    """The kernel's step over a chunk; numba's error compiling a controller as one line naming it."""
    try:
        batch.kernel.fly_chunk(*args)
    except Exception as exc:
        if type(exc).__module__.startswith("numba"):
            raise compose.compile_error(exc, batch.kinds) from None
        raise


def _columns(rows: np.ndarray) -> dict[str, np.ndarray]:
    """Named record columns of rows (..., RECORD_WIDTH); one-wide columns lose their last axis."""
    data, o = {}, 0
    for name, width in kernel.RECORD_COLUMNS:
        data[name] = rows[..., o] if width == 1 else rows[..., o : o + width]
        o += width
    return data
