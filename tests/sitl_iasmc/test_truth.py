"""[truth] and [uncertainty]: the vehicle that flies may differ from what the controller believes."""

import json
import math

import numpy as np
import pytest

from sitl_iasmc import truth
from sitl_iasmc.control.pipeline import FlightController
from sitl_iasmc.params import ParamError, load_params
from vehicle.model import VehicleModel

SET = [
    "uncertainty.actuator.delay_s=uniform(0.004, 0.016)",
    "uncertainty.rotor.motor_time_constant_s=uniform(0, 0.025)",
    "uncertainty.airframe.inertia_kg_m2=uniform(0.7, 1.3) * nominal",
    "uncertainty.disturbance.sigma_nm=loguniform(0.5, 2) * nominal",
    "uncertainty.sensors.gyro_bias_rad_s=normal(0, 0.001)",
]


def test_unset_the_vehicle_is_the_believed_one_object_for_object():
    p = load_params("paper-attitude")
    assert truth.plant_params(p, 7) is p and truth.group(p, 7) is None
    v = VehicleModel(p, 7)
    assert v.plant_params is p and v.autopilot_mixer is v.mixer


def test_truth_reaches_the_plant_rotors_and_sensors_only():
    p = load_params(
        "paper-attitude",
        overrides=[
            "truth.airframe.inertia_kg_m2=0.0104",
            "truth.airframe.mass_kg=1.3",
            "truth.actuator.delay_s=0.016",
            "truth.rotor.motor_time_constant_s=0.02",
            "truth.sensors.gyro_noise_rad_s=0.004",
            "truth.sensors.gyro_bias_rad_s=0.002,0,-0.002",
        ],
    )
    v, fc = VehicleModel(p, 1), FlightController(p, "iasmc")
    assert v.plant.inertia == (0.0104, 0.0104, 0.0104) and v.plant.mass_kg == 1.3
    assert v.rotors.delay_us == 16000 and v.rotors.time_constant_s == 0.02
    assert v.gyro.sigma == (0.004, 0.004, 0.004) and v.gyro.bias == (0.002, 0.0, -0.002)
    # the controller, its EKF and its mixer keep the believed values
    assert fc.rate_loop.inertia == (0.008, 0.008, 0.014)
    assert fc.estimator.gyro_sigma == (0.001, 0.001, 0.002)
    assert fc.mixer.speed_sq_max == v.autopilot_mixer.speed_sq_max
    assert p.airframe.mass_kg == 1.0 and p.actuator.delay_s == 0.008
    assert truth.group(p, 1)["airframe.inertia_kg_m2"] == [0.0104, 0.0104, 0.0104]


def test_draws_are_the_seeds_own_within_bounds_and_paired_across_everything_else():
    p = load_params("paper-attitude", overrides=SET)
    a, b = truth.values(p, 11), truth.values(p, 12)
    assert a == truth.values(p, 11) and a != b
    for seed in range(1, 200):
        v = truth.values(p, seed)
        assert 0.004 <= v["actuator.delay_s"] <= 0.016
        assert 0.0 <= v["rotor.motor_time_constant_s"] <= 0.025
        for j, nominal in zip(v["airframe.inertia_kg_m2"], (0.008, 0.008, 0.014)):
            assert 0.7 * nominal <= j <= 1.3 * nominal
        for s, nominal in zip(v["disturbance.sigma_nm"], (0.01, 0.01, 0.02)):
            assert 0.5 * nominal <= s <= 2.0 * nominal
        assert all(abs(x) <= 0.003 for x in v["sensors.gyro_bias_rad_s"])
    # a key's draw does not depend on the other keys of the set, nor on the gains flown
    alone = load_params("paper-attitude", overrides=[SET[0], "iasmc.gamma=9"])
    assert truth.values(alone, 11)["actuator.delay_s"] == a["actuator.delay_s"]
    # the axes of a 3-vector key are drawn on their own
    assert len(set(a["airframe.inertia_kg_m2"])) == 3


def test_uniform_draws_fill_their_range():
    p = load_params("paper-attitude", overrides=[SET[0]])
    d = np.array([truth.values(p, s)["actuator.delay_s"] for s in range(2000)])
    assert abs(d.mean() - 0.010) < 0.0003 and d.min() < 0.0042 and d.max() > 0.0158


def test_the_noise_streams_are_unchanged_by_a_drawn_vehicle():
    nominal = VehicleModel(load_params("paper-attitude"), 5)
    drawn = VehicleModel(
        load_params("paper-attitude", overrides=["uncertainty.actuator.delay_s=uniform(0.004, 0.016)"]), 5
    )
    for _ in range(300):
        assert nominal.gyro.sample((0.0, 0.0, 0.0)) == drawn.gyro.sample((0.0, 0.0, 0.0))
        assert nominal.disturbance.on_physics_step() == drawn.disturbance.on_physics_step()


