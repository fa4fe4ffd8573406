"""The search for one margin, as a pure state machine: it proposes values, is told which keep control,
and narrows the bracket until it is one resolution wide. No I/O, no clock, no dask: the driver
(margins/runner.py) flies every search's proposals of a round together in one batch of fleets.

The values lie on a grid: nominal + direction * k * resolution, k = 0 .. K, the last point as close to
the cap as the grid goes without passing it (direction +1 searches up from the nominal, -1 down; a
nominal at or past the cap leaves nothing to search, capped at the nominal). The
nominal (k = 0) is taken to keep control: the driver flies it first and judges it on its own.

- Round 1, bracketing: a ladder of `ladder` points, doubling from K / 2**(ladder-1) steps to K (the cap),
  flown at once, so a small margin and a large one are both bracketed in one round.
- Then bisection, `per_round` points a round: the bracket (a, b) (a the largest value known to keep
  control, b the smallest known to lose it) is cut into per_round + 1 equal parts, so it shrinks by
  per_round + 1 a round, until b = a + 1 step.

The margin is the value at a: the largest on the grid that keeps control with the next one lost. If the
cap keeps control, the search ends there, capped ("> cap"). The search assumes that losing control is
monotone in the value; where it is not (control lost at one value, kept at a larger one), the smallest
value found lost bounds the margin, so the margin is where control is first lost going out from the
nominal, to within the grid points flown.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

LADDER = 6  # bracketing points: the cap, and halving down to 1/32 of the way to it
PER_ROUND = 3  # bisection points a round: the bracket shrinks 4x a round


def grid_size(nominal: float, cap: float, resolution: float, direction: int = 1) -> int:
    """K: how many resolution steps from the nominal towards the cap, without passing it (0 if the
    nominal is at or past the cap)."""
    if not resolution > 0:
        raise ValueError(f"resolution must be > 0 (got {resolution})")
    return max(0, math.floor(direction * (cap - nominal) / resolution + 1e-9))


@dataclass
class Search:
    """One margin's search. `proposals()` gives the values to fly next (empty when done); `record()`
    takes, for those values, whether each keeps control."""

    nominal: float
    cap: float
    resolution: float
    direction: int = 1  # +1: search up from the nominal; -1: down
    ladder: int = LADDER
    per_round: int = PER_ROUND
    lo: int = 0  # steps: the largest known to keep control
    hi: int | None = None  # steps: the smallest known to lose control (None: none yet)
    tried: dict[int, bool] = field(default_factory=dict)  # every step flown: keeps control?
    rounds: int = 0

    def __post_init__(self):
        if self.ladder < 1 or self.per_round < 1:
            raise ValueError("ladder and per_round must be >= 1")
        if self.direction not in (1, -1):
            raise ValueError(f"direction must be 1 or -1 (got {self.direction})")
        self.steps = grid_size(self.nominal, self.cap, self.resolution, self.direction)

    def value(self, k: int) -> float:
        """The value `k` steps from the nominal (rounded to 12 digits: 0.0135, not 0.013500000000000002)."""
        return round(self.nominal + self.direction * k * self.resolution, 12)

    @property
    def done(self) -> bool:
        return self._next() == []

    @property
    def capped(self) -> bool:
        """Whether control was kept all the way to the cap (the margin is then "> cap")."""
        return self.hi is None and self.lo == self.steps and self.done

    @property
    def margin(self) -> float:
        """The largest value known to keep control (the margin once done; the bracket's low end before)."""
        return self.value(self.lo)

    @property
    def lost_at(self) -> float | None:
        """The smallest value known to lose control (None if none has)."""
        return None if self.hi is None else self.value(self.hi)

    @property
    def top(self) -> float:
        """The last value of the grid: the cap, as near as the grid goes."""
        return self.value(self.steps)

    def _next(self) -> list[int]:
        if self.steps == 0:
            return []
        if not self.tried:
            ladder = {max(1, math.ceil(self.steps / 2 ** (self.ladder - 1 - i))) for i in range(self.ladder)}
            return sorted(ladder)
        b = self.steps + 1 if self.hi is None else self.hi
        if self.hi is None and self.lo == self.steps:
            return []  # the cap kept control
        gap = b - self.lo
        if gap <= 1:
            return []
        n = min(self.per_round, gap - 1)
        ks = {self.lo + round(gap * j / (n + 1)) for j in range(1, n + 1)}
        return sorted(k for k in ks if self.lo < k < b and k not in self.tried)

    def most_values(self) -> int:
        """At most how many values the whole search flies: the ladder, then per_round a round until the
        widest bracket the ladder can leave is one step (what sizes the work before anything flies)."""
        if self.steps == 0:
            return 0
        ladder = sorted({max(1, math.ceil(self.steps / 2 ** (self.ladder - 1 - i))) for i in range(self.ladder)})
        edges = [0, *ladder, self.steps + 1]
        gap = max(b - a for a, b in zip(edges, edges[1:]))
        rounds = math.ceil(math.log(gap) / math.log(self.per_round + 1)) if gap > 1 else 0
        return len(ladder) + self.per_round * rounds

    def proposals(self) -> list[float]:
        return [self.value(k) for k in self._next()]

    def record(self, keeps: dict[float, bool]) -> None:
        """Whether each proposed value kept control; narrows the bracket."""
        steps = {self.value(k): k for k in self._next()}
        missing = set(steps) - set(keeps)
        if missing:
            raise ValueError(f"no verdict for {sorted(missing)}")
        for v, k in steps.items():
            self.tried[k] = bool(keeps[v])
        self.rounds += 1
        lost = [k for k, ok in self.tried.items() if not ok]
        self.hi = min(lost) if lost else None
        below = [k for k, ok in self.tried.items() if ok and (self.hi is None or k < self.hi)]
        self.lo = max([0, *below])

    def flown(self) -> list[float]:
        """Every value flown, in order."""
        return [self.value(k) for k in sorted(self.tried)]


def run(search: Search, keeps: Callable[[float], bool]) -> Search:
    """Drive a search to the end against a function (the tests' analytic ones; the driver batches rounds)."""
    while not search.done:
        search.record({v: keeps(v) for v in search.proposals()})
    return search
