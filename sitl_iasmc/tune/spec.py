"""What a tuning run is: the controller and its search space, the start and reference parameters, the
training and validation seeds, the TV limit, the optimiser and the budget; resolved and checked before
anything flies (each bad input one ParamError line), and its identity, which --resume compares.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass
from typing import Any

from sitl_iasmc import truth
from sitl_iasmc.params import ParamError, Params, load_params
from sitl_iasmc.tune import optimisers, space

MAX_TV = (0.60, 0.60, 1.20)  # N m/s: 1.2x the paper disturbance's own total variation (0.50 0.50 1.00)
SEEDS, VALIDATE_SEED, VALIDATE_SEEDS = 20, 1001, 500  # validation: >= 500 seeds the tuner never saw
BUDGET = 12_000  # flights
TV_WINDOW_S = 3.0  # the torque metrics start at 3 s: a flight must be longer


@dataclass(frozen=True)
class TuneSpec:
    scenario: str
    config: str | None
    overrides: tuple[str, ...]
    controller: str
    space: space.Space
    start: Params  # the values in effect: the first point
    defaults: Params  # the start with the tuned gains at the scenario's own values (the paper's, for paper-attitude)
    first_seed: int
    n_seeds: int
    validate_seed: int
    validate_seeds: int
    max_tv: tuple[float, float, float]
    budget: int
    optimiser: str
    population: int
    search_seed: int
    notes: tuple[str, ...] = ()
    # With an [uncertainty] set: each key at each end of its range, the rest nominal (truth.extremes),
    # flown beside the draws on the first training seed; a candidate that loses control on one of them
    # ranks as one that lost control (tune/objective.py). Empty without a set.
    extremes: tuple[tuple[str, str, Any], ...] = ()

    @property
    def seeds(self) -> range:
        return range(self.first_seed, self.first_seed + self.n_seeds)

    @property
    def validation_seeds(self) -> range:
        return range(self.validate_seed, self.validate_seed + self.validate_seeds)

    @property
    def per_generation(self) -> int:
        return self.population * (self.n_seeds + len(self.extremes))

    @property
    def generations(self) -> int:
        return self.budget // self.per_generation

    def identity(self) -> dict[str, Any]:
        """What makes two runs the same run (what --resume compares); the budget is not in it: a resume
        may give a larger one and continue."""
        return json.loads(
            json.dumps(
                {
                    "controller": self.controller,
                    "gains": self.space.describe(),
                    "seeds": {"first": self.first_seed, "count": self.n_seeds},
                    "validation_seeds": {"first": self.validate_seed, "count": self.validate_seeds},
                    "max_tv_nm_s": list(self.max_tv),
                    "optimiser": self.optimiser,
                    "population": self.population,
                    "search_seed": self.search_seed,
                    "params": self.start.to_dict(),
                }
            )
        )

    def describe(self) -> dict[str, Any]:
        return {
            "scenario": self.scenario,
            "config": self.config,
            "set": list(self.overrides),
            "budget_flights": self.budget,
            "generations": self.generations,
            "flights_per_generation": self.per_generation,
            "objective": "mean over roll, pitch, yaw of the mean over the training seeds of angles.rmse_after_2s_deg",
            "constraint": "mean over the training seeds of torque.tv_nm_s <= max_tv_nm_s, per axis; no flight diverged"
            + (" or lost control, the set's extremes included" if self.extremes else " or lost control"),
            "uncertainty": [f"{k} {end} {v}" for k, end, v in self.extremes] or None,
            **self.identity(),
        }


def parse_max_tv(text: str | None) -> tuple[float, float, float]:
    if text is None:
        return MAX_TV
    parts = [p.strip() for p in text.split(",")]
    try:
        values = tuple(float(p) for p in parts)
    except ValueError:
        raise ParamError(f"--max-tv {text}: expected three numbers R,P,Y in N m/s (e.g. 0.6,0.6,1.2)") from None
    if len(values) != 3:
        raise ParamError(f"--max-tv {text}: expected three numbers R,P,Y (roll, pitch, yaw), got {len(values)}")
    for axis, v in zip(("roll", "pitch", "yaw"), values):
        if not math.isfinite(v) or v <= 0:
            raise ParamError(f"--max-tv {text}: the {axis} limit must be a number > 0 N m/s (got {v:g})")
    return values  # type: ignore[return-value]


def _defaults(sp: space.Space, scenario: str, start: Params) -> Params:
    """start with the tuned keys at the scenario's own values (before --config and --set); k_init is
    searched as a fraction of k_max, so the reference takes the scenario's k_max with it."""
    own = load_params(scenario)
    keys = sp.tuned_keys()
    keys += [(s, "k_max") for s, k in keys if k == "k_init" and (s, "k_max") not in keys]
    updates: dict[str, Any] = {}
    for section, key in keys:
        base = updates.get(section, getattr(start, section))
        updates[section] = dataclasses.replace(base, **{key: getattr(getattr(own, section), key)})
    return start.replace(**updates)


