import math

import numpy as np

from sitl_iasmc.params import DisturbanceParams, load_params
from sitl_iasmc.samples import ActuatorCommand
from vehicle.disturbance import DisturbanceTorque
from vehicle.model import VehicleModel
from vehicle.noise import streams


def test_gauss_markov_has_its_stationary_sigma_and_correlation_time():
    params = DisturbanceParams(model="gauss-markov", sigma_nm=(0.01, 0.02, 0.04), correlation_time_s=0.1)
    d = DisturbanceTorque(params, 0.001, streams(7)["disturbance"])
    x = np.array([d.on_physics_step() for _ in range(400_000)])  # 400 s
    np.testing.assert_allclose(x.std(axis=0), params.sigma_nm, rtol=0.06)
    lag = 100  # one correlation time: autocorrelation e^-1
    r = np.mean(x[:-lag, 0] * x[lag:, 0]) / x[:, 0].var()
    assert abs(r - math.exp(-1.0)) < 0.08


def test_white_and_none():
    params = DisturbanceParams(model="white", sigma_nm=(0.01, 0.01, 0.02))
    d = DisturbanceTorque(params, 0.001, streams(1)["disturbance"])
    vals = []
    for _ in range(20_000):
        d.on_control_step()
        a, b = d.on_physics_step(), d.on_physics_step()
        assert a == b  # held over the control step
        vals.append(a)
    np.testing.assert_allclose(np.std(vals, axis=0), params.sigma_nm, rtol=0.03)
    d = DisturbanceTorque(DisturbanceParams(model="none"), 0.001, streams(1)["disturbance"])
    d.on_control_step()
    assert d.on_physics_step() == (0.0, 0.0, 0.0)


def test_gyro_has_bias_noise_and_drift_and_attitude_comes_at_its_rate():
    p = load_params("paper-ekf")
    v = VehicleModel(p)
    hover = v.mixer.to_fractions(v.mixer.speeds_sq((9.81, 0, 0, 0)))
    errs, n_att = [], 0
    for _ in range(4000):  # 20 s
        imu, att, truth = v.sense()
        errs.append(np.subtract(imu.gyro_rad_s, truth.rates_rad_s))
        n_att += att is not None
        v.actuate(ActuatorCommand(v.time_usec, hover))
        v.advance()
    errs = np.array(errs)
    assert n_att == 20 * 50
    # gyro - truth = constant bias + random-walk drift (~2e-4 * sqrt(20 s)) + white noise
    np.testing.assert_allclose(np.mean(errs, axis=0), p.sensors.gyro_bias_rad_s, atol=3e-3)
    np.testing.assert_allclose(np.std(errs, axis=0), p.sensors.gyro_noise_rad_s, rtol=0.5)
    assert np.all(np.abs(v.gyro.drift) > 0) and np.all(np.abs(v.gyro.drift) < 0.01)


def test_the_realisation_does_not_depend_on_the_commands():
    """Different controllers see the same noise: streams advance by time, not by what is commanded."""
    p = load_params("paper-attitude")
    a, b = VehicleModel(p), VehicleModel(p)
    for k in range(400):
        ia, aa, _ = a.sense()
        ib, ab, _ = b.sense()
        if k:
            np.testing.assert_array_equal(a.disturbance.value, b.disturbance.value)
        assert (aa is None) == (ab is None)
        a.actuate(ActuatorCommand(a.time_usec, (0.30, 0.31, 0.30, 0.29)))
        b.actuate(ActuatorCommand(b.time_usec, (0.29, 0.30, 0.31, 0.30)))
        a.advance()
        b.advance()
    assert a.truth().rates_rad_s != b.truth().rates_rad_s  # the flights differ ...
    assert a.gyro.drift == b.gyro.drift  # ... the noise does not
