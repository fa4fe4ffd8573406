"""The estimators as specs: found by name, run through one interface, and Mahony's filter doing what its
paper says (the attitude follows the measurement, the bias estimate converges to the gyro's bias)."""

import math

import numpy as np
import pytest

from sitl_iasmc.cli import main
from sitl_iasmc.estimation import mahony, registry
from sitl_iasmc.estimation.spec import make
from sitl_iasmc.frames import euler_to_quat, quat_to_euler
from sitl_iasmc.params import ParamError, load_params


def test_the_built_in_estimators_and_a_one_line_error_for_an_unknown_one():
    assert registry.names()[:3] == ("ekf", "gyro", "mahony")
    with pytest.raises(ParamError, match=r"unknown estimator 'mahoney' \(did you mean mahony\? known: ekf, gyro"):
        registry.get("mahoney")
    with pytest.raises(ParamError, match=r"scenario.estimator in .*--set: unknown estimator 'kalman'"):
        load_params("paper-attitude", overrides=["scenario.estimator=kalman"])


def test_the_mahony_section_is_a_parameter_section_with_units():
    p = load_params("paper-attitude", overrides=["mahony.k_p_per_s=3", "scenario.estimator=mahony"])
    assert p.mahony.k_p_per_s == 3.0 and p.scenario.estimator == "mahony"
    assert p.to_dict()["mahony"]["k_i_per_s2"] == 0.3
    with pytest.raises(ParamError, match="mahony.k_p_per_s in --set .*must be > 0"):
        load_params("paper-attitude", overrides=["mahony.k_p_per_s=0"])


def test_a_rotation_keeps_the_quaternion_unit_and_composes_exactly():
    s = [*euler_to_quat(0.1, -0.2, 0.3), 0.0, 0.0, 0.0, 1.0]
    for _ in range(1000):
        mahony.rotate_by(s, 0.001, -0.002, 0.0005)
    assert math.isclose(sum(v * v for v in s[:4]), 1.0, rel_tol=1e-12)
    # a constant body rate about x alone from level: roll grows by the angle, nothing else
    s = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]
    for _ in range(100):
        mahony.rotate_by(s, 0.002, 0.0, 0.0)
    roll, pitch, yaw = quat_to_euler(tuple(s[:4]))
    assert roll == pytest.approx(0.2, abs=1e-12) and abs(pitch) < 1e-12 and abs(yaw) < 1e-12


def test_mahony_follows_the_measurement_and_learns_the_gyro_bias():
    p = load_params("paper-attitude", overrides=["scenario.estimator=mahony"])
    est = make(registry.get("mahony"), p)
    bias = (0.01, -0.02, 0.015)
    attitude = (0.05, -0.1, 0.4)  # held still: the gyro reads only its bias (and noise)
    rng = np.random.default_rng(3)
    est.update(tuple(a + 0.3 for a in attitude))  # starts 0.3 rad off on every axis
    for k in range(1, 200 * 60):  # 60 s at 200 Hz, the attitude at 50 Hz
        est.predict(tuple(b + rng.normal(0.0, 0.001) for b in bias), 0.005)
        if k % 4 == 0:
            est.update(tuple(a + rng.normal(0.0, math.radians(1.0)) for a in attitude))
    assert np.allclose(est.bias, bias, atol=2e-3), est.bias
    assert np.allclose(est.euler, attitude, atol=math.radians(0.5)), est.euler


def test_the_estimator_flag_sets_the_parameter(tmp_path, capsys):
    code = main(
        ["sim", "--estimator", "mahony", "--set", "scenario.duration_s=1", "--no-figures", "--out", str(tmp_path)]
    )
    assert code == 0
    import json

    saved = json.loads((tmp_path / "params.json").read_text())
    assert saved["params"]["scenario"]["estimator"] == "mahony", saved.keys()
    with pytest.raises(SystemExit):
        main(["sim", "--estimator", "kalman", "--out", str(tmp_path / "x")])
    err = capsys.readouterr().err
    assert "unknown estimator 'kalman'" in err
