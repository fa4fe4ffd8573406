"""Every fleet vehicle flies exactly its scalar flight: each number of the groups angles, rates, torque,
sliding, gains, ekf and gyro_only equals `sim --engine scalar`'s within 1e-9 relative (1e-12 absolute
near zero), for seeds, controllers, parameter sets and the code paths each option takes."""

import dataclasses
import math

import pytest

from sitl_iasmc.control import registry
from sitl_iasmc.metrics import run_metrics
from sitl_iasmc.params import load_params
from sitl_iasmc.sim import flight_group, simulate

CONTROLLERS = registry.names()

fleet = pytest.importorskip("sitl_iasmc.fleet")

GROUPS = ("angles", "rates", "torque", "sliding", "gains", "ekf", "gyro_only")


def scalar_run(params, controller, seed):
    params = params.replace(scenario=dataclasses.replace(params.scenario, seed=seed))
    record, _ = simulate(params, controller, seed)
    return run_metrics(record)


def differences(expected: dict, got: dict) -> list[str]:
    """Every number of GROUPS that differs by more than 1e-9 relative (1e-12 absolute near zero)."""
    bad = []
    for group in GROUPS:
        for key, want in expected[group].items():
            have = got[group][key]
            for a, b in zip(want if isinstance(want, list) else [want], have if isinstance(have, list) else [have]):
                if a is None or b is None:
                    if a is not b:
                        bad.append(f"{group}.{key}: {a} vs {b}")
                elif not math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-12):
                    bad.append(f"{group}.{key}: {a!r} vs {b!r} ({abs(a - b) / max(abs(a), 1e-300):.1e})")
    return bad


def test_seeds_1_to_12_for_every_controller():
    params = load_params("paper-attitude")
    flights = [fleet.Flight(params, c, s) for c in CONTROLLERS for s in range(1, 13)]
    results = fleet.fly(flights)
    worst = 0.0
    for f, r in zip(flights, results):
        expected = scalar_run(params, f.controller, f.seed)
        assert not differences(expected, r.run), (f.controller, f.seed, differences(expected, r.run))
        assert r.run["flight"] == {
            "completed": True,
            "steps": 2400,
            "failsafe_steps": 0,
            "diverged": False,
            "lost_control": False,
            "lost_control_at_s": None,
            "lost_control_by": None,
        }
        assert r.run["controller"] == f.controller and r.run["seed"] == f.seed
        worst = max(worst, _worst(expected, r.run))
    print(f"measured: {len(flights)} paper-attitude flights, worst relative difference fleet vs scalar {worst:.1e}")


def _worst(expected, got) -> float:
    w = 0.0
    for group in GROUPS:
        for key, want in expected[group].items():
            have = got[group][key]
            for a, b in zip(want if isinstance(want, list) else [want], have if isinstance(have, list) else [have]):
                if a is not None and abs(a) > 1e-12:
                    w = max(w, abs(a - b) / abs(a))
    return w


SHORT = ("scenario.duration_s=4",)
VARIANTS = {
    "delay shorter than the control period": ["actuator.delay_s=0.002"],
    "no delay": ["actuator.delay_s=0"],
    "rotor lag": ["rotor.motor_time_constant_s=0.02"],
    "white disturbance": ["disturbance.model=white"],
    "no disturbance": ["disturbance.model=none"],
    "truth feedback": ["scenario.attitude_feedback=truth"],
    "x frame": ["airframe.frame=x"],
    "biased drifting gyro": ["sensors.gyro_bias_rad_s=0.02,-0.015,0.01", "sensors.gyro_bias_walk_rad_s_sqrt_s=2e-4"],
    "multi-harmonic reference": [
        "reference.kind=multi-harmonic",
        "reference.amplitude2_deg=5,4,10",
        "reference.freq2_rad_s=1.7,1.3,0.9",
        "reference.amplitude3_deg=2,2,4",
        "reference.freq3_rad_s=3.1,2.7,2.2",
    ],
    "proportional surface": ["iasmc.surface=proportional", "smc.surface=proportional"],
    "numeric w_dot_d": ["outer_loop.rate_sp_dot=numeric"],
    "k in N m (saturating)": ["iasmc.k_unit=nm", "smc.k_unit=nm"],
    "no feed-forward": ["outer_loop.feedforward=false"],
    "SMC boundary layer, fast attitude sensor, 2 ms physics": [
        "smc.boundary_rad_s=0.05",
        "sensors.attitude_rate_hz=333",
        "scenario.physics_dt_s=0.0025",
    ],
    "heavier, with drag, started tilted and spinning": [
        "airframe.mass_kg=1.4",
        "airframe.inertia_kg_m2=0.01,0.011,0.02",
        "airframe.linear_drag_n_s_m=0.3",
        "initial.attitude_deg=8,-5,20",
        "initial.rates_deg_s=20,-10,5",
    ],
    "plant-only mismatch (the vehicle differs from what the controller believes)": [
        "truth.airframe.inertia_kg_m2=0.0104,0.0056,0.0182",
        "truth.airframe.mass_kg=1.2",
        "truth.actuator.delay_s=0.013",
        "truth.rotor.motor_time_constant_s=0.015",
        "truth.rotor.speed_max_rad_s=850",
        "truth.airframe.thrust_coeff_n_s2=1.1e-5",
        "truth.sensors.gyro_bias_rad_s=0.002,-0.001,0.0015",
        "truth.disturbance.sigma_nm=0.02",
    ],
    "uncertainty drawn per flight": [
        "uncertainty.actuator.delay_s=uniform(0.004, 0.016)",
        "uncertainty.rotor.motor_time_constant_s=uniform(0, 0.025)",
        "uncertainty.airframe.inertia_kg_m2=uniform(0.7, 1.3) * nominal",
        "uncertainty.disturbance.sigma_nm=loguniform(0.5, 2) * nominal",
        "uncertainty.sensors.gyro_bias_rad_s=normal(0, 0.001)",
    ],
}


