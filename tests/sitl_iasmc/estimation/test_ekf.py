import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from sitl_iasmc.estimation import model
from sitl_iasmc.estimation.ekf import AttitudeEKF
from sitl_iasmc.params import load_params

small = st.floats(-1.2, 1.2, allow_nan=False)
bias = st.floats(-0.1, 0.1, allow_nan=False)
rate = st.floats(-3.0, 3.0, allow_nan=False)


@settings(max_examples=200)
@given(small, small, st.floats(-3.0, 3.0), bias, bias, bias, rate, rate, rate)
def test_F_jacobian_matches_finite_differences(phi, theta, psi, bx, by, bz, p, q, r):
    x = np.array([[phi], [theta], [psi], [bx], [by], [bz]])
    gyro, dt, h = (p, q, r), 0.005, 1e-6
    F = model.F_jacobian(x, gyro, dt)
    fd = np.zeros((6, 6))
    for j in range(6):
        dx = np.zeros((6, 1))
        dx[j] = h
        diff = model.f(x + dx, gyro, dt) - model.f(x - dx, gyro, dt)
        diff[2, 0] = (diff[2, 0] + math.pi) % (2 * math.pi) - math.pi  # yaw wraps
        fd[:, j] = diff[:, 0] / (2 * h)
    np.testing.assert_allclose(F, fd, atol=1e-6)


@given(small, small, st.floats(-3.0, 3.0))
def test_H_jacobian_matches_finite_differences(phi, theta, psi):
    x = np.array([[phi], [theta], [psi], [0.01], [0.0], [-0.01]])
    h = 1e-6
    fd = np.column_stack([((model.h(x + dx) - model.h(x - dx)) / (2 * h))[:, 0] for dx in np.eye(6)[:, :, None] * h])
    np.testing.assert_allclose(model.H_jacobian(x), fd, atol=1e-9)


def test_yaw_residual_wraps():
    y = model.residual(np.array([[0.0], [0.0], [math.pi - 0.01]]), np.array([[0.0], [0.0], [-math.pi + 0.01]]))
    assert abs(y[2, 0] + 0.02) < 1e-12


def test_process_noise_is_symmetric_positive_semidefinite():
    x = np.array([[0.3], [-0.4], [1.0], [0.0], [0.0], [0.0]])
    Q = model.process_noise(x, (0.001, 0.002, 0.003), (1e-4, 1e-4, 1e-4), 0.005)
    np.testing.assert_allclose(Q, Q.T)
    assert np.all(np.linalg.eigvalsh(Q) >= -1e-20)


def test_ekf_learns_a_constant_gyro_bias_at_rest():
    p = load_params("paper-ekf")
    ekf = AttitudeEKF(p.ekf, p.sensors)
    rng = np.random.default_rng(3)
    true_bias = np.array([0.02, -0.015, 0.01])
    ekf.update((0.0, 0.0, 0.0))
    for k in range(1, 6000):  # 30 s at 200 Hz, attitude at 50 Hz
        ekf.predict(tuple(true_bias + rng.normal(0, 0.001, 3)), 0.005)
        if k % 4 == 0:
            ekf.update(tuple(np.radians(rng.normal(0, [1.0, 1.0, 2.0]))))
    np.testing.assert_allclose(ekf.bias, true_bias, atol=2e-3)
    assert max(abs(a) for a in ekf.euler) < math.radians(1.0)
    P = ekf.kf.P
    np.testing.assert_allclose(P, P.T, atol=1e-15)
    assert np.all(np.linalg.eigvalsh(P) > 0)


def test_process_noise_matches_its_definition():
    x = np.array([[0.3], [-0.4], [1.0], [0.0], [0.0], [0.0]])
    sf, cf, ct, tt = np.sin(0.3), np.cos(0.3), np.cos(-0.4), np.tan(-0.4)
    W = np.array([[1, sf * tt, cf * tt], [0, cf, -sf], [0, sf / ct, cf / ct]])
    sigma, walk, dt = np.array([0.001, 0.002, 0.003]), np.array([1e-4, 2e-4, 3e-4]), 0.005
    expected = np.zeros((6, 6))
    expected[:3, :3] = dt**2 * W @ np.diag(sigma**2) @ W.T
    expected[3:, 3:] = np.diag(walk**2 * dt)
    np.testing.assert_allclose(model.process_noise(x, tuple(sigma), tuple(walk), dt), expected, rtol=1e-12, atol=1e-25)


@given(small, small, st.floats(-3.0, 3.0), bias, bias, bias, rate, rate, rate)
def test_prediction_is_the_euler_kinematics(phi, theta, psi, bx, by, bz, p, q, r):
    from sitl_iasmc.frames import euler_rates, wrap_pi

    x = np.array([[phi], [theta], [psi], [bx], [by], [bz]])
    d = euler_rates(phi, theta, p - bx, q - by, r - bz)
    expected = [phi + 0.005 * d[0], theta + 0.005 * d[1], wrap_pi(psi + 0.005 * d[2]), bx, by, bz]
    np.testing.assert_allclose(model.f(x, (p, q, r), 0.005)[:, 0], expected, rtol=1e-12, atol=1e-12)
