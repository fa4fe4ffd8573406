"""What margins perturbs (plant-only `--set truth.*` items on top of the nominal plant), the rule for
keeping control, and the driver's rounds on made-up rows (nothing flies)."""

import math

import pytest

from sitl_iasmc.margins.perturbations import BY_NAME, PERTURBATIONS, keeps_control, stats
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


def test_keeping_control_needs_no_loss_and_every_axis_within_the_bound():
    nominal = stats([row(), row((0.1, 0.1, 0.4))])
    assert nominal.rmse_deg == pytest.approx((0.1, 0.1, 0.3)) and nominal.lost == 0
    assert keeps_control(stats([row((0.2, 0.2, 0.6))]), nominal, 2.0)
    assert not keeps_control(stats([row((0.2, 0.21, 0.6))]), nominal, 2.0)  # pitch beyond 2x
    assert not keeps_control(stats([row(), row(lost=True)]), nominal, 2.0)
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

    def fake(flights):  # the IASMC loses control beyond 20 ms of delay; the PID at its nominal already
        out = []
        for tag, params, c, _ in flights:
            lost = c == "pid" or (
                tag != NOMINAL and tag[0] == id(delay) and params.value("truth.actuator.delay_s") > 0.02
            )
            out.append(row(lost=lost))
        return out

    while not m.done:
        flights = m.next_round()
        assert all(c == "iasmc" for _, _, c, _ in flights) or m.rounds == 0
        m.record(flights, fake(flights))
    doc = m.describe()
    assert doc["iasmc"]["perturbations"]["delay"]["margin"] == 0.02
    assert doc["iasmc"]["perturbations"]["delay"]["status"] == "found"
    assert doc["iasmc"]["perturbations"]["motor_tau"]["status"] == "capped"
    assert all(p["status"] == "lost at nominal" and p["margin"] is None for p in doc["pid"]["perturbations"].values())
    assert m.flights == len(first) + sum(len(t.flown) - 6 for t in m.targets if t.controller == "iasmc") * 2
