"""The ESMC and the calibrated-gyro EKF option fly the same in both engines, down the code paths only they
take: adaptation, saturation (the loop's clamp and the allocator's cut), a delay beyond the predictor's
history, no delay, a 10 ms control period, and the per-axis bias prior."""

import dataclasses

import pytest

from sitl_iasmc.params import load_params
from sitl_iasmc.sim import simulate

fleet = pytest.importorskip("sitl_iasmc.fleet")
from test_fleet_equals_scalar import differences, scalar_run  # noqa: E402

SHORT = ("scenario.duration_s=4",)
VARIANTS = {
    "adaptive gain": ["esmc.gamma=6,4,8", "esmc.rho=1,0.5,2", "esmc.k_max=2,2,3", "esmc.k_init=0.2,0.1,0.3"],
    "torque limits that bind": ["actuator.torque_limit_nm=0.012,0.012,0.02", "esmc.gamma=4"],
    "the allocator cuts (started spinning)": ["actuator.torque_limit_nm=1", "initial.rates_deg_s=300,-300,200"],
    "model delay beyond the history": ["esmc.model_delay_s=0.2"],
    "no model delay, plant delayed": ["esmc.model_delay_s=0"],
    "10 ms control period": ["scenario.control_dt_s=0.01", "scenario.physics_dt_s=0.002"],
    "calibrated gyro": ["ekf.gyro_calibration_s=2"],
    "calibrated gyro, truth feedback, biased": [
        "ekf.gyro_calibration_s=0.5",
        "scenario.attitude_feedback=truth",
        "sensors.gyro_bias_rad_s=2e-4,-1e-4,3e-4",
    ],
}


@pytest.mark.parametrize("variant", list(VARIANTS))
def test_esmc_variants_stay_equal(variant):
    params = load_params("paper-attitude", overrides=[*SHORT, *VARIANTS[variant]])
    controllers = ("esmc", "iasmc") if variant.startswith("calibrated") else ("esmc",)
    flights = [fleet.Flight(params, c, s) for c in controllers for s in (2, 7)]
    for f, r in zip(flights, fleet.fly(flights)):
        expected = scalar_run(params, f.controller, f.seed)
        assert not differences(expected, r.run), (variant, f.controller, differences(expected, r.run))
        assert r.run["flight"]["diverged"] is False


def test_a_batch_of_esmc_gains_each_equal_to_its_own_flight():
    sets = [
        ["esmc.observer_bandwidth_rad_s=40,60,120"],
        ["esmc.lambda_per_s=5,30,12", "esmc.boundary_rad_s=0.01,0.1,0.05"],
        ["esmc.k_max=0,0,0", "esmc.k_init=0,0,0"],
        [],
    ]
    flights = [
        fleet.Flight(load_params("paper-attitude", overrides=[*SHORT, *s]), "esmc", 11 + n) for n, s in enumerate(sets)
    ]
    for f, r in zip(flights, fleet.fly(flights, batch_vehicles=3)):
        assert not differences(scalar_run(f.params, "esmc", f.seed), r.run), f.params.esmc


def test_a_kept_esmc_record_equals_the_scalar_record():
    params = load_params("paper-attitude", overrides=[*SHORT, "ekf.gyro_calibration_s=1"])
    (result,) = fleet.fly([fleet.Flight(params, "esmc", 4)], records=[0])
    scalar, _ = simulate(params.replace(scenario=dataclasses.replace(params.scenario, seed=4)), "esmc", 4)
    for name, column in scalar.data.items():
        assert abs(column - result.record.data[name]).max() <= 1e-9 * max(1.0, abs(column).max()), name
