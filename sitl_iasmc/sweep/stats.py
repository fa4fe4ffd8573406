"""Summaries per grid point and controller: mean, standard deviation, 95% interval of the mean, worst
flight, and the share of flights meeting each of the paper's claims with its 95% interval. Pure."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import pyarrow as pa

from sitl_iasmc.summary import t975
from sitl_iasmc.sweep import verdicts
from sitl_iasmc.sweep.spec import Spec

Z95 = 1.959963984540054


@dataclass
class Summary:
    point: int
    controller: str
    quantity: str  # a results.parquet column, or `claim:NAME`
    n: int
    mean: float  # for a share (claims, booleans): the share
    std: float
    ci_low: float
    ci_high: float
    worst: float  # the value farthest from zero (the largest, for the metrics here)
    worst_seed: int | None


def mean_interval(x: np.ndarray) -> tuple[float, float, float, float]:
    """(mean, std, low, high): the t interval of the mean at 95%; nan where undefined."""
    n = len(x)
    if n == 0:
        return (math.nan,) * 4
    mean = float(np.mean(x))
    if n == 1:
        return mean, math.nan, math.nan, math.nan
    std = float(np.std(x, ddof=1))
    half = t975(n - 1) * std / math.sqrt(n)
    return mean, std, mean - half, mean + half


def wilson(k: int, n: int) -> tuple[float, float, float]:
    """(share, low, high): the Wilson score interval at 95% (sound near 0 and 1, unlike p +- 2 se)."""
    if n == 0:
        return (math.nan,) * 3
    p = k / n
    denom = 1 + Z95**2 / n
    center = (p + Z95**2 / (2 * n)) / denom
    half = Z95 * math.sqrt(p * (1 - p) / n + Z95**2 / (4 * n * n)) / denom
    return p, 0.0 if k == 0 else max(0.0, center - half), 1.0 if k == n else min(1.0, center + half)


def _claim_columns(names: list[str]) -> list[str]:
    wanted = (
        "angles.",
        "rates.rmse_deg_s",
        "sliding.",
        "torque.",
        "gains.k_max_seen",
        "flight.diverged",
        "flight.lost_control",
    )
    return [n for n in names if n.startswith(wanted)]


def summarize(spec: Spec, results: pa.Table, rows: np.ndarray, leading: list[str]) -> list[Summary]:
    """Every metric and claim per (grid point, controller), in the sweep's order (`rows`: the row number
    of each result). A grid point x controller whose flights another's are (Spec.summary_key) has that
    one's summaries, computed once."""
    keys = [spec.row(int(r)) for r in rows]
    seeds = np.array([k[2] for k in keys])
    groups: dict[tuple[int, str], list[int]] = {}
    for i, (p, c, _) in enumerate(keys):
        groups.setdefault((p, c), []).append(i)
    names = [n for n in results.column_names if n not in leading]
    columns = {n: results[n].to_pylist() for n in names}
    claim_rows = results.select(_claim_columns(results.column_names)).to_pylist()
    by_key = {k: i for i, k in enumerate(keys)}
    out: list[Summary] = []
    done: dict[tuple, list[Summary]] = {}
    for (p, c), idx in groups.items():
        key = (spec.summary_key(p, c), tuple(seeds[idx]))
        if key in done:
            out += [dataclasses.replace(s, point=p) for s in done[key]]
            continue
        start = len(out)
        k_max = spec.points[p].params.iasmc.k_max
        for name in names:
            values = [columns[name][i] for i in idx]
            kept = [(v, int(seeds[i])) for v, i in zip(values, idx) if v is not None]
            if kept and isinstance(kept[0][0], bool):
                share = wilson(sum(v for v, _ in kept), len(kept))
                out.append(Summary(p, c, name, len(kept), share[0], math.nan, share[1], share[2], math.nan, None))
                continue
            if kept and not isinstance(kept[0][0], (int, float)):
                continue
            x = np.array([v for v, _ in kept], dtype=float)
            mean, std, lo, hi = mean_interval(x)
            w = int(np.argmax(np.abs(x))) if len(x) else -1
            out.append(
                Summary(
                    p,
                    c,
                    name,
                    len(x),
                    mean,
                    std,
                    lo,
                    hi,
                    float(x[w]) if len(x) else math.nan,
                    kept[w][1] if len(x) else None,
                )
            )
        judged: dict[str, list[bool]] = {}
        for i in idx:
            for claim, v in verdicts.judge(claim_rows[i], c, k_max).items():
                if v is not None:
                    judged.setdefault(claim, []).append(v)
            if c == verdicts.ADAPTIVE and verdicts.CLASSICAL in spec.controllers:
                smc = by_key.get((p, verdicts.CLASSICAL, int(seeds[i])))
                v = verdicts.chatter(claim_rows[i], claim_rows[smc] if smc is not None else None)
                if v is not None:
                    judged.setdefault(verdicts.CHATTER[0], []).append(v)
        for claim, vs in judged.items():
            share, lo, hi = wilson(sum(vs), len(vs))
            out.append(Summary(p, c, f"claim:{claim}", len(vs), share, math.nan, lo, hi, math.nan, None))
        done[key] = out[start:]
    return out


def csv_rows(spec: Spec, summaries: list[Summary]) -> tuple[list[str], list[list[Any]]]:
    """summary.csv: the point's swept columns, controller, quantity and the numbers."""
    swept = [c for a in spec.axes for c in a.columns()]
    header = [
        "point",
        *swept,
        "controller",
        "quantity",
        "n",
        "mean",
        "std",
        "ci95_low",
        "ci95_high",
        "worst",
        "worst_seed",
    ]
    rows = []
    for s in summaries:
        cols = spec.points[s.point].columns
        nums = [s.mean, s.std, s.ci_low, s.ci_high, s.worst]
        rows.append(
            [
                s.point,
                *(cols[c] for c in swept),
                s.controller,
                s.quantity,
                s.n,
                *("" if math.isnan(v) else repr(float(v)) for v in nums),
                "" if s.worst_seed is None else s.worst_seed,
            ]
        )
    return header, rows