@pytest.mark.parametrize("variant", list(VARIANTS))
def test_variants_take_their_own_code_paths_and_stay_equal(variant):
    params = load_params("paper-attitude", overrides=[*SHORT, *VARIANTS[variant]])
    seeds = (3, 4) if "uncertainty" in variant else (3,)  # (two draws of the vehicle in one fleet)
    flights = [fleet.Flight(params, c, s) for c in CONTROLLERS for s in seeds]
    for f, r in zip(flights, fleet.fly(flights)):
        expected = scalar_run(params, f.controller, f.seed)
        assert not differences(expected, r.run), (variant, f.controller, differences(expected, r.run))


def test_paper_ekf_scenario():
    params = load_params("paper-ekf", overrides=["scenario.duration_s=15"])
    flights = [fleet.Flight(params, c, 2) for c in CONTROLLERS]
    for f, r in zip(flights, fleet.fly(flights)):
        expected = scalar_run(params, f.controller, f.seed)
        assert not differences(expected, r.run), (f.controller, differences(expected, r.run))


def test_one_fleet_mixing_gains_seeds_controllers_and_time_grids():
    """Each vehicle of a mixed batch equals its own `sim --set ... --seed ...`; the engine groups the
    flights whose time grid differs (here a 10 ms control period) into a fleet of their own."""
    sets = [
        ["iasmc.gamma=7,3,5", "outer_loop.kp=5,6,7"],
        ["iasmc.k_max=1,1.5,2", "iasmc.rho=0.5"],
        ["smc.k=1,1.5,2.5", "disturbance.sigma_nm=0.02,0.02,0.03"],
        ["pid.kp_per_s=20,25,15", "actuator.delay_s=0.012"],
        ["scenario.control_dt_s=0.01", "scenario.physics_dt_s=0.002"],
        [],
    ]
    flights = []
    for n, overrides in enumerate(sets):
        params = load_params("paper-attitude", overrides=[*SHORT, *overrides])
        controller = "pid" if "pid" in str(overrides) else "smc" if "smc" in str(overrides) else "iasmc"
        for seed in (5 + n, 40 + n):
            flights.append(fleet.Flight(params, controller, seed))
    results = fleet.fly(flights, batch_vehicles=4)  # several batches as well
    for f, r in zip(flights, results):
        expected = scalar_run(f.params, f.controller, f.seed)
        assert not differences(expected, r.run), (f.controller, f.seed, differences(expected, r.run))


def test_a_kept_record_equals_the_scalar_record():
    params = load_params("paper-attitude", overrides=list(SHORT))
    (result,) = fleet.fly([fleet.Flight(params, "iasmc", 4)], records=[0])
    scalar, _ = simulate(params.replace(scenario=dataclasses.replace(params.scenario, seed=4)), "iasmc", 4)
    assert set(result.record.data) == set(scalar.data)
    for name, column in scalar.data.items():
        assert column.shape == result.record.data[name].shape, name
        assert abs(column - result.record.data[name]).max() <= 1e-9 * max(1.0, abs(column).max()), name


