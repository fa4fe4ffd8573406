"""The fleet's EKF against filterpy's, step by step: the scalar engine and the processes keep filterpy's
ExtendedKalmanFilter; the fleet kernel runs estimation/ekf_spec.py's predict and update, filterpy's
arithmetic through the same BLAS and LAPACK routines, compiled by numba here as in the kernel: the same bits."""

import numba
import numpy as np
import pytest

from sitl_iasmc.estimation import ekf_spec
from sitl_iasmc.estimation.ekf import AttitudeEKF
from sitl_iasmc.estimation.spec import MAX_SCRATCH
from sitl_iasmc.fleet import dispatch
from sitl_iasmc.params import load_params

dispatch.register_laws()
predict, update = numba.njit(ekf_spec.ekf_predict), numba.njit(ekf_spec.ekf_update)


@pytest.mark.parametrize(
    ("scenario", "overrides"),
    [("paper-attitude", []), ("paper-ekf", []), ("paper-attitude", ["ekf.gyro_calibration_s=1"])],
)
def test_predict_and_update_give_filterpys_bits(scenario, overrides):
    p = load_params(scenario, overrides=overrides)
    ekf = AttitudeEKF(p.ekf, p.sensors, p.scenario.control_dt_s)
    rng = np.random.default_rng(7)
    first = tuple(rng.normal(0.0, 0.2, 3).tolist())
    ekf.update(first)  # initialise from a measurement
    c, s = np.array(ekf_spec.constants(p)), np.array(ekf_spec.initial(p))
    w = np.zeros(MAX_SCRATCH)
    update(c, s, w, first)  # the first measurement initialises
    x, P = s[ekf_spec.X : ekf_spec.X + 6], s[ekf_spec.P : ekf_spec.P + 36].reshape(6, 6)  # views of the state
    worst = 0.0
    truth = np.array(first)
    for k in range(3000):
        gyro = tuple((rng.normal(0.0, 0.5, 3) + (0.02, -0.015, 0.01)).tolist())
        ekf.predict(gyro, 0.005)
        predict(c, s, w, gyro, 0.005)
        truth = truth + 0.005 * np.array(gyro)
        if k % 10 == 0:
            z = tuple((truth + rng.normal(0.0, 0.02, 3)).tolist())
            ekf.update(z)
            update(c, s, w, z)
        fx, fP = ekf.kf.x[:, 0], ekf.kf.P
        worst = max(
            worst, np.max(np.abs(x - fx) / np.maximum(np.abs(fx), 1e-3)), np.max(np.abs(P - fP) / np.max(np.abs(fP)))
        )
        assert np.array_equal(x, fx), (k, x - fx)
        assert np.array_equal(P, fP), (k, P - fP)
    print(f"measured: fleet EKF vs filterpy over 3000 steps, worst relative difference {worst:.1e}")
