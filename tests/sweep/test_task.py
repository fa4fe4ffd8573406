"""A task's rows: each equal to its own `sim --seed S --set K=V` flight, and the same whatever the tasks."""

import csv
import math
import re

import numpy as np
import pyarrow.parquet as pq
import pytest

from sitl_iasmc import metrics
from sitl_iasmc.params import load_params
from sitl_iasmc.sim import flight_group, simulate
from sitl_iasmc.sweep import spec as S
from sitl_iasmc.sweep.runner import Sweep
from sitl_iasmc.sweep.task import FLIGHT, flatten, fly_chunk

SHORT = ["scenario.duration_s=3.5"]
GRID = ["iasmc.gamma=2,8", "iasmc.k_max=[1,1,2];[2.5,2.5,3.5]"]


@pytest.fixture(scope="module")
def spec():
    axes = [S.cli_axis(g) for g in GRID]
    return S.resolve("paper-attitude", None, SHORT, axes, ("iasmc", "smc", "pid"), 7, 5)  # 4 x 3 x 5 = 60 flights


def fly_all(sweep, chunk):
    rows = []
    for ch in sweep.chunks(sweep.todo(), chunk):
        rows += fly_chunk(ch)
    return sorted(rows, key=lambda r: r[FLIGHT])


def close(a, b):
    if a is None or b is None:
        return a is b
    if isinstance(a, bool) or isinstance(b, bool):
        return a == b
    return math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-12)


def test_each_row_equals_sim_with_its_seed_and_set(spec, tmp_path):
    rows = fly_all(Sweep(spec, tmp_path), 1000)
    # 4 points x 3 controllers x 5 seeds: the IASMC's 4 x 5 flights, the SMC's 2 x 5 (iasmc.k_max sets
    # smc.k; gamma is not the SMC's), the PID's 5 (no key of its own swept)
    assert spec.n_rows == 60 and spec.n_flights == 35
    assert [r[FLIGHT] for r in rows] == list(range(spec.n_flights))
    # rows of grid points 0, 1, 2, 3; iasmc, smc, smc, pid; the last two share the flights of point 0
    for r in (0, 23, 36, 59):
        p, controller, seed = spec.row(r)
        f = spec.flight_of_row(r)
        if r in (36, 59):
            assert spec.flight(f)[0] == 0 and p != 0  # flown once, at point 0; this row is that flight
        params = load_params("paper-attitude", None, [*SHORT, *spec.points[p].sets])
        record, _ = simulate(params, controller, seed)
        want = flatten(metrics.run_metrics(record))
        got = {k: v for k, v in rows[f].items() if k != FLIGHT}
        # run_metrics has no flight group (sim adds it from its own loop): the rest, every column
        flight = {f"flight.{k}": v for k, v in flight_group(record, len(record.t_s), params.lost_control).items()}
        assert set(got) - set(want) == set(flight)
        assert not set(want) - set(got) and len(want) > 50
        assert {k: got[k] for k in flight} == flight and got["flight.steps"] == len(record.t_s)
        assert got["flight.diverged"] is False and got["flight.lost_control"] is False
        bad = {k: (got[k], want[k]) for k in want if not close(got[k], want[k])}
        assert not bad, (r, bad)


def test_rows_are_bit_identical_whatever_the_task_size(spec, tmp_path):
    reference = fly_all(Sweep(spec, tmp_path), 1000)
    for chunk in (1, 33):
        assert fly_all(Sweep(spec, tmp_path), chunk) == reference


