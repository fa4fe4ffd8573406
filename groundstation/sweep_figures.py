"""A sweep's figures, as PNGs: distributions per controller and axis, angle RMSE against torque total
variation per flight with the grid points' Pareto front, and a heat map when the grid has two keys.

The only module that draws sweeps (matplotlib, Agg backend).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pyarrow as pa  # noqa: E402

from sitl_iasmc.sweep.spec import AXES, Spec  # noqa: E402

DISTRIBUTIONS = (  # (file tag, column, label)
    ("angle_rmse", "angles.rmse_after_2s_deg", "angle RMSE after 2 s [deg]"),
    ("angle_max", "angles.max_abs_after_2s_deg", "max |angle error| after 2 s [deg]"),
    ("torque_tv", "torque.tv_nm_s", "torque total variation after 3 s [N m/s]"),
)
MAX_BOXES = 36  # beyond this a box plot is unreadable: the first groups are drawn, the title says so
RMSE, TV = "angles.rmse_after_2s_deg", "torque.tv_nm_s"


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def _col(results: pa.Table, name: str) -> np.ndarray:
    return np.array(results[name].to_pylist(), dtype=float) if name in results.column_names else np.array([])


def _axis_mean(results: pa.Table, column: str) -> np.ndarray:
    """The mean over roll, pitch and yaw of a 3-axis metric, per flight (nan if diverged)."""
    return np.mean([_col(results, f"{column}.{a}") for a in AXES], axis=0)


def _nanmean(v: np.ndarray) -> float:
    return float(np.mean(v[np.isfinite(v)])) if np.isfinite(v).any() else float("nan")


def _groups(spec: Spec, flights: np.ndarray) -> dict[tuple[int, str], np.ndarray]:
    keys = [spec.flight(int(f))[:2] for f in flights]
    out: dict[tuple[int, str], list[int]] = {}
    for i, k in enumerate(keys):
        out.setdefault(k, []).append(i)
    return {k: np.array(v) for k, v in out.items()}


def _label(spec: Spec, point: int, controller: str) -> str:
    return controller.upper() + (f"\n{spec.points[point].label()}" if spec.axes else "")


def figures(spec: Spec, results: pa.Table, flights: np.ndarray, summaries, out: Path) -> list[Path]:  # noqa: ARG001
    groups = _groups(spec, flights)
    paths = [distributions(spec, results, groups, tag, col, label, out) for tag, col, label in DISTRIBUTIONS]
    paths.append(rmse_vs_tv(spec, results, groups, out))
    if len(spec.axes) == 2:
        paths += [heat_map(spec, results, groups, c, out) for c in spec.controllers]
    return [p for p in paths if p is not None]


def distributions(spec, results, groups, tag: str, column: str, label: str, out: Path) -> Path | None:
    """Box plots per axis: one box per grid point and controller, grouped by controller, one colour each."""
    if f"{column}.roll" not in results.column_names:
        return None
    keys = sorted(groups, key=lambda k: (spec.controllers.index(k[1]), k[0]))[:MAX_BOXES]
    colors = {c: f"C{i}" for i, c in enumerate(spec.controllers)}
    fig, axes = plt.subplots(3, 1, figsize=(max(8, 0.6 * len(keys) + 3), 9 + (2 if spec.axes else 0)), sharex=True)
    more = f" (the first {len(keys)} of {len(groups)} groups)" if len(groups) > len(keys) else ""
    fig.suptitle(f"{spec.scenario}: {label}, per flight{more}")
    for ax, a in zip(axes, AXES):
        v = _col(results, f"{column}.{a}")
        data = [v[groups[k]][np.isfinite(v[groups[k]])] for k in keys]
        boxes = ax.boxplot(data, patch_artist=True, showfliers=True, flierprops={"markersize": 2})
        for box, (_, c) in zip(boxes["boxes"], keys):
            box.set_facecolor(colors[c])
            box.set_alpha(0.6)
        ax.set_ylabel(a)
        ax.grid(True, alpha=0.3)
    if spec.axes:
        axes[-1].set_xticks(
            range(1, len(keys) + 1), [spec.points[p].label() for p, _ in keys], rotation=60, ha="right", fontsize=7
        )
    else:
        axes[-1].set_xticks(range(1, len(keys) + 1), [c.upper() for _, c in keys])
    handles = [plt.Rectangle((0, 0), 1, 1, color=colors[c], alpha=0.6) for c in spec.controllers]
    axes[0].legend(handles, [c.upper() for c in spec.controllers], fontsize=8, loc="upper right")
    return _save(fig, out / f"sweep_dist_{tag}.png")


def pareto(points: list[tuple[float, float]]) -> list[int]:
    """Indices of the points no other beats on both (lower is better on each), by the first value."""
    keep = [
        i
        for i, (x, y) in enumerate(points)
        if np.isfinite(x)
        and np.isfinite(y)
        and not any((x2 <= x and y2 <= y) and (x2 < x or y2 < y) for j, (x2, y2) in enumerate(points) if j != i)
    ]
    return sorted(keep, key=lambda i: points[i][0])


def rmse_vs_tv(spec, results, groups, out: Path) -> Path | None:
    if f"{RMSE}.roll" not in results.column_names or f"{TV}.roll" not in results.column_names:
        return None
    x, y = _axis_mean(results, TV), _axis_mean(results, RMSE)
    if not np.any(np.isfinite(x) & np.isfinite(y)):
        return None  # (flights too short for either metric)
    fig, ax = plt.subplots(figsize=(9, 6.5))
    colors = {c: f"C{i}" for i, c in enumerate(spec.controllers)}
    means, labels = [], []
    for (p, c), idx in groups.items():
        ax.scatter(x[idx], y[idx], s=6, alpha=0.35, color=colors[c], label=c.upper() if p == 0 else None)
        means.append((_nanmean(x[idx]), _nanmean(y[idx])))
        labels.append((p, c))
    mx, my = np.array(means).T
    ax.scatter(mx, my, s=40, marker="D", facecolors="none", edgecolors="k", label="grid point x controller, mean")
    front = pareto(means)
    ax.plot(mx[front], my[front], "k-", lw=1.2, label="Pareto front of the means")
    seen: set[tuple[float, float]] = set()
    for i in front:
        p, c = labels[i]
        if means[i] in seen:  # (a gain of another controller's sweeps these flights not at all)
            continue
        seen.add(means[i])
        ax.annotate(
            _label(spec, p, c).replace("\n", " "), (mx[i], my[i]), fontsize=7, xytext=(4, 4), textcoords="offset points"
        )
    if np.all(x[np.isfinite(x)] > 0):
        ax.set_xscale("log")  # the SMC's total variation is tens of times the others
    ax.set_xlabel("torque total variation after 3 s, mean of the 3 axes [N m/s]")
    ax.set_ylabel("angle RMSE after 2 s, mean of the 3 axes [deg]")
    ax.set_title(f"{spec.scenario}: tracking against chattering, one dot per flight")
    ax.grid(True, alpha=0.3, which="both")
    ax.legend(fontsize=8)
    return _save(fig, out / "sweep_rmse_vs_tv.png")


def heat_map(spec, results, groups, controller: str, out: Path) -> Path | None:
    a0, a1 = spec.axes
    shape = (len(a0.values), len(a1.values))
    fig, axes = plt.subplots(1, 2, figsize=(12, 5))
    fig.suptitle(f"{spec.scenario}, {controller.upper()}: mean over seeds")
    for ax, (column, label) in zip(axes, ((RMSE, "angle RMSE after 2 s [deg]"), (TV, "torque TV after 3 s [N m/s]"))):
        if f"{column}.roll" not in results.column_names:
            continue
        v = _axis_mean(results, column)
        grid = np.full(shape, np.nan)
        for p in spec.points:
            idx = groups.get((p.index, controller))
            if idx is not None:
                grid[np.unravel_index(p.index, shape)] = _nanmean(v[idx])
        im = ax.imshow(grid, origin="lower", aspect="auto", cmap="viridis")
        fig.colorbar(im, ax=ax, label=f"{label}, mean of the 3 axes")
        ax.set_xticks(range(shape[1]), a1.texts, rotation=45, fontsize=8)
        ax.set_yticks(range(shape[0]), a0.texts, fontsize=8)
        ax.set_xlabel(a1.key)
        ax.set_ylabel(a0.key)
        for (i, j), val in np.ndenumerate(grid):
            if np.isfinite(val):
                ax.text(j, i, f"{val:.3g}", ha="center", va="center", color="w", fontsize=7)
    return _save(fig, out / f"sweep_heatmap_{controller}.png")
