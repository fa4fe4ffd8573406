"""A sweep's figures, as PNGs: distributions per controller and axis, angle RMSE against torque total
variation per flight with the grid points' Pareto front, and a heat map when the grid has two keys.

Grid points whose flights of a controller are the same (a grid over another controller's keys:
Spec.group) are one box, one cloud of dots and one mean, named by their points.

The only module that draws sweeps (matplotlib, Agg backend).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pyarrow as pa  # noqa: E402

from groundstation.figures import save  # noqa: E402
from sitl_iasmc.sweep.spec import AXES, Spec  # noqa: E402

DISTRIBUTIONS = (  # (file tag, column, label)
    ("angle_rmse", "angles.rmse_after_2s_deg", "angle RMSE after 2 s [deg]"),
    ("angle_max", "angles.max_abs_after_2s_deg", "max |angle error| after 2 s [deg]"),
    ("torque_tv", "torque.tv_nm_s", "torque total variation after 3 s [N m/s]"),
)
MAX_BOXES = 36  # beyond this a box plot is unreadable: the first groups are drawn, the title says so
RMSE, TV = "angles.rmse_after_2s_deg", "torque.tv_nm_s"
# A heat map whose cells differ by less than this share of their value, or by less than the metric's
# resolution (the digits the sweep's tables print: sweep/report.py), shows no difference: one colour,
# and the figure says so, not noise stretched over the whole colour map.
FLAT_RELATIVE = 1e-3
RESOLUTION = {RMSE: 1e-3, TV: 1e-3}  # deg, N m/s


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    return save(fig, path)  # whole or not at all; a full disk is one line naming the file


def _col(results: pa.Table, name: str) -> np.ndarray:
    return np.array(results[name].to_pylist(), dtype=float) if name in results.column_names else np.array([])


def _axis_mean(results: pa.Table, column: str) -> np.ndarray:
    """The mean over roll, pitch and yaw of a 3-axis metric, per flight (nan if diverged)."""
    return np.mean([_col(results, f"{column}.{a}") for a in AXES], axis=0)


def _nanmean(v: np.ndarray) -> float:
    return float(np.mean(v[np.isfinite(v)])) if np.isfinite(v).any() else float("nan")


def _groups(spec: Spec, rows: np.ndarray) -> dict[tuple[int, str], np.ndarray]:
    """(grid point, controller) -> the indices of its rows."""
    keys = [spec.row(int(r))[:2] for r in rows]
    out: dict[tuple[int, str], list[int]] = {}
    for i, k in enumerate(keys):
        out.setdefault(k, []).append(i)
    return {k: np.array(v) for k, v in out.items()}


def _distinct(spec: Spec, groups) -> list[tuple[list[int], str, np.ndarray]]:
    """(grid points, controller, row indices of the first of them): one per set of grid points that fly
    the controller's same flights, in the sweep's order."""
    out: dict[tuple[int, str], tuple[list[int], str, np.ndarray]] = {}
    for (p, c), idx in groups.items():
        out.setdefault((spec.group(p, c), c), ([], c, idx))[0].append(p)
    return list(out.values())


def _label(spec: Spec, points: list[int], controller: str, sep: str = "\n") -> str:
    return controller.upper() + (f"{sep}{spec.points_label(points)}" if spec.axes else "")


def figures(spec: Spec, results: pa.Table, rows: np.ndarray, summaries, out: Path) -> list[Path]:  # noqa: ARG001
    groups = _groups(spec, rows)
    paths = [distributions(spec, results, groups, tag, col, label, out) for tag, col, label in DISTRIBUTIONS]
    paths.append(rmse_vs_tv(spec, results, groups, out))
    if len(spec.axes) == 2:
        paths += [heat_map(spec, results, groups, c, out) for c in spec.controllers]
    return [p for p in paths if p is not None]


def distributions(spec, results, groups, tag: str, column: str, label: str, out: Path) -> Path | None:
    """Box plots per axis: one box per grid point and controller (per set of grid points of the same
    flights), grouped by controller, one colour each."""
    if f"{column}.roll" not in results.column_names:
        return None
    distinct = _distinct(spec, groups)
    keys = sorted(distinct, key=lambda k: (spec.controllers.index(k[1]), k[0][0]))[:MAX_BOXES]
    colors = {c: f"C{i}" for i, c in enumerate(spec.controllers)}
    fig, axes = plt.subplots(3, 1, figsize=(max(8, 0.6 * len(keys) + 3), 9 + (2 if spec.axes else 0)), sharex=True)
    more = f" (the first {len(keys)} of {len(distinct)} groups)" if len(distinct) > len(keys) else ""
    fig.suptitle(f"{spec.scenario}: {label}, per flight{more}")
    for ax, a in zip(axes, AXES):
        v = _col(results, f"{column}.{a}")
        data = [v[idx][np.isfinite(v[idx])] for _, _, idx in keys]
        boxes = ax.boxplot(data, patch_artist=True, showfliers=True, flierprops={"markersize": 2})
        for box, (_, c, _) in zip(boxes["boxes"], keys):
            box.set_facecolor(colors[c])
            box.set_alpha(0.6)
        ax.set_ylabel(a)
        ax.grid(True, alpha=0.3)
    if spec.axes:
        axes[-1].set_xticks(
            range(1, len(keys) + 1), [spec.points_label(p) for p, _, _ in keys], rotation=60, ha="right", fontsize=7
        )
    else:
        axes[-1].set_xticks(range(1, len(keys) + 1), [c.upper() for _, c, _ in keys])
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
    fig = rmse_vs_tv_figure(spec, results, groups)
    if fig is None:
        return None
    return save(fig, out / "sweep_rmse_vs_tv.png")


def rmse_vs_tv_figure(spec, results, groups):
    """One dot per flight (a flight shared by grid points once), the mean of each grid point x controller
    and their Pareto front. The front's points are numbered on the plot (moved apart where two would
    touch) and named in a list below it, the legend beside it: no text overprints another."""
    if f"{RMSE}.roll" not in results.column_names or f"{TV}.roll" not in results.column_names:
        return None
    x, y = _axis_mean(results, TV), _axis_mean(results, RMSE)
    if not np.any(np.isfinite(x) & np.isfinite(y)):
        return None  # (flights too short for either metric)
    distinct = _distinct(spec, groups)
    means = [(_nanmean(x[idx]), _nanmean(y[idx])) for _, _, idx in distinct]
    front = pareto(means)
    names = [_label(spec, pts, c, " ") for pts, c, _ in distinct]
    lines = [f"{n}. {names[i]}" for n, i in enumerate(front, 1)]
    key_h = 0.2 * (max(len(lines), len(spec.controllers) + 2) + 1.5)  # inches: the longer of the two lists
    fig = plt.figure(figsize=(10, 6.5 + key_h))
    grid = fig.add_gridspec(2, 1, height_ratios=[6.5, key_h], hspace=0.22)
    ax, key = fig.add_subplot(grid[0]), fig.add_subplot(grid[1])
    colors = {c: f"C{i}" for i, c in enumerate(spec.controllers)}
    labelled: set[str] = set()
    for _, c, idx in distinct:
        ax.scatter(x[idx], y[idx], s=6, alpha=0.35, color=colors[c], label=None if c in labelled else c.upper())
        labelled.add(c)
    mx, my = np.array(means).T
    ax.scatter(mx, my, s=40, marker="D", facecolors="none", edgecolors="k", label="mean of a grid point x controller")
    ax.plot(mx[front], my[front], "k-", lw=1.2, label="Pareto front of the means (numbered below)")
    numbers = [
        ax.annotate(str(n), (mx[i], my[i]), fontsize=8, fontweight="bold", xytext=(4, 3), textcoords="offset points")
        for n, i in enumerate(front, 1)
    ]
    if np.all(x[np.isfinite(x)] > 0):
        ax.set_xscale("log")  # the SMC's total variation is tens of times the others
    ax.set_xlabel("torque total variation after 3 s, mean of the 3 axes [N m/s]")
    ax.set_ylabel("angle RMSE after 2 s, mean of the 3 axes [deg]")
    ax.set_title(f"{spec.scenario}: tracking against chattering, one dot per flight")
    ax.grid(True, alpha=0.3, which="both")
    key.axis("off")  # below the plot: the legend on the left, the front's numbers on the right
    key.legend(*ax.get_legend_handles_labels(), fontsize=8, loc="upper left", frameon=False, borderaxespad=0)
    front_list = "\n".join(["the Pareto front, by number:", *lines] if lines else ["(no Pareto front)"])
    key.text(0.4, 1, front_list, va="top", ha="left", fontsize=8, family="monospace", transform=key.transAxes)
    fig.subplots_adjust(left=0.08, right=0.97, top=0.95, bottom=0.02)
    _apart(fig, numbers)
    return fig


def _apart(fig, texts, step_pt: float = 4.0, tries: int = 30) -> None:
    """Move each annotation up, a step at a time, off those placed before it (in the figure's pixels)."""
    renderer = fig.canvas.get_renderer()
    placed = []
    for t in texts:
        x, y = t.xyann
        for _ in range(tries):
            box = t.get_window_extent(renderer).expanded(1.1, 1.1)
            if not any(box.overlaps(b) for b in placed):
                break
            y += step_pt
            t.xyann = (x, y)
        placed.append(t.get_window_extent(renderer))


def flat(values: np.ndarray, resolution: float = 0.0) -> tuple[bool, float]:
    """Whether a heat map's cells show no difference, and their spread: max - min below FLAT_RELATIVE of
    the largest |value| or below `resolution` (or none at all)."""
    v = values[np.isfinite(values)]
    if len(v) == 0:
        return False, float("nan")
    spread = float(v.max() - v.min())
    return spread == 0 or spread < max(FLAT_RELATIVE * float(np.abs(v).max()), resolution), spread


def heat_map(spec, results, groups, controller: str, out: Path) -> Path | None:
    return _save(heat_map_figure(spec, results, groups, controller), out / f"sweep_heatmap_{controller}.png")


def heat_map_figure(spec, results, groups, controller: str):
    """The grid points' means of a controller, one panel per metric; a panel whose cells show no
    difference (flat) is one colour and says so."""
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
        same, spread = flat(grid, RESOLUTION[column])
        if same:  # no difference across the grid: one colour, not noise over the whole map
            centre = float(np.nanmean(grid))
            half = 0.05 * abs(centre) or RESOLUTION[column]
            im = ax.imshow(grid, origin="lower", aspect="auto", cmap="viridis", vmin=centre - half, vmax=centre + half)
            share = spread / abs(centre) if centre else 0.0
            if len({spec.group(p.index, controller) for p in spec.points}) == 1:
                why = f"no swept key changes the {controller.upper()}'s flights"
            elif spread < RESOLUTION[column]:
                why = f"spread {spread:.2g}: below the tables' resolution {RESOLUTION[column]:g}"
            else:
                why = f"spread {spread:.2g}: {100 * share:.2g} % of the value, below {100 * FLAT_RELATIVE:g} %"
            ax.set_title(
                f"no difference across the grid ({why});\none colour, the scale +-5 % of the value", fontsize=8
            )
        else:
            im = ax.imshow(grid, origin="lower", aspect="auto", cmap="viridis")
        fig.colorbar(im, ax=ax, label=f"{label}, mean of the 3 axes")
        ax.set_xticks(range(shape[1]), a1.texts, rotation=45, fontsize=8)
        ax.set_yticks(range(shape[0]), a0.texts, fontsize=8)
        ax.set_xlabel(a1.key)
        ax.set_ylabel(a0.key)
        for (i, j), val in np.ndenumerate(grid):
            if np.isfinite(val):
                ax.text(j, i, f"{val:.3g}", ha="center", va="center", color="w", fontsize=7)
    return fig
