"""The tuning loop: the reference candidates, then the optimiser's generations, each flown as one batch
of flights (candidates x training seeds) through a `fly` function (the sweep's Dask tasks in practice,
see dask_flyer), every evaluated candidate kept in the history as it is scored.

Determinism: a flight's metrics are the same bits whatever batch or worker flies it, the rows are put
back in candidate and seed order, and the optimisers are deterministic for their seed and scores; so a
run gives the same history and best whatever the workers. Resume: the optimiser is run again from the
start, and each generation the history already holds is answered from it instead of flown (the
candidates asked must be those of the history, bit for bit: else the run is refused), so an
interrupted run that is resumed ends exactly as an uninterrupted one.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from sitl_iasmc import truth
from sitl_iasmc.params import Params
from sitl_iasmc.tune import objective, optimisers
from sitl_iasmc.tune.objective import Score
from sitl_iasmc.tune.spec import TuneSpec

# fly(params of each candidate, seeds, controller, tag) -> each candidate's rows, in seed order
Fly = Callable[[Sequence[Params], Sequence[int], str, str], list[list[dict[str, Any]]]]
ROLES = ("start", "defaults", "search")


class TuneError(RuntimeError):
    """A one-line reason the run cannot go on (a history that does not match the run)."""


@dataclass
class Candidate:
    generation: int  # 0: the references (start, defaults); 1..: the optimiser's generations
    index: int
    role: str
    values: dict[str, float]  # each search dimension's value
    u: list[float]  # its point in the unit cube
    params: Params
    score: Score


@dataclass
class Progress:
    generation: int
    generations: int
    flights_done: int  # search flights, replayed ones included
    flights_total: int
    flown_now: int  # flights this process flew (not replayed), references included
    elapsed_s: float
    best: Candidate | None
    diverged_candidates: int
    lost_control_candidates: int = 0  # the diverged ones included


@dataclass
class Result:
    best: Candidate
    start: Candidate
    defaults: Candidate | None
    history: list[Candidate]
    record: dict[str, Any]
    validation: dict[str, Score] = field(default_factory=dict)


class Tuner:
    def __init__(
        self,
        spec: TuneSpec,
        fly: Fly,
        previous: list[dict[str, Any]] | None = None,
        on_generation: Callable[[list[Candidate]], None] | None = None,
        on_progress: Callable[[Progress], None] | None = None,
    ):
        self.spec, self._fly = spec, fly
        self.history: list[Candidate] = []
        self.cache = _cache(previous or [], spec)
        self.on_generation, self.on_progress = on_generation, on_progress
        self.generation = 0
        self.flown = 0
        self.t0 = time.perf_counter()

    # --- flying ---------------------------------------------------------------------------------------

    def _scores(self, params: list[Params], seeds: Sequence[int], tag: str) -> list[Score]:
        rows = self._fly(params, list(seeds), self.spec.controller, tag)
        self.flown += sum(len(r) for r in rows)
        extremes: list[list[dict[str, Any]]] = [[] for _ in params]
        if self.spec.extremes:  # each candidate at each end of the uncertainty set, on the first seed
            ends = [truth.with_truth(p, {k: v}) for p in params for k, _, v in self.spec.extremes]
            got = self._fly(ends, [seeds[0]], self.spec.controller, f"{tag}-extremes")
            self.flown += len(got)
            e = len(self.spec.extremes)
            extremes = [[r for rs in got[i * e : (i + 1) * e] for r in rs] for i in range(len(params))]
        return [objective.score(r, self.spec.max_tv, x) for r, x in zip(rows, extremes)]

    def _keep(self, cands: list[Candidate], replayed: bool) -> None:
        self.history += cands
        if self.on_generation and not replayed:
            self.on_generation(self.history)
        if self.on_progress:
            self.on_progress(self.progress())

    def progress(self) -> Progress:
        s = self.spec
        return Progress(
            self.generation,
            s.generations,
            self.generation * s.per_generation,
            s.generations * s.per_generation,
            self.flown,
            time.perf_counter() - self.t0,
            self.best(),
            sum(c.score.diverged > 0 for c in self.history),
            sum(c.score.lost_control > 0 for c in self.history),
        )

    def best(self) -> Candidate | None:
        i = objective.best_index([c.score for c in self.history])
        return None if i is None else self.history[i]

    # --- the run --------------------------------------------------------------------------------------

    def references(self) -> tuple[Candidate, Candidate | None]:
        """The start and (if it differs) the scenario's own gains, on the training seeds."""
        s = self.spec
        cached = self.cache.get(0)
        values = [s.space.values_of(s.start)]
        params = [s.start]
        roles = ["start"]
        if s.defaults != s.start:
            values.append(s.space.values_of(s.defaults))
            params.append(s.defaults)
            roles.append("defaults")
        if cached is not None:
            cands = [
                Candidate(0, i, r, v, s.space.to_unit(v), p, sc)
                for i, (r, v, p, sc) in enumerate(zip(roles, values, params, cached[1]))
            ]
            if [c["role"] for c in cached[2]] != roles:
                raise TuneError("--resume: the history's reference candidates are not this run's")
        else:
            scores = self._scores(params, s.seeds, "g0-references")
            cands = [
                Candidate(0, i, r, v, s.space.to_unit(v), p, sc)
                for i, (r, v, p, sc) in enumerate(zip(roles, values, params, scores))
            ]
        self._keep(cands, replayed=cached is not None)
        return cands[0], (cands[1] if len(cands) > 1 else None)

    def evaluate(self, u: np.ndarray) -> np.ndarray:
        """One generation: the optimiser's candidates (P, D) in the unit cube -> their scores."""
        s = self.spec
        g = self.generation + 1
        if g > s.generations:
            raise optimisers.Spent
        values = [s.space.from_unit(row) for row in u]
        cached = self.cache.get(g)
        if cached is not None:
            if cached[0].shape != u.shape or not np.array_equal(cached[0], u):
                raise TuneError(
                    f"--resume: generation {g} asks other candidates than the history holds "
                    "(another version of sitl-iasmc or of the optimiser?); start afresh without --resume"
                )
            params = [s.space.apply(s.start, v) for v in values]
            cands = [
                Candidate(g, i, "search", v, [float(x) for x in row], p, sc)
                for i, (v, row, p, sc) in enumerate(zip(values, u, params, cached[1]))
            ]
        else:
            params = [s.space.apply(s.start, v) for v in values]
            scores = self._scores(params, s.seeds, f"g{g}")
            cands = [
                Candidate(g, i, "search", v, [float(x) for x in row], p, sc)
                for i, (v, row, p, sc) in enumerate(zip(values, u, params, scores))
            ]
        self.generation = g
        self._keep(cands, replayed=cached is not None)
        return np.array([c.score.score for c in cands], dtype=float)

    def run(self) -> Result:
        s = self.spec
        start, defaults = self.references()
        x0 = np.clip(np.array(start.u, dtype=float), 0.0, 1.0)
        record = optimisers.run(s.optimiser, self.evaluate, x0, s.population, s.generations, s.search_seed)
        best = self.best()
        assert best is not None
        return Result(best, start, defaults, self.history, record)

    def validate(self, result: Result) -> None:
        """Fly the best, the start and the defaults on the validation seeds (never seen by the search)."""
        s = self.spec
        if not s.validate_seeds:
            return
        named = {"best": result.best, "start": result.start}
        if result.defaults is not None:
            named["defaults"] = result.defaults
        scores = self._scores([c.params for c in named.values()], s.validation_seeds, "validation")
        result.validation = dict(zip(named, scores))


