"""The sweep's tables for the terminal (rich): one per grid point and controller, and the claims'
shares side by side."""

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
    ("torque power above 20 Hz", "torque.hf_share_20hz", 3),
    ("effort after 3 s [N m]", "torque.effort_mean_after_3s_nm", 4),
    ("||s|| mean after 3 s [rad/s]", "sliding.norm_mean_after_3s", 3),
)
CLAIM_LABELS = {c.name: (c.claim, c.paper, c.short) for c in verdicts.CLAIMS} | {
    verdicts.CHATTER[0]: verdicts.CHATTER[1:]
}
MAX_GROUP_TABLES = 12


def _f(v: float, digits: int) -> str:
    return "-" if math.isnan(v) else f"{v:.{digits}f}"


def _pct(share: float, lo: float, hi: float) -> tuple[str, str]:
    if math.isnan(share):
        return "-", ""
    return f"{100 * share:.1f} %", f"[{100 * lo:.1f}, {100 * hi:.1f}]"


def _index(summaries: list[Summary]) -> dict[tuple[int, str], dict[str, Summary]]:
    out: dict[tuple[int, str], dict[str, Summary]] = {}
    for s in summaries:
        out.setdefault((s.point, s.controller), {})[s.quantity] = s
    return out


def group_tables(spec: Spec, summaries: list[Summary]) -> list[Table]:
    """One table per grid point and controller: the headline metrics axis by axis, then the claims."""
    tables = []
    for (p, c), by in list(_index(summaries).items())[:MAX_GROUP_TABLES]:
        div, lost = by.get("flight.diverged"), by.get("flight.lost_control")
        n = div.n if div else 0
        diverged = round(div.mean * n) if div and not math.isnan(div.mean) else 0
        lost_control = round(lost.mean * lost.n) if lost and not math.isnan(lost.mean) else diverged
        where = f"{spec.points[p].label()}: " if spec.axes else ""
        t = Table(title=escape(f"{where}{c.upper()}, {n} flights ({lost_control} lost control, {diverged} diverged)"))
        t.add_column("quantity")
        t.add_column("axis")
        for name in ("mean", "std", "95% interval", "worst", "seed"):
            t.add_column(name, justify="right")
        for label, column, digits in HEADLINE:
            axes = [(a, by.get(f"{column}.{a}")) for a in AXES] if f"{column}.roll" in by else [("", by.get(column))]
            for k, (axis, s) in enumerate(axes):
                if s is None:
                    continue
                ci = "-" if math.isnan(s.ci_low) else f"{_f(s.ci_low, digits)} .. {_f(s.ci_high, digits)}"
                t.add_row(
                    label if k == 0 else "",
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
            t.add_row(escape(f"holds: {claim}"), "", share, "", ci, escape(paper), "")
        tables.append(t)
    return tables


def claims_table(spec: Spec, summaries: list[Summary]) -> Table:
    """Share of flights (of seeds, for the pairwise chattering claim) where each claim holds, with its
    95% (Wilson) interval: one row per grid point and controller."""
    index = _index(summaries)
    names = [n for n in CLAIM_LABELS if any(f"claim:{n}" in by for by in index.values())]
    t = Table(
        title="the paper's claims: % of flights where each holds, [95% interval]",
        caption="a flight that lost control or diverged holds no claim (its column reads as not holding)",
    )
    if spec.axes:
        t.add_column("grid point", no_wrap=True, min_width=min(40, max(len(p.label()) for p in spec.points)))
    t.add_column("controller")
    for n in names:
        t.add_column(escape(CLAIM_LABELS[n][2]), justify="right")
    for (p, c), by in index.items():
        cells = []
        for n in names:
            s = by.get(f"claim:{n}")
            cells.append("n/a" if s is None else "\n".join(_pct(s.mean, s.ci_low, s.ci_high)))
        t.add_row(*([escape(spec.points[p].label())] if spec.axes else []), c.upper(), *cells)
    return t