def test_a_sweep_on_disk_results_and_summary(spec, tmp_path):
    sweep = Sweep(spec, tmp_path)
    todo = sweep.todo()
    tasks = sweep.chunks(todo, 16)
    for ch in reversed(tasks):  # finishing in any order
        sweep.save(fly_chunk(ch))
    assert sweep.todo() == []
    results, flights, summaries = sweep.finish()
    table = pq.read_table(tmp_path / "results.parquet")
    assert table.equals(results) and len(table) == spec.n_rows == 60
    assert sum(pq.read_metadata(p).num_rows for p in (tmp_path / "parts").glob("*.parquet")) == spec.n_flights == 35
    names = table.column_names
    assert names[:8] == [
        "controller",
        "seed",
        "iasmc.gamma",
        "iasmc.k_max.roll",
        "iasmc.k_max.pitch",
        "iasmc.k_max.yaw",
        "flight_id",
        "angles.rmse_deg.roll",
    ]
    # every grid point has its rows for every controller; a shared flight is the same row at each
    ids = table["flight_id"].to_pylist()
    assert sorted(set(ids)) == list(range(35)) and ids[:15] == list(range(15))
    assert ids[45:60] == [*range(30, 35), *range(20, 25), *range(10, 15)]  # point 3: its own IASMC; SMC of 1; PID of 0
    metrics_only = [n for n in names if "." in n and not n.startswith("iasmc.")]
    pid = [table.slice(15 * p + 10, 5).select(metrics_only) for p in range(4)]
    assert all(t.equals(pid[0]) for t in pid)
    assert not table.slice(5, 5).select(metrics_only).equals(table.slice(20, 5).select(metrics_only))  # SMC moves
    for col in ("angles.rmse_after_2s_deg.roll", "rates.rmse_deg_s.yaw", "torque.tv_nm_s.yaw", "flight.diverged"):
        assert col in names
    assert table["controller"].to_pylist()[:15] == ["iasmc"] * 5 + ["smc"] * 5 + ["pid"] * 5
    assert table["seed"].to_pylist()[:6] == [7, 8, 9, 10, 11, 7]
    assert table["iasmc.gamma"].to_pylist()[::15] == [2.0, 2.0, 8.0, 8.0]
    assert table["iasmc.k_max.yaw"].to_pylist()[::15] == [2.0, 3.5, 2.0, 3.5]

    with open(tmp_path / "summary.csv") as fh:
        csv_rows = list(csv.DictReader(fh))
    x = np.array(table["torque.tv_nm_s.roll"].to_pylist()[20:25])  # point 1, SMC
    row = next(
        r for r in csv_rows if r["point"] == "1" and r["controller"] == "smc" and r["quantity"] == "torque.tv_nm_s.roll"
    )
    assert float(row["mean"]) == pytest.approx(x.mean()) and float(row["std"]) == pytest.approx(x.std(ddof=1))
    assert float(row["worst"]) == pytest.approx(x.max()) and int(row["worst_seed"]) == 7 + int(np.argmax(x))
    assert row["iasmc.k_max.yaw"] == "3.5"
    claims = {r["quantity"] for r in csv_rows if r["controller"] == "iasmc" and r["point"] == "0"}
    assert {"claim:settle", "claim:angle_rms", "claim:gains", "claim:chatter"} <= claims
    assert not any(r["quantity"] == "claim:gains" for r in csv_rows if r["controller"] == "pid")


def test_figures_of_a_two_key_grid_and_of_flights_too_short_for_some_metrics(spec, tmp_path):
    from groundstation import sweep_figures

    sweep = Sweep(spec, tmp_path)
    for ch in sweep.chunks(sweep.todo(), 1000):
        sweep.save(fly_chunk(ch))
    results, flights, summaries = sweep.finish()
    paths = sweep_figures.figures(spec, results, flights, summaries, tmp_path)
    assert sorted(p.name for p in paths) == [
        "sweep_dist_angle_max.png",
        "sweep_dist_angle_rmse.png",
        "sweep_dist_torque_tv.png",
        "sweep_heatmap_iasmc.png",
        "sweep_heatmap_pid.png",
        "sweep_heatmap_smc.png",
        "sweep_rmse_vs_tv.png",
    ]
    assert all(p.stat().st_size > 10_000 for p in paths)

    short = S.resolve(
        "paper-attitude", None, ["scenario.duration_s=2.5"], [], ("iasmc",), None, 3
    )  # no torque after 3 s
    out = tmp_path / "short"
    out.mkdir()
    sweep = Sweep(short, out)
    for ch in sweep.chunks(sweep.todo(), 1000):
        sweep.save(fly_chunk(ch))
    results, flights, summaries = sweep.finish()
    assert results["torque.tv_nm_s.roll"].null_count == 3
    names = [p.name for p in sweep_figures.figures(short, results, flights, summaries, out)]
    assert "sweep_rmse_vs_tv.png" not in names and "sweep_dist_angle_rmse.png" in names


def test_pareto_front_keeps_the_points_nothing_beats_on_both():
    from groundstation.sweep_figures import pareto

    pts = [(1.0, 5.0), (2.0, 3.0), (2.5, 3.5), (4.0, 1.0), (4.0, 2.0), (float("nan"), 0.0)]
    assert pareto(pts) == [0, 1, 3]


@pytest.fixture(scope="module")
def finished(spec, tmp_path_factory):
    out = tmp_path_factory.mktemp("finished")
    sweep = Sweep(spec, out)
    for ch in sweep.chunks(sweep.todo(), 1000):
        sweep.save(fly_chunk(ch))
    return sweep.finish()


