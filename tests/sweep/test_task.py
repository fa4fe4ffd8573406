"""A task's rows: each equal to its own `sim --seed S --set K=V` flight, and the same whatever the tasks."""

import csv
import math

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
    assert [r[FLIGHT] for r in rows] == list(range(spec.n_flights))
    for f in (0, 23, 36, 59):  # grid points 0, 1, 2, 3; iasmc, smc, pid
        p, controller, seed = spec.flight(f)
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
        assert not bad, (f, bad)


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
    assert table.equals(results) and len(table) == spec.n_flights
    names = table.column_names
    assert names[:7] == [
        "controller",
        "seed",
        "iasmc.gamma",
        "iasmc.k_max.roll",
        "iasmc.k_max.pitch",
        "iasmc.k_max.yaw",
        "angles.rmse_deg.roll",
    ]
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
