"""The sweep's tables for the terminal (rich): one per grid point and controller, and the claims'
shares side by side. Grid points whose flights of a controller are the same (a grid over another
controller's keys: Spec.summary_key) have one table and one row, naming the points."""

from __future__ import annotations

import math

from rich.markup import escape
from rich.table import Table

from sitl_iasmc.sweep import verdicts
from sitl_iasmc.sweep.spec import AXES, Spec
from sitl_iasmc.sweep.stats import Summary

HEADLINE = (  # (label, column, digits); 3-axis columns read [roll pitch yaw]
    ("angle RMSE after 2 s [deg]", "angles.rmse_after_2s_deg", 3),
    ("max |angle error| after 2 s [deg]", "angles.max_abs_after_2s_deg", 2),
    ("rate RMSE [deg/s]", "rates.rmse_deg_s", 2),
    ("torque total variation after 3 s [N m/s]", "torque.tv_nm_s", 3),
    ("torque power above 20 Hz [share, 0-1]", "torque.hf_share_20hz", 3),
    ("effort after 3 s [N m]", "torque.effort_mean_after_3s_nm", 4),
    ("||s|| mean after 3 s [rad/s]", "sliding.norm_mean_after_3s", 3),
)
CLAIM_LABELS = {c.name: (c.claim, c.paper, c.short) for c in verdicts.CLAIMS} | {
    verdicts.CHATTER[0]: verdicts.CHATTER[1:]
}
MAX_GROUP_TABLES = 12


def _f(v: float, digits: int) -> str:
    return "-" if math.isnan(v) else f"{v:.{digits}f}"


def _p(percent: float) -> str:
    return "100" if round(percent, 1) == 100 else f"{percent:.1f}"


def _pct(share: float, lo: float, hi: float) -> tuple[str, str]:
    """`12.5 %` and `[3.1, 30.2]`; 100 as `100` (the README's `100 % [99.6, 100]`)."""
    if math.isnan(share):
        return "-", ""
    return f"{_p(100 * share)} %", "" if math.isnan(lo) else f"[{_p(100 * lo)}, {_p(100 * hi)}]"


def _index(summaries: list[Summary]) -> dict[tuple[int, str], dict[str, Summary]]:
    out: dict[tuple[int, str], dict[str, Summary]] = {}
    for s in summaries:
        out.setdefault((s.point, s.controller), {})[s.quantity] = s
    return out


def groups(spec: Spec, summaries: list[Summary]) -> list[tuple[list[int], str, dict[str, Summary]]]:
    """(grid points, controller, summaries by quantity): the grid points x controller of the same
    summaries together (the same flights), in the sweep's order of their first."""
    out: dict[tuple, tuple[list[int], str, dict[str, Summary]]] = {}
    for (p, c), by in _index(summaries).items():
        out.setdefault((spec.summary_key(p, c), c), ([], c, by))[0].append(p)
    return list(out.values())


def _where(spec: Spec, points: list[int]) -> str:
    return spec.points_label(points) if spec.axes else ""


def group_tables(spec: Spec, summaries: list[Summary]) -> list[Table]:
    """One table per grid point and controller (per set of grid points that fly the controller's same
    flights): the headline metrics axis by axis, then the claims."""
    tables = []
    for points, c, by in groups(spec, summaries)[:MAX_GROUP_TABLES]:
        div, lost = by.get("flight.diverged"), by.get("flight.lost_control")
        n = div.n if div else 0
        diverged = round(div.mean * n) if div and not math.isnan(div.mean) else 0
        lost_control = round(lost.mean * lost.n) if lost and not math.isnan(lost.mean) else diverged
        where = f"{_where(spec, points)}: " if spec.axes else ""
        shared = f"; the same flights at {len(points)} grid points" if len(points) > 1 else ""
        title = f"{where}{c.upper()}, {n} flights ({lost_control} lost control, {diverged} diverged{shared})"
        t = Table(title=escape(title))
        t.add_column("quantity", min_width=36)
        t.add_column("axis", no_wrap=True)
        for name in ("mean", "std", "95% interval", "worst", "seed"):
            t.add_column(name, justify="right", no_wrap=True)
        for label, column, digits in HEADLINE:
            axes = [(a, by.get(f"{column}.{a}")) for a in AXES] if f"{column}.roll" in by else [("", by.get(column))]
            for k, (axis, s) in enumerate(axes):
                if s is None:
                    continue
                ci = "-" if math.isnan(s.ci_low) else f"{_f(s.ci_low, digits)} .. {_f(s.ci_high, digits)}"
                t.add_row(
                    escape(label) if k == 0 else "",  # a label's [deg] is text, not rich markup
                    axis,
                    _f(s.mean, digits),
                    _f(s.std, digits),
                    ci,
                    _f(s.worst, digits),
                    str(s.worst_seed),
                )
        t.add_section()
        for name, (claim, paper, _) in CLAIM_LABELS.items():
            s = by.get(f"claim:{name}")
            if s is None:
                continue
            share, ci = _pct(s.mean, s.ci_low, s.ci_high)
            t.add_row(escape(f"holds: {claim} (paper: {paper})"), "", share, "", ci, "", "")
        tables.append(t)
    return tables


def claims_table(spec: Spec, summaries: list[Summary]) -> Table:
    """Share of flights (of seeds, for the pairwise chattering claim) where each claim holds, with its
    95% (Wilson) interval: one row per grid point and controller."""
    rows = groups(spec, summaries)
    names = [n for n in CLAIM_LABELS if any(f"claim:{n}" in by for _, _, by in rows)]
    t = Table(
        title="the paper's claims: % of flights where each holds, [95% interval]",
        caption="a flight that lost control or diverged holds no claim (its column reads as not holding)",
    )
    if spec.axes:
        t.add_column("grid point", overflow="fold", min_width=min(24, max(len(_where(spec, p)) for p, _, _ in rows)))
    t.add_column("controller", no_wrap=True, min_width=len("controller"))
    cells = []
    for _, _, by in rows:
        shown = []
        for n in names:
            s = by.get(f"claim:{n}")
            shown.append("n/a" if s is None else "\n".join(_pct(s.mean, s.ci_low, s.ci_high)))
        cells.append(shown)
    for i, n in enumerate(names):  # a share or an interval is never broken across lines
        widest = max((len(line) for row in cells for line in row[i].splitlines()), default=3)
        t.add_column(escape(CLAIM_LABELS[n][2]), justify="right", min_width=widest)
    for (points, c, _), shown in zip(rows, cells):
        t.add_row(*([escape(_where(spec, points))] if spec.axes else []), c.upper(), *shown)
    return t