def resolve(
    controller: str,
    scenario: str,
    config: str | None,
    overrides: list[str],
    first_seed: int | None,
    n_seeds: int | None,
    validate_seed: int | None,
    validate_seeds: int | None,
    max_tv: str | None,
    budget: int | None,
    gains: str | None,
    optimiser: str = "de",
    population: int | None = None,
    search_seed: int = 1,
) -> TuneSpec:
    """Check every input (one ParamError line each) and build the spec; nothing flies."""
    if optimiser not in optimisers.OPTIMISERS:
        raise ParamError(f"--optimiser {optimiser!r}: known: {', '.join(optimisers.OPTIMISERS)}")
    optimisers.check_available(optimiser)
    sp = space.resolve(controller, gains)
    limits = parse_max_tv(max_tv)
    start = load_params(scenario, config, list(overrides))
    if start.scenario.duration_s <= TV_WINDOW_S:
        raise ParamError(
            f"scenario.duration_s = {start.scenario.duration_s:g} s: the tuner's torque metrics start at "
            f"{TV_WINDOW_S:g} s, so flights must be longer"
        )
    notes = [*start.notes, *space.check_start(sp, start)]
    n_seeds = SEEDS if n_seeds is None else n_seeds
    first = start.scenario.seed if first_seed is None else first_seed
    v_first = VALIDATE_SEED if validate_seed is None else validate_seed
    v_n = VALIDATE_SEEDS if validate_seeds is None else validate_seeds
    for flag, v, least in (("--seeds", n_seeds, 1), ("--seed", first, 0), ("--validate-seed", v_first, 0)):
        if v < least:
            raise ParamError(f"{flag} must be >= {least} (got {v})")
    if v_n < 0:
        raise ParamError(f"--validate-seeds must be >= 0 (got {v_n}; 0 skips the validation)")
    if v_n and v_first < first + n_seeds and first < v_first + v_n:
        raise ParamError(
            f"the validation seeds {v_first}-{v_first + v_n - 1} overlap the training seeds "
            f"{first}-{first + n_seeds - 1}: validation must use seeds the tuner never saw"
        )
    pop = optimisers.default_population(len(sp.dims)) if population is None else population
    least_pop = 5 if optimiser == "de" else 2
    if pop < least_pop:
        raise ParamError(f"--population must be >= {least_pop} for {optimiser} (got {pop})")
    if search_seed < 0:
        raise ParamError(f"--search-seed must be >= 0 (got {search_seed})")
    budget = BUDGET if budget is None else budget
    extremes = tuple(truth.extremes(start)) if start.uncertainty.active else ()
    per = n_seeds + len(extremes)
    if budget < pop * per:
        flights = f"{n_seeds} seeds" + (f" + {len(extremes)} extremes of the uncertainty set" if extremes else "")
        raise ParamError(
            f"--budget {budget} is below one generation: {pop} candidates x {flights} = {pop * per} flights"
        )
    return TuneSpec(
        scenario,
        config,
        tuple(overrides),
        sp.controller,
        sp,
        start,
        _defaults(sp, scenario, start),
        first,
        n_seeds,
        v_first,
        v_n,
        limits,
        budget,
        optimiser,
        pop,
        search_seed,
        tuple(dict.fromkeys(notes)),
        extremes,
    )


def difference(there: dict[str, Any], here: dict[str, Any], path: str = "") -> str | None:
    """The first way two identities differ, as `path: X there, Y here`, or None if they are the same."""
    if isinstance(there, dict) and isinstance(here, dict):
        for key in [*there, *(k for k in here if k not in there)]:
            if key not in here or key not in there:
                side = "there" if key in there else "here"
                return f"{path}{key}: only {side}"
            d = difference(there[key], here[key], f"{path}{key}.")
            if d:
                return d
        return None
    if there != here:
        return f"{path.rstrip('.')}: {json.dumps(there)[:80]} there, {json.dumps(here)[:80]} here"
    return None
