"""The fleet's EKF algebra against filterpy's, step by step: the scalar engine and the processes keep
filterpy's ExtendedKalmanFilter; the fleet kernel has its own loops over 6x6 arrays."""

import numpy as np
import pytest

from sitl_iasmc.estimation.ekf import AttitudeEKF
from sitl_iasmc.params import load_params

kernel = pytest.importorskip("sitl_iasmc.fleet.kernel")


@pytest.mark.parametrize(
    ("scenario", "overrides"),
    [("paper-attitude", []), ("paper-ekf", []), ("paper-attitude", ["ekf.gyro_calibration_s=1"])],
)
def test_predict_and_update_equal_filterpys_to_1e12(scenario, overrides):
    p = load_params(scenario, overrides=overrides)
    ekf = AttitudeEKF(p.ekf, p.sensors, p.scenario.control_dt_s)
    rng = np.random.default_rng(7)
    first = tuple(rng.normal(0.0, 0.2, 3).tolist())
    ekf.update(first)  # initialise from a measurement
    x, P = np.zeros(6), np.zeros((6, 6))
    R = tuple(np.diag(ekf.R).tolist())
    kernel.ekf_reset(x, P, first, R, ekf.bias_var0)
    scratch = [np.empty((6, 6)), np.empty((6, 3)), np.empty((6, 6)), np.empty((6, 6))]
    worst = 0.0
    truth = np.array(first)
    for k in range(3000):
        gyro = tuple((rng.normal(0.0, 0.5, 3) + (0.02, -0.015, 0.01)).tolist())
        ekf.predict(gyro, 0.005)
        kernel.ekf_predict(x, P, gyro, 0.005, ekf.gyro_sigma, ekf.bias_walk, scratch[0])
        truth = truth + 0.005 * np.array(gyro)
        if k % 10 == 0:
            z = tuple((truth + rng.normal(0.0, 0.02, 3)).tolist())
            ekf.update(z)
            kernel.ekf_update(x, P, z, R, scratch[1], scratch[2], scratch[0], scratch[3])
        fx, fP = ekf.kf.x[:, 0], ekf.kf.P
        worst = max(
            worst, np.max(np.abs(x - fx) / np.maximum(np.abs(fx), 1e-3)), np.max(np.abs(P - fP) / np.max(np.abs(fP)))
        )
        assert np.allclose(x, fx, rtol=1e-12, atol=1e-15), (k, x - fx)
        assert np.allclose(P, fP, rtol=1e-12, atol=1e-12 * np.max(np.abs(fP))), (k, P - fP)
    print(f"measured: fleet EKF vs filterpy over 3000 steps, worst relative difference {worst:.1e}")
