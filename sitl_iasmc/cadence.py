"""Cadences and budgets on a clock the caller reads (no clock here): what a process does once a period,
and how much a flood can make it say.
"""

from __future__ import annotations


class Every:
    """`due(now)` is true once per period."""

    def __init__(self, period_s: float):
        self.period_s = period_s
        self._next = float("-inf")

    def due(self, now: float) -> bool:
        if now >= self._next:
            self._next = now + self.period_s
            return True
        return False


class Budget:
    """At most `count` events per `period_s`: `allow(now)` says whether this one may be told."""

    def __init__(self, count: int, period_s: float):
        self.count, self.period_s = count, period_s
        self._start, self._used = float("-inf"), 0

    def allow(self, now: float) -> bool:
        if now - self._start >= self.period_s:
            self._start, self._used = now, 0
        self._used += 1
        return self._used <= self.count
