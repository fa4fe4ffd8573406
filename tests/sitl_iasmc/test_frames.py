import math

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from sitl_iasmc import frames

angle = st.floats(-math.pi, math.pi, allow_nan=False)
tilt = st.floats(-1.4, 1.4, allow_nan=False)  # away from the Euler singularity at +-90 deg
rate = st.floats(-5.0, 5.0, allow_nan=False)


@given(tilt, tilt, angle)
def test_euler_quaternion_matrix_agree(phi, theta, psi):
    q = frames.euler_to_quat(phi, theta, psi)
    assert abs(sum(v * v for v in q) - 1.0) < 1e-12
    np.testing.assert_allclose(frames.quat_to_matrix(q), frames.euler_to_matrix(phi, theta, psi), atol=1e-12)
    back = frames.quat_to_euler(q)
    assert abs(back[0] - phi) < 1e-9 and abs(back[1] - theta) < 1e-9
    assert abs(frames.wrap_pi(back[2] - psi)) < 1e-9


@given(tilt, tilt, rate, rate, rate)
def test_w_and_its_inverse(phi, theta, p, q, r):
    eta_dot = frames.euler_rates(phi, theta, p, q, r)
    np.testing.assert_allclose(frames.body_rates(phi, theta, *eta_dot), (p, q, r), atol=1e-9)


def test_matrix_is_body_to_ned():
    # 90 deg yaw: body x (forward) points east.
    R = np.array(frames.euler_to_matrix(0.0, 0.0, math.pi / 2)).reshape(3, 3)
    np.testing.assert_allclose(R @ [1, 0, 0], [0, 1, 0], atol=1e-12)
    # positive pitch raises the nose: body x gets a negative down component.
    R = np.array(frames.euler_to_matrix(0.0, 0.3, 0.0)).reshape(3, 3)
    assert (R @ [1, 0, 0])[2] < 0


@given(tilt, tilt, angle, rate, rate, rate, rate, rate, rate)
def test_body_rates_dot_matches_finite_difference(phi, theta, psi, d1, d2, d3, a1, a2, a3):
    eta, eta_dot, eta_ddot = np.array([phi, theta, psi]), np.array([d1, d2, d3]), np.array([a1, a2, a3])
    h = 1e-6

    def w(t):
        e = eta + eta_dot * t + 0.5 * eta_ddot * t * t
        return np.array(frames.body_rates(e[0], e[1], *(eta_dot + eta_ddot * t)))

    fd = (w(h) - w(-h)) / (2 * h)
    np.testing.assert_allclose(frames.body_rates_dot(tuple(eta), tuple(eta_dot), tuple(eta_ddot)), fd, atol=1e-5)


def test_wrap_pi():
    assert frames.wrap_pi(3 * math.pi / 2) == -math.pi / 2
    assert abs(frames.wrap_pi(-3 * math.pi / 2) - math.pi / 2) < 1e-15
