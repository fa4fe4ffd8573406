"""paper-attitude-robust: the paper's plant, disturbance and sensors as the believed vehicle, an
[uncertainty] set at least as wide as issue 16 asks, and gains tuned over it. Where paper-attitude-tuned's
gains lose control (16 ms of delay, 20 ms of motor lag), every robust controller keeps it."""

import pytest

from sitl_iasmc import truth
from sitl_iasmc.control import registry
from sitl_iasmc.fleet import Flight, fly
from sitl_iasmc.params import load_params

CONTROLLERS = registry.names()

SAME = ("reference", "airframe", "rotor", "actuator", "disturbance", "sensors", "initial")
SEEDS = tuple(range(8001, 8009))  # seeds no tuner saw (training 1-100, validation 1001-1500)


@pytest.fixture(scope="module")
def robust():
    return load_params("paper-attitude-robust")


def test_it_believes_the_papers_vehicle_and_draws_a_set_at_least_as_wide_as_asked(robust, paper):
    for section in SAME:
        assert getattr(robust, section) == getattr(paper, section), section
    assert robust.ekf.gyro_calibration_s == 1.0 and robust.ekf.gyro_calibration_residual_rad_s > 0
    ends = {(k, e): v for k, e, v in truth.extremes(robust)}
    assert ends[("actuator.delay_s", "low")] <= 0.004 and ends[("actuator.delay_s", "high")] >= 0.016
    assert ends[("rotor.motor_time_constant_s", "low")] == 0.0
    assert ends[("rotor.motor_time_constant_s", "high")] >= 0.025
    j = paper.airframe.inertia_kg_m2
    assert all(lo <= 0.7 * n + 1e-12 for lo, n in zip(ends[("airframe.inertia_kg_m2", "low")], j))
    assert all(hi >= 1.3 * n - 1e-12 for hi, n in zip(ends[("airframe.inertia_kg_m2", "high")], j))
    sigma = paper.disturbance.sigma_nm
    assert all(lo <= 0.5 * s + 1e-12 for lo, s in zip(ends[("disturbance.sigma_nm", "low")], sigma))
    assert all(hi >= 2.0 * s - 1e-12 for hi, s in zip(ends[("disturbance.sigma_nm", "high")], sigma))
    assert max(ends[("sensors.gyro_bias_rad_s", "high")]) >= 0.002
    for section in ("outer_loop", "iasmc", "smc", "pid", "esmc"):  # every controller's gains are its own
        assert getattr(robust, section) != getattr(paper, section), section


@pytest.mark.parametrize(
    "perturbation", ["truth.actuator.delay_s=0.016", "truth.rotor.motor_time_constant_s=0.02"], ids=["delay", "lag"]
)
def test_where_the_nominal_tuned_gains_lose_control_the_robust_ones_keep_it(perturbation):
    sets = ["uncertainty.enabled=false", perturbation]
    robust, tuned = (load_params(s, overrides=sets) for s in ("paper-attitude-robust", "paper-attitude-tuned"))
    flights = [Flight(p, c, s) for p in (robust, tuned) for c in CONTROLLERS for s in SEEDS]
    runs = [r.run for r in fly(flights)]
    n = len(CONTROLLERS) * len(SEEDS)
    for i, c in enumerate(CONTROLLERS):
        mine = runs[i * len(SEEDS) : (i + 1) * len(SEEDS)]
        assert not any(r["flight"]["lost_control"] for r in mine), (c, perturbation)
        rmse = [sum(r["angles"]["rmse_after_2s_deg"][a] for r in mine) / len(mine) for a in range(3)]
        assert max(rmse) < 0.35, (c, perturbation, rmse)
    tuned_lost = sum(r["flight"]["lost_control"] for r in runs[n:])
    print(f"measured: {perturbation}: robust gains lost control 0 of {n}; nominal-tuned gains {tuned_lost} of {n}")
    assert tuned_lost >= n // 2  # (PID at 16 ms oscillates without losing control by the rule)


def test_uncertainty_off_is_the_nominal_plant_and_on_draws_per_seed(robust):
    off = load_params("paper-attitude-robust", overrides=["uncertainty.enabled=false"])
    assert truth.plant_params(off, 5) is off
    a, b = truth.plant_params(robust, 5), truth.plant_params(robust, 6)
    assert a.actuator.delay_s != b.actuator.delay_s and truth.plant_params(robust, 5) == a
