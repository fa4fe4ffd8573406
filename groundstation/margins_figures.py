"""`sitl-iasmc margins`' figure, as a PNG: one panel per perturbation, the mean over seeds of the angle
RMSE after 2 s divided by the controller's nominal mean, on its worst axis (the largest of the three
ratios, so a roll or pitch failure is not hidden under yaw's larger absolute RMSE), against the
perturbation's value; a line per controller, every value the search flew marked (a cross where some
seed lost control or diverged, at the panel's top edge where it has no RMSE), the bound as a horizontal
line, the margin as a dashed line and a diamond.

Drawn from margins.json's document alone; `series` and `ratio_ticks` hold what is drawn (tested without
pixels). The only module that draws margins (matplotlib, Agg backend).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.ticker import FixedFormatter, FixedLocator, NullFormatter  # noqa: E402

from groundstation.figures import save  # noqa: E402

FIGURE = "margins.png"
AXES = ("roll", "pitch", "yaw")


def worst_ratio(rmse: dict[str, float | None], nominal: dict[str, float | None]) -> float:
    """The largest over the axes of rmse / nominal (nan if an axis has none)."""
    out = []
    for a in AXES:
        x, n = rmse.get(a), nominal.get(a)
        if x is None or n is None or not (math.isfinite(x) and math.isfinite(n) and n > 0):
            return math.nan
        out.append(x / n)
    return max(out)


@dataclass(frozen=True)
class Series:
    """One controller's line in one panel."""

    controller: str
    points: list[tuple[float, float, bool]]  # (value, worst-axis RMSE / nominal, some seed lost control), by value
    margin: float | None
    margin_ratio: float  # the ratio at the margin (nan if none)
    limited_by: str | None


def series(doc: dict[str, Any], name: str) -> list[Series]:
    """Per controller with a nominal, what its line in `name`'s panel shows: the nominal (ratio 1) and every
    value flown."""
    out = []
    for c, entry in doc["margins"].items():
        r, nominal = entry["perturbations"][name], entry.get("nominal")
        if not nominal:
            continue
        n = nominal["rmse_deg"]
        points = [(r["nominal"], worst_ratio(n, n), nominal["lost_control"] > 0)]
        points += [(f["value"], worst_ratio(f["rmse_deg"], n), f["lost_control"] > 0) for f in r["flown"]]
        points.sort()
        at = {x: y for x, y, _ in points}
        margin = r["margin"]
        out.append(Series(c, points, margin, at.get(margin, math.nan), r.get("limited_by")))
    return out


def _fmt(t: float, digits: int) -> str:
    """t to `digits` significant digits, never in exponent notation (100, not 1e+02)."""
    text = f"{t:.{digits}g}"
    if "e" in text:
        text = f"{t:.{max(0, digits - 1 - math.floor(math.log10(abs(t))))}f}"
    return text


def _labels(ticks: list[float]) -> list[str]:
    """The ticks with the fewest significant digits (at least 2) that tell them all apart."""
    for digits in range(2, 10):
        labels = [_fmt(t, digits) for t in ticks]
        if len(set(labels)) == len(labels):
            return labels
    return [repr(t) for t in ticks]


def ratio_ticks(lo: float, hi: float, bound: float) -> tuple[list[float], list[str]]:
    """Log-axis ticks between lo and hi (> 0): 1-2-5 a decade (finer within one decade, only the decades
    over three), the bound and 1 always; labels distinct."""
    span = math.log10(hi / lo)
    subs = (1, 1.2, 1.5, 2, 3, 5, 7) if span <= 1 else (1, 2, 5) if span <= 3 else (1,)
    ticks = {1.0, float(bound)}
    for e in range(math.floor(math.log10(lo)) - 1, math.ceil(math.log10(hi)) + 1):
        ticks |= {s * 10.0**e for s in subs}
    ticks = sorted(round(t, 12) for t in ticks if lo <= t <= hi)
    return ticks, _labels(ticks)


def ratio_limits(ratios: list[float], bound: float) -> tuple[float, float]:
    """The y range of a panel: the finite ratios, 1 and the bound, with a margin on each side."""
    finite = [y for y in ratios if math.isfinite(y) and y > 0]
    return min([1.0, *finite]) / 1.15, max([bound, *finite]) * 1.3


def figure(doc: dict[str, Any], path: Path) -> Path:
    perturbations = doc["perturbations"]
    bound = float(doc["bound"])
    names = list(perturbations)
    cols = min(4, len(names))
    rows = math.ceil(len(names) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.6 * rows), squeeze=False)
    colors = {c: f"C{i}" for i, c in enumerate(doc["controllers"])}
    fig.suptitle(
        f"{doc['scenario']}: margins, {doc['seeds']['count']} seeds a value; mean angle RMSE after 2 s / its "
        f"nominal (worst axis); the bound {bound:g}x (dotted) and the margin (dashed, diamond)"
    )
    for ax, name in zip(axes.flat, names):
        p = perturbations[name]
        lines = series(doc, name)
        lo, hi = ratio_limits([y for s in lines for _, y, _ in s.points], bound)
        for s in lines:
            color = colors[s.controller]
            xs = [x for x, y, _ in s.points if math.isfinite(y)]
            ys = [y for _, y, _ in s.points if math.isfinite(y)]
            ax.plot(xs, ys, "-o", color=color, ms=3, lw=1)
            lost = [(x, y if math.isfinite(y) else hi / 1.05) for x, y, bad in s.points if bad]
            if lost:
                ax.plot(*zip(*lost), "x", color=color, ms=7, clip_on=False)
            if s.margin is not None:
                ax.axvline(s.margin, color=color, ls="--", lw=1)
                if math.isfinite(s.margin_ratio):
                    ax.plot([s.margin], [s.margin_ratio], "D", color=color, ms=6, mec="black", mew=0.6)
        ax.axhline(bound, color="black", ls=":", lw=1)
        ax.set_yscale("log")
        ax.set_ylim(lo, hi)
        ticks, labels = ratio_ticks(lo, hi, bound)
        ax.yaxis.set_major_locator(FixedLocator(ticks))
        ax.yaxis.set_major_formatter(FixedFormatter(labels))
        ax.yaxis.set_minor_formatter(NullFormatter())
        ax.tick_params(axis="y", which="both", labelsize=7)
        ax.set_title(p["label"], fontsize=10)
        unit = "scale of the nominal" if p["unit"] == "x" else p["unit"]
        ax.set_xlabel(f"{p['key']} [{unit}]", fontsize=8)
        ax.set_ylabel("RMSE / nominal (worst axis)", fontsize=8)
        ax.grid(True, alpha=0.3, which="both")
    for ax in list(axes.flat)[len(names) :]:
        ax.axis("off")
    handles = [Line2D([], [], color=colors[c], marker="o", ms=3, lw=1, label=c.upper()) for c in doc["margins"]]
    handles += [
        Line2D(
            [], [], color="gray", marker="x", ms=7, ls="", label="some seed lost control or diverged (top: no RMSE)"
        ),
        Line2D([], [], color="gray", marker="D", ms=6, mec="black", ls="--", lw=1, label="margin"),
        Line2D([], [], color="black", ls=":", lw=1, label=f"bound {bound:g}x nominal"),
    ]
    where = list(axes.flat)[len(names)] if len(names) < rows * cols else axes.flat[0]
    where.legend(handles=handles, loc="center" if where is not axes.flat[0] else "best", fontsize=8)
    fig.tight_layout()
    return save(fig, path)  # a file it cannot write: one line naming it (figures.FigureError)
