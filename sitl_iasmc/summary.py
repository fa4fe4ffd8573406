"""Statistics over many flights: per controller (or grid point), the mean, standard deviation, 95%
interval of the mean and the worst flight of each headline metric. Pure: runs in, rows out.

A diverged flight has no metrics: it is counted, never averaged. A flight that lost control
(flight.lost_control: sitl_iasmc/metrics.py) has its metrics, averaged with the others, and is counted
beside the diverged ones (a diverged flight lost control too).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from sitl_iasmc.metrics import value

AXES = ("roll", "pitch", "yaw")

# (label, group, key): the metrics a summary reports, each per axis if it is a 3-list
HEADLINE = (
    ("angle RMSE after 2 s [deg]", "angles", "rmse_after_2s_deg"),
    ("max |angle error| after 2 s [deg]", "angles", "max_abs_after_2s_deg"),
    ("rate RMSE after 2 s [deg/s]", "rates", "rmse_after_2s_deg_s"),
    ("torque total variation [N m/s]", "torque", "tv_nm_s"),
    ("torque power above 20 Hz", "torque", "hf_share_20hz"),
    ("effort after 3 s [N m]", "torque", "effort_mean_after_3s_nm"),
    ("estimator RMSE [deg]", "ekf", "rmse_deg"),  # the EKF unless --estimator
)


@dataclass(frozen=True)
class Stat:
    n: int
    mean: float
    std: float
    ci95: float  # half-width of the 95% interval of the mean (Student's t)
    worst: float  # the largest value
    worst_seed: int | None


def t975(df: int) -> float:
    """Student's t 97.5 % quantile at df degrees of freedom, the factor of a 95 % interval of the mean:
    scipy.special's stdtrit, the very bits of scipy.stats.t.ppf, without importing scipy.stats (about a
    second, in every process that summarises)."""
    from scipy.special import stdtrit

    return float(stdtrit(df, 0.975))


def describe(values: np.ndarray, seeds: list[int]) -> Stat:
    """Statistics of finite values (NaN entries, e.g. a window a flight never reached, are left out)."""
    v = np.asarray(values, dtype=float)
    ok = np.isfinite(v)
    n = int(ok.sum())
    if n == 0:
        return Stat(0, math.nan, math.nan, math.nan, math.nan, None)
    x = v[ok]
    std = float(np.std(x, ddof=1)) if n > 1 else math.nan
    ci = t975(n - 1) * std / math.sqrt(n) if n > 1 else math.nan
    worst = int(np.argmax(np.where(ok, v, -np.inf)))
    return Stat(n, float(np.mean(x)), std, ci, float(v[worst]), seeds[worst])


def share(flags: np.ndarray) -> tuple[float, float, float]:
    """A share of flights and its 95% Wilson interval: (share, low, high)."""
    flags = np.asarray(flags, dtype=bool)
    n = len(flags)
    if n == 0:
        return math.nan, math.nan, math.nan
    p, z = flags.mean(), 1.959963984540054
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return float(p), float(max(0.0, centre - half)), float(min(1.0, centre + half))


def lost_control(run: dict[str, Any]) -> bool:
    """Whether a flight lost control (a diverged one did)."""
    flight = run.get("flight") or {}
    return bool(flight.get("lost_control") or flight.get("diverged"))


def summarise(runs: list[dict[str, Any]], headline=HEADLINE) -> list[dict[str, Any]]:
    """One row per controller and metric (and axis): the statistics over its flights that did not diverge;
    each row also counts the controller's flights that lost control (`lost_control`) and diverged."""
    rows = []
    for controller in dict.fromkeys(r["controller"] for r in runs):
        mine = [r for r in runs if r["controller"] == controller]
        flown = [r for r in mine if not (r.get("flight") or {}).get("diverged")]
        lost = sum(lost_control(r) for r in mine)
        seeds = [r["seed"] for r in flown]
        if not flown:  # nothing to average, but the controller is not left out of the table
            nan = math.nan
            rows.append(
                {
                    "controller": controller,
                    "metric": "",
                    "label": "every flight diverged",
                    "axis": "",
                    "flights": len(mine),
                    "lost_control": lost,
                    "diverged": len(mine),
                    "n": 0,
                    **dict.fromkeys(("mean", "std", "ci95", "worst"), nan),
                    "worst_seed": None,
                }
            )
            continue
        for label, group, key in headline:
            table = np.array([np.atleast_1d(np.asarray(value(r, group, key), dtype=float)) for r in flown])
            if table.size == 0:
                continue
            for axis in range(table.shape[1]):
                s = describe(table[:, axis], seeds)
                rows.append(
                    {
                        "controller": controller,
                        "metric": f"{group}.{key}" + (f".{AXES[axis]}" if table.shape[1] == 3 else ""),
                        "label": label,
                        "axis": AXES[axis] if table.shape[1] == 3 else "",
                        "flights": len(mine),
                        "lost_control": lost,
                        "diverged": len(mine) - len(flown),
                        "n": s.n,
                        "mean": s.mean,
                        "std": s.std,
                        "ci95": s.ci95,
                        "worst": s.worst,
                        "worst_seed": s.worst_seed,
                    }
                )
    return rows


def summary_table(rows: list[dict[str, Any]], title: str):
    """A rich table of `summarise` rows: mean +- 95% interval, std, worst (its seed), per controller."""
    from rich.markup import escape
    from rich.table import Table

    table = Table(title=escape(title))
    for col in ("controller", "metric", "axis", "mean +- 95%", "std", "worst (seed)"):
        table.add_column(col, justify="left" if col in ("controller", "metric", "axis") else "right")
    last = None
    for r in rows:
        who = r["controller"].upper() if r["controller"] != last else ""
        lost = r.get("lost_control", r["diverged"])
        if who and (r["diverged"] or lost):
            who += f" ({lost} of {r['flights']} lost control, {r['diverged']} diverged)"
        last = r["controller"]
        digits = 4 if "effort" in r["metric"] or "hf_share" in r["metric"] else 3
        if not r["n"]:
            table.add_row(who, escape(r["label"]), "", "-", "-", "-")
            continue
        table.add_row(
            who,
            escape(r["label"]) if r["axis"] in ("", "roll") else "",
            r["axis"],
            f"{r['mean']:.{digits}f} +- {r['ci95']:.{digits}f}",
            f"{r['std']:.{digits}f}",
            f"{r['worst']:.{digits}f} ({r['worst_seed']})",
        )
    return table
