"""`sitl-iasmc margins`' figure, as a PNG: one panel per perturbation, the mean over seeds of the angle
RMSE after 2 s (its worst axis) against the perturbation's value, a line per controller, every value
the search flew marked (a cross where some flight lost control), the margin as a dashed line.

Drawn from margins.json's document alone. The only module that draws margins (matplotlib, Agg backend).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.ticker import FormatStrFormatter, FuncFormatter, NullFormatter  # noqa: E402

FIGURE = "margins.png"
AXES = ("roll", "pitch", "yaw")


def _worst(rmse: dict[str, float | None]) -> float:
    v = [rmse.get(a) for a in AXES]
    return max(v) if all(x is not None and math.isfinite(x) for x in v) else math.nan  # type: ignore[type-var]


def _minor(every: bool):
    def label(y: float, _pos) -> str:
        mantissa = round(y / 10 ** math.floor(math.log10(y)), 6) if y > 0 else 0
        return f"{y:.3g}" if every or mantissa in (2, 5) else ""

    return label


def figure(doc: dict[str, Any], path: Path) -> Path:
    perturbations = doc["perturbations"]
    names = list(perturbations)
    cols = min(4, len(names))
    rows = math.ceil(len(names) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.6 * rows), squeeze=False)
    colors = {c: f"C{i}" for i, c in enumerate(doc["controllers"])}
    fig.suptitle(
        f"{doc['scenario']}: margins, {doc['seeds']['count']} seeds a value; mean angle RMSE after 2 s "
        f"(worst axis); dashed: the margin (bound {doc['bound']:g}x nominal per axis)"
    )
    for ax, name in zip(axes.flat, names):
        p = perturbations[name]
        for c, entry in doc["margins"].items():
            r = entry["perturbations"][name]
            nominal = entry.get("nominal")
            points = [(r["nominal"], _worst(nominal["rmse_deg"]), nominal["lost_control"] > 0)] if nominal else []
            points += [(f["value"], _worst(f["rmse_deg"]), f["lost_control"] > 0) for f in r["flown"]]
            points.sort()
            xs = [x for x, y, _ in points if math.isfinite(y)]
            ys = [y for _, y, _ in points if math.isfinite(y)]
            ax.plot(xs, ys, "-o", color=colors[c], ms=3, lw=1, label=c.upper())
            lost = [(x, y) for x, y, bad in points if bad and math.isfinite(y)]
            if lost:
                ax.plot(*zip(*lost), "x", color=colors[c], ms=7)
            if r["margin"] is not None:
                ax.axvline(r["margin"], color=colors[c], ls="--", lw=1)
        ax.set_yscale("log")
        ax.yaxis.set_major_formatter(FormatStrFormatter("%.3g"))
        lo, hi = ax.get_ylim()
        # within a decade every minor tick is labelled (else there may be no label at all); over two, none
        few = hi < 10 * lo
        ax.yaxis.set_minor_formatter(FuncFormatter(_minor(few)) if hi < 100 * lo else NullFormatter())
        ax.tick_params(axis="y", which="both", labelsize=7)
        ax.set_title(p["label"], fontsize=10)
        unit = "scale of the nominal" if p["unit"] == "x" else p["unit"]
        ax.set_xlabel(f"{p['key']} [{unit}]", fontsize=8)
        ax.set_ylabel("RMSE [deg]", fontsize=8)
        ax.grid(True, alpha=0.3, which="both")
    for ax in list(axes.flat)[len(names) :]:
        ax.axis("off")
    handles, labels = axes.flat[0].get_legend_handles_labels()
    if handles:
        where = list(axes.flat)[len(names)] if len(names) < rows * cols else axes.flat[0]
        where.legend(handles, labels, loc="center" if where is not axes.flat[0] else "best", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
