"""What margins perturbs (plant-only `--set truth.*` items on top of the nominal plant), the rule for
keeping control, and the driver's rounds on made-up rows (nothing flies)."""

import math

import pytest

from sitl_iasmc.cli import margins as cli
from sitl_iasmc.margins.perturbations import BY_NAME, PERTURBATIONS, failure, keeps_control, stats
from sitl_iasmc.margins.runner import NOMINAL, Margins
from sitl_iasmc.params import load_params


def row(rmse=(0.1, 0.1, 0.2), lost=None, diverged=False):
    r = {"flight.diverged": diverged}
    if lost is not None:
        r["flight.lost_control"] = lost
    if not diverged:
        r.update({f"angles.rmse_after_2s_deg.{a}": x for a, x in zip(("roll", "pitch", "yaw"), rmse)})
    return r


def test_each_perturbation_sets_one_truth_key_on_top_of_the_nominal_plant():
    p = load_params("paper-attitude", None, ["truth.airframe.inertia_kg_m2=[0.01, 0.01, 0.02]"])
    assert BY_NAME["delay"].nominal(p) == 0.008 and BY_NAME["delay"].item(p, 0.0135) == "truth.actuator.delay_s=0.0135"
    assert BY_NAME["inertia_rp_up"].item(p, 2.0) == "truth.airframe.inertia_kg_m2=[0.02, 0.02, 0.02]"
    assert BY_NAME["inertia_y_down"].item(p, 0.5) == "truth.airframe.inertia_kg_m2=[0.01, 0.01, 0.01]"
    assert BY_NAME["gyro_bias"].item(p, 0.003) == "truth.sensors.gyro_bias_rad_s=[0.003, 0.003, 0.003]"
    assert [q.direction for q in PERTURBATIONS] == [1, 1, 1, -1, 1, -1, 1]
    for q in PERTURBATIONS:  # every item loads, and changes the plant only
        flown = load_params("paper-attitude", None, [q.item(p, q.cap)])
        assert flown.airframe == p.airframe and flown.actuator == p.actuator and flown.sensors == p.sensors
    assert BY_NAME["delay"].shown(0.0135) == "13.5" and BY_NAME["gyro_bias"].shown(0.003) == "0.0030"


@pytest.mark.parametrize(
    ("physics_dt", "grid"), [(0.001, 0.001), (0.0025, 0.0025), (0.0005, 0.0005), (0.00025, 0.0005)]
)
def test_the_delay_grid_is_never_finer_than_the_physics_step(physics_dt, grid):
    # a command acts at the first physics substep after its delay: a finer grid flies values twice
    p = load_params("paper-attitude", None, [f"scenario.physics_dt_s={physics_dt}"])
    delay = BY_NAME["delay"].at(p)
    assert delay.resolution == grid and delay.shown(0.008) == ("8" if grid >= 0.001 else "8.0")
    assert all(q.at(p) is q for q in PERTURBATIONS if q.name != "delay")  # the rest act continuously
    m = Margins("paper-attitude", None, [f"scenario.physics_dt_s={physics_dt}"], ("iasmc",), 1, 1, 2.0)
    search = m.target("iasmc", "delay").search
    assert search.resolution == grid and m.describe()["iasmc"]["perturbations"]["delay"]["resolution"] == grid
    substeps = [math.ceil(round(v / physics_dt, 6)) for v in search.proposals()]
    assert len(set(substeps)) == len(substeps)  # no two values of the ladder fly the same delay


def test_what_makes_the_nominal_plant_is_said_and_the_uncertainty_set_is_not_drawn():
    robust = Margins("paper-attitude-robust", None, [], ("iasmc",), 1, 1, 2.0)
    assert robust.plant_notes() == ["flying the nominal plant: paper-attitude-robust's uncertainty set is switched off"]
    assert not robust.base.uncertainty.active  # the nominal flights fly the nominal plant too
    assert all(not params.uncertainty.active for _, params, *_ in robust.next_round())
    m = Margins("paper-attitude", None, ["truth.actuator.delay_s=0.011"], ("iasmc",), 1, 1, 2.0)
    assert m.plant_notes() == ["the nominal plant includes truth.actuator.delay_s=0.011 (from --set)"]
    assert m.target("iasmc", "delay").search.nominal == 0.011
    assert Margins("paper-attitude", None, ["uncertainty.enabled=false"], ("iasmc",), 1, 1, 2.0).plant_notes() == []