def test_an_unstable_vehicle_is_marked_diverged_and_the_others_fly_on():
    """A 200 ms actuator delay against the PD's gains tumbles the vehicle past the gyro's 2000 deg/s: it
    is lost (flight.diverged, every metric group null) and the vehicles beside it fly on unchanged."""
    params = load_params("paper-attitude", overrides=list(SHORT))
    wild = load_params(
        "paper-attitude",
        overrides=["scenario.duration_s=6", "actuator.delay_s=0.2", "outer_loop.kp=20", "actuator.torque_limit_nm=2"],
    )
    flights = [fleet.Flight(params, "pid", 1), fleet.Flight(wild, "pid", 1), fleet.Flight(params, "pid", 2)]
    good, bad, other = fleet.fly(flights, records=[1])
    assert bad.run["flight"]["diverged"] is True and bad.run["flight"]["completed"] is False
    assert 0 < bad.run["flight"]["steps"] < 1200
    assert all(bad.run[g] is None for g in GROUPS)
    assert abs(bad.record.rate_true[-1]).max() > 34.9  # it was lost at the gyro's range
    for f, r in ((flights[0], good), (flights[2], other)):
        assert r.run["flight"]["diverged"] is False
        assert not differences(scalar_run(params, "pid", f.seed), r.run)


def test_both_engines_lose_a_flight_at_the_same_step():
    """Started spinning at 1985 deg/s with the rotors' answer 200 ms away, the disturbance pushes the roll
    rate past 2000 deg/s at the same step in both engines; spinning the other way, it is saved."""
    common = [*SHORT, "actuator.delay_s=0.2", "disturbance.sigma_nm=0.05"]
    for rate, lost in (("1985", True), ("-1985", False)):
        params = load_params("paper-attitude", overrides=[*common, f"initial.rates_deg_s={rate},0,0"])
        scalar, _ = simulate(params, "iasmc", 1)
        (result,) = fleet.fly([fleet.Flight(params, "iasmc", 1)])
        assert scalar.diverged is lost and result.run["flight"]["diverged"] is lost
        assert result.run["flight"]["steps"] == len(scalar.t_s) == (37 if lost else 800)
        assert result.run["flight"] == flight_group(scalar, 800, params.lost_control)  # lost control there too


def test_both_engines_find_the_same_loss_of_control():
    """paper-attitude-tuned's IASMC at 20 ms motor lag loses control (tests/sitl_iasmc/test_sim.py); beside
    it the nominal flight, and a rule of its own (a fleet of its own: one rule a batch). The flight group
    and the torque's oscillation and late saturation are the scalar engine's in every one."""
    lag = load_params("paper-attitude-tuned", overrides=["rotor.motor_time_constant_s=0.02", "scenario.duration_s=4"])
    nominal = load_params("paper-attitude-tuned", overrides=["scenario.duration_s=4"])
    rule = ["lost_control.start_s=2", "lost_control.angle_bound_deg=0.2", "lost_control.angle_window_s=0.02"]
    strict = load_params("paper-attitude-tuned", overrides=["scenario.duration_s=4", *rule])  # lost at 2.275 s
    flights = [fleet.Flight(p, "iasmc", 7001) for p in (lag, nominal, strict)]
    results = fleet.fly(flights)
    got = [r.run["flight"]["lost_control"] for r in results]
    assert got == [True, False, True], got
    for f, r in zip(flights, results):
        record, _ = simulate(f.params, "iasmc", 7001)
        assert r.run["flight"] == flight_group(record, 800, f.params.lost_control)
        assert not differences(run_metrics(record), r.run), differences(run_metrics(record), r.run)


@pytest.mark.parametrize("scenario", ["paper-attitude", "paper-ekf"])
def test_60_s_flights_of_every_controller_stay_within_1e9(scenario):
    """Long flights do not drift apart: the fleet's EKF is filterpy's arithmetic through the same BLAS and
    LAPACK routines (before, hand-written loops drifted to 2e-5 after 60 s: the ESMC on paper-ekf)."""
    params = load_params(scenario, overrides=["scenario.duration_s=60"])
    flights = [fleet.Flight(params, c, 7) for c in CONTROLLERS]
    for f, r in zip(flights, fleet.fly(flights)):
        expected = scalar_run(params, f.controller, 7)
        assert not differences(expected, r.run), (scenario, f.controller, differences(expected, r.run))