def _cache(rows: list[dict[str, Any]], spec: TuneSpec) -> dict[int, tuple[np.ndarray, list[Score], list[dict]]]:
    """The history's generations: each one's points in the cube, scores and rows, by generation."""
    from sitl_iasmc.tune.history import score_of

    dims = spec.space.dims
    by_gen: dict[int, list[dict[str, Any]]] = {}
    for r in rows:
        by_gen.setdefault(int(r["generation"]), []).append(r)
    out = {}
    for g, rs in by_gen.items():
        rs.sort(key=lambda r: r["index"])
        u = np.array([[r[f"u.{d}"] for d in dims] for r in rs], dtype=float)
        out[g] = (u, [score_of(r) for r in rs], rs)
    return out


def dask_flyer(client, token: str, workers: int, on_flights: Callable[[int], None] | None = None) -> Fly:
    """A Fly on a Dask client: each batch cut into about one task per worker (at least MIN_TASK flights
    each), flown by the sweep's tasks (sweep.task.fly_chunk via sweep.cluster.fly)."""
    from sitl_iasmc.sweep import cluster
    from sitl_iasmc.sweep.task import FLIGHT, Chunk

    def fly(params: Sequence[Params], seeds: Sequence[int], controller: str, tag: str) -> list[list[dict]]:
        flights = [(c, s) for c in range(len(params)) for s in seeds]
        n = len(flights)
        tasks = max(1, min(max(1, workers), n // MIN_TASK))
        per = math.ceil(n / tasks)
        chunks = []
        for a in range(0, n, per):
            block = tuple((f, flights[f][0], controller, flights[f][1]) for f in range(a, min(n, a + per)))
            points = sorted({b[1] for b in block})
            chunks.append(Chunk((block,), {p: params[p] for p in points}))
        got: dict[int, dict] = {}

        def done(_chunk, rows):
            for r in rows:
                got[r[FLIGHT]] = r
            if on_flights:
                on_flights(len(rows))

        cluster.fly(client, chunks, f"tune-{token}-{tag}", done)
        k = len(seeds)
        return [[got[c * k + j] for j in range(k)] for c in range(len(params))]

    return fly


MIN_TASK = 16  # flights: below this a task's scheduling costs more than its flights save
