"""How `tune` scores a candidate from its flights' metric rows (pure: rows in, numbers out).

Objective: the mean over the three axes of the angle RMSE after 2 s, each averaged over the seeds (deg):
equal weights, so a gain that helps roll and pitch counts even where yaw sits at the estimator's floor
(with the paper's EKF the yaw error hardly moves whatever flies; the worst axis would see only yaw).
Constraint: the mean over the seeds of the torque total variation after 3 s, per axis, at most
--max-tv. The optimisers minimise one score:

    feasible                  score = objective
    over the TV limit         score = INFEASIBLE + objective + INFEASIBLE x sum_i max(0, tv_i / limit_i - 1)
    any seed lost control     score = LOST_CONTROL x (1 + lost / flights) + objective
    any seed diverged         score = DIVERGED (and the candidate is counted as diverged)

so every feasible candidate ranks before every infeasible one, the infeasible by how far over they are;
then a candidate that lost control on some seed (flight.lost_control: sitl_iasmc/metrics.py; infeasible,
its TV not looked at), by the share of its flights that did, then by objective; and a diverged one last.
A diverged flight has lost control too: it is counted in both. The best is the feasible candidate of
lowest score (the lowest-scored one, marked infeasible, if none is feasible).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from sitl_iasmc.summary import t975

AXES = ("roll", "pitch", "yaw")
INFEASIBLE = 100.0
# Above any over-limit score (TV is at most 2 x limit / dt: 8,000 N m/s at 20 N m, 5 ms; under 1e8 for a
# --max-tv above 0.025 N m/s) and below DIVERGED whatever the share lost and the objective (<= 180 deg).
LOST_CONTROL = 1.0e8
DIVERGED = 1.0e9  # above any lost-control score
RMSE, MAX, TV, EFFORT = (
    "angles.rmse_after_2s_deg",
    "angles.max_abs_after_2s_deg",
    "torque.tv_nm_s",
    "torque.effort_mean_after_3s_nm",
)
RMSE_CI95 = "angles.rmse_after_2s_deg_ci95"  # history.parquet: the half-width of the mean's 95 % interval


@dataclass(frozen=True)
class Score:
    """A candidate's numbers on a set of seeds (means over the seeds; NaN where a flight diverged)."""

    score: float
    objective: float
    feasible: bool
    diverged: int  # flights
    flights: int  # every flight of the candidate (the uncertainty set's extremes included)
    rmse: tuple[float, float, float]
    max_err: tuple[float, float, float]
    tv: tuple[float, float, float]
    effort: float
    lost_control: int = 0  # flights (the diverged ones included)
    rmse_ci95: tuple[float, float, float] = (math.nan, math.nan, math.nan)  # half-width of the mean's 95 % interval

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in d.items()}


def _axis_means(rows: list[dict[str, Any]], column: str) -> tuple[float, float, float]:
    return tuple(float(np.mean([r[f"{column}.{a}"] for r in rows])) for a in AXES)  # type: ignore[return-value]


def _axis_ci95(rows: list[dict[str, Any]], column: str) -> tuple[float, float, float]:
    """Per axis, the half-width of the 95 % interval of the mean over the rows (Student's t)."""
    n = len(rows)
    if n < 2:
        return (math.nan,) * 3  # type: ignore[return-value]
    t = t975(n - 1)
    sd = [float(np.std([r[f"{column}.{a}"] for r in rows], ddof=1)) for a in AXES]
    return tuple(t * x / math.sqrt(n) for x in sd)  # type: ignore[return-value]


def score(rows: list[dict[str, Any]], max_tv: tuple[float, float, float], extremes: list[dict[str, Any]] = ()) -> Score:
    """The score of one candidate from its flights' rows (sweep.task.flatten columns). `extremes`: its
    flights at the ends of the uncertainty set (tune/spec.py), which count for control only: one that
    lost control or diverged makes the candidate one that lost control; they are not in the means."""
    n = len(rows)
    diverged = sum(bool(r.get("flight.diverged")) for r in rows)
    lost = sum(bool(r.get("flight.lost_control") or r.get("flight.diverged")) for r in [*rows, *extremes])
    flown = n + len(extremes)
    if diverged or n == 0:
        nan3 = (math.nan,) * 3
        return Score(DIVERGED, math.nan, False, diverged, flown, nan3, nan3, nan3, math.nan, lost)  # type: ignore[arg-type]
    rmse, mx, tv = (_axis_means(rows, c) for c in (RMSE, MAX, TV))
    effort = float(np.mean([r[EFFORT] for r in rows]))
    objective = float(np.mean(rmse))
    ci = _axis_ci95(rows, RMSE)
    if lost:
        score = LOST_CONTROL * (1.0 + lost / flown) + objective
        return Score(score, objective, False, 0, flown, rmse, mx, tv, effort, lost, ci)
    excess = sum(max(0.0, t / lim - 1.0) for t, lim in zip(tv, max_tv))
    feasible = excess == 0.0
    s = objective if feasible else INFEASIBLE + objective + INFEASIBLE * excess
    return Score(s, objective, feasible, 0, flown, rmse, mx, tv, effort, 0, ci)


def best_index(scores: list[Score]) -> int | None:
    """The best candidate: lowest score among the feasible, else the lowest score; first on ties."""
    if not scores:
        return None
    feasible = [i for i, s in enumerate(scores) if s.feasible]
    pool = feasible or list(range(len(scores)))
    return min(pool, key=lambda i: (scores[i].score, i))
