"""The many-seed summary (sitl_iasmc/summary.py) and its figures, on hand-made metrics runs."""

import math

from rich.console import Console

from groundstation.figures import distribution_figures
from sitl_iasmc.summary import summarise, summary_table


def run(controller: str, seed: int, rmse: float | None, lost: bool = False) -> dict:
    """A metrics.json run: flown with the given angle RMSE on every axis, or diverged (rmse None)."""
    if rmse is None:
        return {"controller": controller, "seed": seed, "flight": {"diverged": True, "lost_control": True}}
    return {
        "controller": controller,
        "seed": seed,
        "flight": {"diverged": False, "lost_control": lost, "lost_control_at_s": 1.5 if lost else None},
        "angles": {"rmse_after_2s_deg": [rmse] * 3, "max_abs_after_2s_deg": [2 * rmse] * 3},
        "torque": {"tv_nm_s": [0.5, 0.5, 1.0]},
    }


def test_a_controller_whose_every_flight_diverged_has_a_row_saying_so_and_is_never_averaged():
    runs = [run("iasmc", 1, 0.3), run("iasmc", 2, 0.5), run("iasmc", 3, None), run("pid", 1, None), run("pid", 2, None)]
    rows = summarise(runs)
    iasmc = [r for r in rows if r["controller"] == "iasmc" and r["metric"] == "angles.rmse_after_2s_deg.roll"]
    assert iasmc[0]["n"] == 2 and iasmc[0]["diverged"] == 1 and math.isclose(iasmc[0]["mean"], 0.4)
    assert iasmc[0]["worst"] == 0.5 and iasmc[0]["worst_seed"] == 2
    pid = [r for r in rows if r["controller"] == "pid"]
    assert len(pid) == 1 and pid[0]["n"] == 0 and pid[0]["diverged"] == pid[0]["flights"] == 2
    console = Console(width=200, record=True)
    console.print(summary_table(rows, "t"))
    text = console.export_text()
    assert "IASMC (1 of 3 lost control, 1 diverged)" in text and "PID (2 of 2 lost control, 2 diverged)" in text
    assert "every flight diverged" in text


def test_flights_that_lost_control_are_counted_beside_the_diverged_and_still_averaged():
    runs = [run("iasmc", 1, 0.3), run("iasmc", 2, 9.0, lost=True), run("iasmc", 3, None), run("smc", 1, 0.2)]
    rows = summarise(runs)
    roll = next(r for r in rows if r["controller"] == "iasmc" and r["metric"] == "angles.rmse_after_2s_deg.roll")
    assert roll["lost_control"] == 2 and roll["diverged"] == 1 and roll["n"] == 2 and roll["worst"] == 9.0
    assert all(r["lost_control"] == 0 for r in rows if r["controller"] == "smc")
    console = Console(width=200, record=True)
    console.print(summary_table(rows, "t"))
    text = console.export_text()
    assert "IASMC (2 of 3 lost control, 1 diverged)" in text and "SMC (" not in text.replace("IASMC (", "")
    # an old metrics.json (no flight.lost_control): its diverged flights are the ones that lost control
    old = [{**r, "flight": {"diverged": r["flight"]["diverged"]}} for r in runs]
    assert next(r for r in summarise(old) if r["controller"] == "iasmc")["lost_control"] == 1
    # and `sim` / `run` say so under their tables
    from sitl_iasmc.cli.flights import lost_control_line

    line = lost_control_line("iasmc", runs[:3])
    assert line.startswith("IASMC: lost control in 2 of 3 flights (1 diverged), first at ") and "seed" in line
    assert lost_control_line("smc", [run("smc", 1, 0.2)]) == ""


def test_distribution_figures_skip_what_diverged_and_draw_nothing_when_everything_did(tmp_path):
    assert distribution_figures([run("pid", 1, None), run("pid", 2, None)], tmp_path) == []
    paths = distribution_figures([run("pid", 1, None), run("smc", 1, 0.2), run("smc", 2, 0.3)], tmp_path)
    assert [p.name for p in paths] == ["dist_angle_rmse.png", "dist_angle_max.png", "dist_torque_tv.png"]
    assert all(p.stat().st_size > 5_000 for p in paths)