def test_keeping_control_needs_no_loss_and_every_axis_within_the_bound():
    nominal = stats([row(), row((0.1, 0.1, 0.4))])
    assert nominal.rmse_deg == pytest.approx((0.1, 0.1, 0.3)) and nominal.lost == 0
    assert keeps_control(stats([row((0.2, 0.2, 0.6))]), nominal, 2.0)
    assert not keeps_control(stats([row((0.2, 0.21, 0.6))]), nominal, 2.0)  # pitch beyond 2x
    assert not keeps_control(stats([row(), row(lost=True)]), nominal, 2.0)
    assert failure(stats([row(), row(lost=True)]), nominal, 2.0) == "lost_control"
    assert failure(stats([row((0.2, 0.21, 0.6))]), nominal, 2.0) == "rmse_bound"
    assert failure(stats([row((0.2, 0.2, 0.6))]), nominal, 2.0) is None
    diverged = stats([row(), row(diverged=True)])
    assert (diverged.lost, diverged.diverged) == (1, 1) and not keeps_control(diverged, nominal, 2.0)
    assert stats([row(lost=False)]).lost == 0  # a missing lost_control reads as False, as does False
    assert math.isnan(stats([row(diverged=True)]).worst_rmse_deg)


def test_the_driver_flies_the_nominal_with_the_ladders_then_only_what_is_left():
    m = Margins("paper-attitude", None, ["scenario.duration_s=4"], ("iasmc", "pid"), 3, 2, 2.0)
    first = m.next_round()
    assert sum(tag == NOMINAL for tag, *_ in first) == 2 * 2
    assert len(first) == 4 + 2 * len(PERTURBATIONS) * 6 * 2 and {s for *_, s in first} == {3, 4}
    delay = m.target("iasmc", "delay")

    tau = m.target("iasmc", "motor_tau")

    def fake(flights):  # the IASMC loses control beyond 20 ms of delay, and passes the bound on roll beyond
        out = []  # 30 ms of motor lag; the PID loses control at its nominal already
        for tag, params, c, _ in flights:
            lost = c == "pid" or (
                tag != NOMINAL and tag[0] == id(delay) and params.value("truth.actuator.delay_s") > 0.02
            )
            slow = tag != NOMINAL and tag[0] == id(tau) and params.value("truth.rotor.motor_time_constant_s") > 0.03
            out.append(row((0.25, 0.1, 0.2) if slow else (0.1, 0.1, 0.2), lost=lost))
        return out

    while not m.done:
        flights = m.next_round()
        assert all(c == "iasmc" for _, _, c, _ in flights) or m.rounds == 0
        m.record(flights, fake(flights))
    doc = m.describe()
    assert doc["iasmc"]["perturbations"]["delay"]["margin"] == 0.02
    assert doc["iasmc"]["perturbations"]["delay"]["status"] == "found"
    assert doc["iasmc"]["perturbations"]["delay"]["limited_by"] == "lost_control"
    assert doc["iasmc"]["perturbations"]["delay"]["bound_axes"] == []
    tau_doc = doc["iasmc"]["perturbations"]["motor_tau"]
    assert (tau_doc["margin"], tau_doc["limited_by"], tau_doc["bound_axes"]) == (0.03, "rmse_bound", ["roll"])
    assert {f["failure"] for f in tau_doc["flown"]} == {None, "rmse_bound"}
    assert doc["iasmc"]["perturbations"]["inertia_rp_up"]["status"] == "capped"
    assert doc["iasmc"]["perturbations"]["inertia_rp_up"]["limited_by"] == "cap"
    assert all(p["status"] == "lost at nominal" and p["margin"] is None for p in doc["pid"]["perturbations"].values())
    assert all(p["limited_by"] == "lost_control" for p in doc["pid"]["perturbations"].values())
    # the table marks what limits each margin, and shows the nominal of the delay and the motor lag
    assert cli.cell(m, delay) == "20 (L)" and cli.cell(m, tau) == "30 (B)"
    assert cli.cell(m, m.target("iasmc", "inertia_rp_up")) == "> 5.00"
    assert cli.header(m, delay.perturbation) == "delay\n[ms]\nnominal 8"
    assert cli.header(m, tau.perturbation) == "motor\ntau\n[ms]\nnominal 0"
    assert m.flights == len(first) + sum(len(t.flown) - 6 for t in m.targets if t.controller == "iasmc") * 2
