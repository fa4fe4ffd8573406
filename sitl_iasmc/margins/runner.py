"""The driver of `sitl-iasmc margins`: every (controller, perturbation) search at once, round by round.

A round is one batch: the nominal flights (round 1 only) and every search's proposals, each value flown
for every seed, all handed together to `fly` (the sweep's tasks on its Dask cluster: `dask_fly`), so the
fleet engine flies them in as few, as full fleets as the rounds allow. After the round each value's
flights are summed up (perturbations.stats), judged against the controller's nominal
(perturbations.failure: why it does not keep control, if it does not) and told to their search
(search.Search), which proposes the next round's. A margin is limited by what ended it: the failure at the
smallest value found lost ("lost_control" or "rmse_bound"), or the search's "cap".
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

from sitl_iasmc.margins.perturbations import (
    CAP,
    LOST_CONTROL,
    PERTURBATIONS,
    Perturbation,
    Stats,
    failure,
    over_bound,
    stats,
)
from sitl_iasmc.margins.search import LADDER, PER_ROUND, Search
from sitl_iasmc.params import ParamError, Params, load_params

FlyFn = Callable[[list[tuple[Params, str, int]]], list[dict[str, Any]]]
NOMINAL = "nominal"


@dataclass
class Target:
    """One controller's search for one perturbation, and the stats of every value it flew."""

    controller: str
    perturbation: Perturbation
    search: Search
    flown: dict[float, Stats] = field(default_factory=dict)
    keeps: dict[float, bool] = field(default_factory=dict)
    failures: dict[float, str | None] = field(default_factory=dict)  # perturbations.failure of each value

    def status(self, nominal_lost: bool) -> str:
        if nominal_lost:
            return "lost at nominal"
        if not self.search.done:
            return "searching"
        return "capped" if self.search.capped else "found"

    def limited_by(self, nominal_lost: bool) -> str | None:
        """What limits the margin: "lost_control" or "rmse_bound" (the failure at the smallest value found
        lost; "lost_control" if the nominal lost control already), "cap" if never lost; None while no
        value has been found lost and the search goes on."""
        if nominal_lost:
            return LOST_CONTROL
        lost_at = self.search.lost_at
        if lost_at is not None:
            return self.failures[lost_at]
        return CAP if self.search.capped else None


