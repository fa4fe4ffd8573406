"""A tuning run's figures, as PNGs: convergence (each candidate's objective by flights spent, the best
feasible so far), and the front of angle RMSE against torque total variation of every candidate, per
axis and overall, with the TV limit, the start, the scenario's own gains (the paper's, on paper-attitude)
and the best marked.

The only module that draws tuning runs (matplotlib, Agg backend).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from groundstation.figures import AXES_TITLE_IN, TITLE_IN, margins, save  # noqa: E402
from groundstation.sweep_figures import pareto  # noqa: E402
from sitl_iasmc.tune.history import FIGURES  # noqa: E402

AXES = ("roll", "pitch", "yaw")
CONVERGENCE, FRONT = FIGURES  # every figure a tuning run draws (`tune` lists them, and removes them stale)


def _save(fig, path: Path, top_in: float) -> Path:
    margins(fig, top_in)  # (fixed, as the flight figures'; tight_layout drew every tick label once more)
    return save(fig, path)  # a file it cannot write: one line naming it (figures.FigureError)


def figures(spec, result, out: Path) -> list[Path]:
    return [convergence(spec, result, out), front(spec, result, out)]


def convergence(spec, result, out: Path) -> Path:
    fig, ax = plt.subplots(figsize=(8, 4.5))
    hist = [c for c in result.history if c.role == "search"]
    per = spec.per_generation // max(1, spec.population)  # a candidate's flights, the set's extremes included
    x = np.array([(c.generation - 1) * spec.per_generation + (c.index + 1) * per for c in hist], dtype=float)
    obj = np.array([c.score.objective for c in hist], dtype=float)
    ok = np.array([c.score.feasible for c in hist], dtype=bool)
    lost = np.array([c.score.lost_control > 0 for c in hist], dtype=bool)
    ax.scatter(x[ok], obj[ok], s=8, color="tab:blue", alpha=0.5, label="feasible candidate")
    ax.scatter(x[~ok & ~lost], obj[~ok & ~lost], s=8, color="tab:gray", alpha=0.4, label="over the TV limit")
    if lost.any():
        ax.scatter(x[lost], obj[lost], s=10, marker="x", color="tab:purple", alpha=0.5, label="lost control")
    best, xs, ys = np.inf, [], []
    for xi, c in zip(x, hist):
        if c.score.feasible and c.score.objective < best:
            best = c.score.objective
        xs.append(xi)
        ys.append(best)
    if np.isfinite(ys).any():
        ax.step(xs, ys, where="post", color="tab:red", label="best feasible so far")
    start = "start" if result.defaults is not None else "start = the scenario's gains"
    for cand, label, style in ((result.start, start, "--"), (result.defaults, "scenario defaults", ":")):
        if cand is not None and np.isfinite(cand.score.objective):
            ax.axhline(cand.score.objective, color="k", ls=style, lw=1, label=f"{label} {cand.score.objective:.3f}")
    finite = obj[np.isfinite(obj)]
    if finite.size and (finite > 0).all():
        ax.set_yscale("log")
    ax.set_xlabel("training flights" + (" (the uncertainty set's extremes included)" if spec.extremes else ""))
    ax.set_ylabel("objective: mean angle RMSE after 2 s [deg]")
    ax.set_title(f"{spec.controller} tuning ({spec.optimiser}, {spec.n_seeds} seeds per candidate)")
    ax.legend(fontsize=8)
    return _save(fig, out / CONVERGENCE, AXES_TITLE_IN + 0.1)


def front(spec, result, out: Path) -> Path:
    """Four panels: the objective against the largest TV / limit, then each axis' RMSE against its TV."""
    fig, axes = plt.subplots(1, 4, figsize=(16, 4.2))
    cands = [c for c in result.history if c.score.diverged == 0]
    rmse = np.array([c.score.rmse for c in cands], dtype=float)
    tv = np.array([c.score.tv for c in cands], dtype=float)
    obj = np.array([c.score.objective for c in cands], dtype=float)
    ratio = np.max(tv / np.array(spec.max_tv), axis=1) if len(cands) else np.zeros(0)
    start = "start" if result.defaults is not None else "start = the scenario's gains"
    marks = [(result.start, start, "s", "k"), (result.best, "best", "*", "tab:red")]
    if result.defaults is not None:
        marks.insert(1, (result.defaults, "scenario defaults", "D", "tab:green"))
    panels = [(ratio, obj, "largest TV / limit", "objective [deg]", None)]
    panels += [(tv[:, i], rmse[:, i], f"{a} TV [N m/s]", f"{a} RMSE after 2 s [deg]", i) for i, a in enumerate(AXES)]
    for ax, (x, y, xl, yl, i) in zip(axes, panels):
        ax.scatter(x, y, s=6, color="tab:blue", alpha=0.35, label="candidates")
        idx = pareto(list(zip(x.tolist(), y.tolist())))
        if idx:
            ax.plot(x[idx], y[idx], color="tab:orange", lw=1.5, label="front")
        ax.axvline(1.0 if i is None else spec.max_tv[i], color="tab:gray", ls="--", lw=1, label="limit")
        for cand, label, marker, color in marks:
            s = cand.score
            if s.diverged:
                continue
            mx = max(t / m for t, m in zip(s.tv, spec.max_tv)) if i is None else s.tv[i]
            my = s.objective if i is None else s.rmse[i]
            ax.scatter([mx], [my], marker=marker, s=70, color=color, edgecolor="k", zorder=5, label=label)
        if len(x) and (x > 0).all():
            ax.set_xscale("log")
        if len(y) and (y > 0).all():
            ax.set_yscale("log")
        ax.set_xlabel(xl)
        ax.set_ylabel(yl)
    axes[0].legend(fontsize=7)
    fig.suptitle(f"{spec.controller}: angle RMSE against torque total variation, every candidate (training seeds)")
    return _save(fig, out / FRONT, TITLE_IN)