def test_grid_points_of_the_same_flights_have_one_table_and_one_claims_row_and_the_tables_are_right(spec, finished):
    """#19: 4 grid points x IASMC, SMC, PID: 4 + 2 + 1 tables, not 12; units on every row; the claims'
    shares and intervals in their own columns, none of the paper's text in "worst"; headers whole."""
    from rich.console import Console

    from sitl_iasmc.sweep import report

    _, _, summaries = finished
    by = {(s.point, s.controller, s.quantity): s for s in summaries}
    assert all(len({by[(p, "pid", q)].mean for p in range(4)}) == 1 for q in ("torque.tv_nm_s.roll", "claim:effort"))
    assert {(p, c) for p, c, _ in by} == {(p, c) for p in range(4) for c in spec.controllers}  # summary.csv: all
    tables = report.group_tables(spec, summaries)
    titles = [str(t.title) for t in tables]
    assert len(tables) == 7 and sum("PID" in t for t in titles) == 1
    assert "every grid point: PID, 5 flights (0 lost control, 0 diverged; the same flights at 4 grid points)" in titles
    assert sum(t.startswith("iasmc.k_max=[1,1,2] (any iasmc.gamma): SMC") for t in titles) == 1
    for t in tables:
        worst, seed = list(t.columns[5].cells), list(t.columns[6].cells)
        assert all(re.fullmatch(r"-?\d+\.\d+|-|", c) for c in worst), worst
        assert all(re.fullmatch(r"\d+|", c) for c in seed), seed
    wide = Console(width=250, record=True)
    wide.print(tables[0])
    text = wide.export_text()
    for label, _, _ in report.HEADLINE:  # with its unit: a label's [deg] is not taken for markup
        assert label in text and "[" in label, label
    assert "holds: angle RMS error (paper: below 1 deg)" in text
    claims = report.claims_table(spec, summaries)
    assert len(claims.rows) == 7
    narrow = Console(width=120, soft_wrap=True, record=True)  # as the command prints when not on a terminal
    narrow.print(claims)
    text = narrow.export_text()
    assert "controller" in text and "…" not in text
    intervals = sum(c.count("[") for col in claims.columns[2:] for c in col.cells)
    assert len(re.findall(r"\[\d+(\.\d)?, \d+(\.\d)?\]", text)) == intervals  # never broken across lines


def test_the_heat_map_says_when_its_cells_do_not_differ_and_the_front_labels_do_not_overprint(spec, finished):
    from groundstation import sweep_figures as F

    results, rows, _ = finished
    groups = F._groups(spec, rows)
    flat = F.heat_map_figure(spec, results, groups, "pid")  # no swept key is the PID's
    assert "no swept key changes the PID's flights" in flat.axes[0].get_title()
    lo, hi = flat.axes[0].images[0].get_clim()
    assert hi - lo > 0.09 * abs(hi + lo) / 2  # +-5 %: one colour, not noise stretched over the map
    moving = F.heat_map_figure(spec, results, groups, "iasmc")
    assert moving.axes[0].get_title() == "" and moving.axes[0].images[0].get_clim() == (
        float(np.nanmin(moving.axes[0].images[0].get_array())),
        float(np.nanmax(moving.axes[0].images[0].get_array())),
    )
    assert F.flat(np.array([0.18701, 0.18702]))[0] and F.flat(np.array([0.5, 0.5004]), 1e-3)[0]
    assert not F.flat(np.array([0.18, 0.19]))[0] and not F.flat(np.array([0.5, 0.502]), 1e-3)[0]

    fig = F.rmse_vs_tv_figure(spec, results, groups)
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    texts = [t for ax in fig.axes for t in ax.texts if t.get_text()]
    texts += [t for ax in fig.axes if ax.get_legend() for t in ax.get_legend().get_texts()]
    boxes = [t.get_window_extent(renderer) for t in texts]
    assert len(texts) >= 3
    n = len(texts)
    clash = [
        (texts[i].get_text(), texts[j].get_text())
        for i in range(n)
        for j in range(i + 1, n)
        if boxes[i].overlaps(boxes[j])
    ]
    assert not clash
    size = fig.get_size_inches() * fig.dpi
    assert all(b.x0 >= 0 and b.y0 >= 0 and b.x1 <= size[0] and b.y1 <= size[1] for b in boxes)  # none cut off