def test_explicit_truth_wins_and_enabled_false_flies_the_nominal_plant():
    p = load_params("paper-attitude", overrides=[*SET, "truth.actuator.delay_s=0.02"])
    assert all(truth.values(p, s)["actuator.delay_s"] == 0.02 for s in range(1, 20))
    off = load_params("paper-attitude", overrides=[*SET, "uncertainty.enabled=false"])
    assert truth.plant_params(off, 3) is off and truth.group(off, 3) is None
    fewer = load_params("paper-attitude", overrides=[*SET, "uncertainty.actuator.delay_s=none"])
    assert "actuator.delay_s" not in truth.values(fewer, 3)


def test_toml_sections_and_a_resolved_config_round_trip(tmp_path):
    cfg = tmp_path / "robust.toml"
    cfg.write_text(
        "[truth.actuator]\ndelay_s = 0.014\n\n"
        '[uncertainty]\n"rotor.motor_time_constant_s" = "uniform(0, 0.025)"\n'
        'airframe.inertia_kg_m2 = ["uniform(0.7, 1.3) * nominal", "uniform(0.8, 1.2) * nominal", "normal(1, 0.1) * nominal"]\n'
    )
    p = load_params("paper-attitude", config=cfg)
    assert p.truth.get("actuator.delay_s") == 0.014
    assert p.value("truth.actuator.delay_s") == 0.014 and p.value("truth.rotor.motor_time_constant_s") == 0.0
    again = tmp_path / "again.toml"
    doc = p.to_dict()
    lines = [
        f"[{sec}]\n" + "".join(f'"{k}" = {json.dumps(v)}\n' for k, v in doc[sec].items())
        for sec in ("truth", "uncertainty")
    ]
    again.write_text("\n".join(lines))
    q = load_params("paper-attitude", config=again)
    assert (q.truth, q.uncertainty) == (p.truth, p.uncertainty)
    for seed in (1, 2):
        v = truth.values(q, seed)["airframe.inertia_kg_m2"]
        assert 0.7 * 0.008 <= v[0] <= 1.3 * 0.008 and 0.8 * 0.008 <= v[1] <= 1.2 * 0.008


@pytest.mark.parametrize(
    "item, words",
    [
        ("truth.airframe.inertia=0.01", "did you mean truth.airframe.inertia_kg_m2"),
        ("truth.iasmc.gamma=1", "[truth] takes the plant-side keys"),
        ("truth.actuator.delay_s=-0.001", "must be >= 0"),
        ("uncertainty.actuator.delay_s=uniform(0.02, 0.01)", "low bound must not exceed"),
        ("uncertainty.actuator.delay_s=unifrom(0, 0.01)", "did you mean uniform"),
        ("uncertainty.actuator.delay_s=0.01", "expected e.g. 'uniform(0.004, 0.016)'"),
        ("uncertainty.airframe.mass_kg=uniform(-1, 2)", "must be > 0"),
        ("uncertainty.airframe.mass_kg=loguniform(0, 2)", "loguniform needs bounds > 0"),
        ("uncertainty.airframe.frame=uniform(0, 1)", "[uncertainty] takes the plant-side keys"),
        ("truht.actuator.delay_s=0.01", "did you mean [truth]"),
        ("uncertainty.actuator.dlay_s=none", "did you mean uncertainty.actuator.delay_s"),
    ],
)
def test_bad_truth_and_uncertainty_are_one_line_naming_the_key(item, words):
    with pytest.raises(ParamError) as err:
        load_params("paper-attitude", overrides=[item])
    assert words in str(err.value) and "\n" not in str(err.value)


def test_normal_draws_are_clipped_at_three_sigma():
    p = load_params("paper-attitude", overrides=["uncertainty.airframe.mass_kg=normal(1, 0.1) * nominal"])
    m = np.array([truth.values(p, s)["airframe.mass_kg"] for s in range(3000)])
    assert m.min() >= 0.7 - 1e-12 and m.max() <= 1.3 + 1e-12
    assert math.isclose(m.mean(), 1.0, abs_tol=0.01) and math.isclose(m.std(), 0.1, rel_tol=0.08)


def test_relative_bounds_that_look_absolute_are_refused():
    with pytest.raises(ParamError, match=r"draws 0.004-0.016 times the believed value"):
        load_params("paper-attitude", overrides=["uncertainty.actuator.delay_s=uniform(0.004, 0.016) * nominal"])
    assert load_params("paper-attitude", overrides=["uncertainty.actuator.delay_s=uniform(0.5, 2) * nominal"])