class Margins:
    def __init__(
        self,
        scenario: str,
        config: str | None,
        overrides: Sequence[str],
        controllers: Sequence[str],
        first_seed: int | None,
        n_seeds: int,
        bound: float,
        perturbations: Sequence[Perturbation] = PERTURBATIONS,
        ladder: int = LADDER,
        per_round: int = PER_ROUND,
    ):
        if n_seeds < 1:
            raise ParamError(f"--seeds must be >= 1 (got {n_seeds})")
        if not (math.isfinite(bound) and bound > 1):
            raise ParamError(f"--bound must be > 1 (got {bound:g}): the nominal itself is within 1x")
        # one key at a time, the rest nominal: a scenario's [uncertainty] set is not drawn from here
        self.scenario, self.config = scenario, config
        self.user_overrides = tuple(overrides)
        self.overrides = (*overrides, "uncertainty.enabled=false")
        self.base = load_params(scenario, config, list(self.overrides), first_seed)  # the nominal flights'
        self.switched_off = load_params(scenario, config, list(overrides)).uncertainty.active
        self.controllers = tuple(controllers)
        self.seeds = range(self.base.scenario.seed, self.base.scenario.seed + n_seeds)
        self.bound = bound
        self.ladder, self.per_round = ladder, per_round
        self.perturbations = tuple(p.at(self.base) for p in perturbations)  # each grid as the engine resolves
        self._params: dict[str, Params] = {}
        self.targets: list[Target] = []
        for p in self.perturbations:
            nominal = p.nominal(self.base)
            probe = Search(nominal, p.cap, p.resolution, p.direction, ladder, per_round)
            if probe.steps:
                self.params_at(p, probe.top)  # a value the loader refuses stops here, before anything flies
            self.targets += [
                Target(c, p, Search(nominal, p.cap, p.resolution, p.direction, ladder, per_round)) for c in controllers
            ]
        self.nominal: dict[str, Stats] = {}
        self.rounds = 0
        self.flights = 0

    def plant_notes(self) -> list[str]:
        """What makes the nominal plant other than the scenario's sections, one line each: the [uncertainty]
        set switched off, and every truth.* value (the scenario's or --config's [truth], or --set)."""
        out = []
        if self.switched_off:
            scenario = bool(self.scenario) and load_params(self.scenario, None, []).uncertainty.active
            whose = f"{self.scenario}'s" if scenario else f"{self.config}'s" if self.config else "the --set"
            out.append(f"flying the nominal plant: {whose} uncertainty set is switched off")
        layers = [
            (self.scenario, load_params(self.scenario, None, []).truth if self.scenario else None),
            (self.config, load_params(self.scenario, self.config, []).truth if self.config else None),
        ]
        for key, value in self.base.truth.values:
            if any(o.split("=", 1)[0].strip() == f"truth.{key}" for o in self.user_overrides):
                source = "--set"
            else:
                source = next(
                    (f"{name}'s [truth]" for name, t in layers if t is not None and t.get(key) == value), "[truth]"
                )
            shown = "[" + ", ".join(_g(x) for x in value) + "]" if isinstance(value, tuple) else _g(value)
            out.append(f"the nominal plant includes truth.{key}={shown} (from {source})")
        return out

    def params_at(self, p: Perturbation, value: float) -> Params:
        item = p.item(self.base, value)
        if item not in self._params:
            self._params[item] = load_params(self.scenario, self.config, [*self.overrides, item], self.seeds.start)
        return self._params[item]

    def nominal_lost(self, controller: str) -> bool:
        n = self.nominal.get(controller)
        return n is not None and (n.lost > 0 or not all(math.isfinite(x) for x in n.rmse_deg))

    def _active(self) -> list[Target]:
        return [t for t in self.targets if not self.nominal_lost(t.controller) and not t.search.done]

    @property
    def done(self) -> bool:
        return bool(self.nominal) and not self._active()

    def most_flights(self) -> int:
        """At most how many flights the whole run flies (the nominals and every search's values)."""
        per = len(self.seeds)
        return per * (len(self.controllers) + sum(t.search.most_values() for t in self.targets))

    def next_round(self) -> list[tuple[Any, Params, str, int]]:
        """The next round's flights as (tag, params, controller, seed); tag is NOMINAL or (target, value)."""
        out: list[tuple[Any, Params, str, int]] = []
        if not self.nominal:
            out += [(NOMINAL, self.base, c, s) for c in self.controllers for s in self.seeds]
        for t in self._active():
            for v in t.search.proposals():
                params = self.params_at(t.perturbation, v)
                out += [((id(t), v), params, t.controller, s) for s in self.seeds]
        return out

    def record(self, flights: list[tuple[Any, Params, str, int]], rows: list[dict[str, Any]]) -> None:
        """The rows of next_round()'s flights, in order."""
        groups: dict[Any, list[dict]] = {}
        for (tag, _, c, _), row in zip(flights, rows):
            groups.setdefault((NOMINAL, c) if tag == NOMINAL else tag, []).append(row)
        for c in self.controllers:
            if (NOMINAL, c) in groups:
                self.nominal[c] = stats(groups[(NOMINAL, c)])
        by_id = {id(t): t for t in self.targets}
        verdicts: dict[int, dict[float, bool]] = {}
        for key, got in groups.items():
            if key[0] == NOMINAL:
                continue
            t, v = by_id[key[0]], key[1]
            t.flown[v] = stats(got)
            t.failures[v] = failure(t.flown[v], self.nominal[t.controller], self.bound)
            t.keeps[v] = t.failures[v] is None
            verdicts.setdefault(key[0], {})[v] = t.keeps[v]
        for tid, keeps in verdicts.items():
            t = by_id[tid]
            if not self.nominal_lost(t.controller):
                t.search.record(keeps)
        self.rounds += 1
        self.flights += len(flights)

    def run(self, fly: FlyFn, after_round: Callable[[int, int], None] | None = None) -> None:
        """Fly round after round until every search is done; after_round(round, flights) after each."""
        while not self.done:
            flights = self.next_round()
            rows = fly([(p, c, s) for _, p, c, s in flights])
            self.record(flights, rows)
            if after_round is not None:
                after_round(self.rounds, len(flights))

    def target(self, controller: str, name: str) -> Target:
        return next(t for t in self.targets if t.controller == controller and t.perturbation.name == name)

    def describe(self) -> dict[str, Any]:
        """margins.json's results: per controller, its nominal and each perturbation's search."""
        out: dict[str, Any] = {}
        for c in self.controllers:
            n = self.nominal.get(c)
            entry: dict[str, Any] = {"nominal": n.describe() if n else None, "perturbations": {}}
            for p in self.perturbations:
                t = self.target(c, p.name)
                s = t.search
                limited_by = t.limited_by(self.nominal_lost(c))
                at = t.flown.get(s.lost_at) if s.lost_at is not None else None
                entry["perturbations"][p.name] = {
                    "status": t.status(self.nominal_lost(c)),
                    "nominal": s.nominal,
                    "margin": None if self.nominal_lost(c) else s.margin,
                    "capped": s.capped and not self.nominal_lost(c),
                    "limited_by": limited_by,
                    # the axes beyond the bound at lost_at, where the bound limits
                    "bound_axes": list(over_bound(at, n, self.bound))
                    if limited_by == "rmse_bound" and at and n
                    else [],
                    "lost_at": s.lost_at,
                    "cap": s.top,
                    "resolution": p.resolution,
                    "unit": p.unit,
                    "rounds": s.rounds,
                    "flown": [
                        {
                            "value": v,
                            "set": p.item(self.base, v),
                            "keeps_control": t.keeps[v],
                            "failure": t.failures[v],
                            **t.flown[v].describe(),
                        }
                        for v in sorted(t.flown, key=lambda v: abs(v - s.nominal))
                    ],
                }
            out[c] = entry
        return out


def _g(x: Any) -> str:
    return f"{x:g}" if isinstance(x, float | int) and not isinstance(x, bool) else str(x)


def dask_fly(client, workers: int, token: str, progress: Callable[[int], None] | None = None) -> FlyFn:
    """A FlyFn on a Dask client: each round's flights as the sweep's tasks, numbered on across rounds
    (so every task's key is new)."""
    from sitl_iasmc.sweep import batch

    flown = 0

    def fly(flights: list[tuple[Params, str, int]]) -> list[dict[str, Any]]:
        nonlocal flown
        rows = batch.fly(client, flights, token, workers, first=flown, progress=progress)
        flown += len(flights)
        return rows

    return fly


def local_fly(flights: list[tuple[Params, str, int]]) -> list[dict[str, Any]]:
    """A FlyFn in this process (no Dask): the same tasks, one after another."""
    from sitl_iasmc.sweep import batch
    from sitl_iasmc.sweep.task import fly_chunk

    rows = []
    for ch in batch.chunks(flights, len(flights) or 1):
        rows += fly_chunk(ch)
    return rows
