"""The EKF's model as small pure functions (state x = [phi, theta, psi, b_x, b_y, b_z]).

Prediction (gyro as input u, bias-corrected, Euler ZYX kinematics, explicit Euler step):
    eta_k+1 = eta_k + dt W(phi, theta) (u - b),   b_k+1 = b_k
Measurement: the accel/mag Euler angles, h(x) = eta, with the yaw residual wrapped to [-pi, pi).
"""

from __future__ import annotations

import math

import numpy as np

from sitl_iasmc.frames import Vec3, wrap_pi
from sitl_iasmc.laws import law

State = tuple[float, float, float, float, float, float]
Matrix6 = tuple[State, State, State, State, State, State]

H = np.hstack([np.eye(3), np.zeros((3, 3))])


def f(x: np.ndarray, gyro: tuple[float, float, float], dt: float) -> np.ndarray:
    return predict_terms(x, gyro, dt, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))[0]


def F_jacobian(x: np.ndarray, gyro: tuple[float, float, float], dt: float) -> np.ndarray:
    """d f / d x, analytic (a test checks it against finite differences of f)."""
    return predict_terms(x, gyro, dt, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))[1]


def h(x: np.ndarray) -> np.ndarray:
    return x[0:3].copy()


def H_jacobian(x: np.ndarray) -> np.ndarray:  # noqa: ARG001 - filterpy passes the state
    return H


def residual(z: np.ndarray, hx: np.ndarray) -> np.ndarray:
    y = z - hx
    y[2, 0] = wrap_pi(float(y[2, 0]))
    return y


def process_noise(
    x: np.ndarray, gyro_sigma: tuple[float, float, float], bias_walk: tuple[float, float, float], dt: float
) -> np.ndarray:
    """Q: the gyro's white noise mapped through W over one step, dt^2 W diag(sigma^2) W^T, and the
    bias random walk, diag(walk^2 dt)."""
    return predict_terms(x, (0.0, 0.0, 0.0), dt, gyro_sigma, bias_walk)[2]


def predict_terms(
    x: np.ndarray,
    gyro: tuple[float, float, float],
    dt: float,
    gyro_sigma: tuple[float, float, float],
    bias_walk: tuple[float, float, float],
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """f(x), its Jacobian F and the process noise Q in one pass, sharing the trigonometry: the EKF's
    prediction runs at the IMU rate. `f`, `F_jacobian` and `process_noise` above are views of it, and
    the law `prediction` is its arithmetic (the fleet engine's EKF calls that one directly)."""
    x_new, F, Q = prediction(tuple(x[:, 0].tolist()), gyro, dt, gyro_sigma, bias_walk)
    return np.array(x_new).reshape(6, 1), np.array(F), np.array(Q)


@law
def prediction(x: State, gyro: Vec3, dt: float, gyro_sigma: Vec3, bias_walk: Vec3) -> tuple[State, Matrix6, Matrix6]:
    """(f(x), F, Q) as tuples: x_new = [eta + dt W(phi, theta)(u - b), b]; F = df/dx; Q = the gyro's white
    noise mapped through W over one step, dt^2 W diag(sigma^2) W^T, and the bias walk, diag(walk^2 dt)."""
    phi, theta, psi, bx, by, bz = x
    p, q, r = gyro[0] - bx, gyro[1] - by, gyro[2] - bz
    sf, cf = math.sin(phi), math.cos(phi)
    st, ct = math.sin(theta), math.cos(theta)
    tt, sec = st / ct, 1.0 / ct
    a = sf * q + cf * r
    b = cf * q - sf * r
    x_new = (phi + dt * (p + a * tt), theta + dt * b, wrap_pi(psi + dt * a * sec), bx, by, bz)
    F = (
        (1.0 + dt * b * tt, dt * a * sec * sec, 0.0, -dt, -dt * sf * tt, -dt * cf * tt),
        (-dt * a, 1.0, 0.0, 0.0, -dt * cf, dt * sf),
        (dt * b * sec, dt * a * tt * sec, 1.0, 0.0, -dt * sf * sec, -dt * cf * sec),
        (0.0, 0.0, 0.0, 1.0, 0.0, 0.0),
        (0.0, 0.0, 0.0, 0.0, 1.0, 0.0),
        (0.0, 0.0, 0.0, 0.0, 0.0, 1.0),
    )
    # squares as products: `x ** 2` is libm's pow in CPython and x * x once compiled, which differ in the
    # last bit for about one value in a thousand
    g0, g1, g2 = dt * gyro_sigma[0], dt * gyro_sigma[1], dt * gyro_sigma[2]
    v1, v2, v3 = g0 * g0, g1 * g1, g2 * g2
    w01, w02, w11, w12, w21, w22 = sf * tt, cf * tt, cf, -sf, sf * sec, cf * sec
    q01 = v2 * w01 * w11 + v3 * w02 * w12
    q02 = v2 * w01 * w21 + v3 * w02 * w22
    q12 = v2 * w11 * w21 + v3 * w12 * w22
    Q = (
        (v1 + v2 * w01 * w01 + v3 * w02 * w02, q01, q02, 0.0, 0.0, 0.0),
        (q01, v2 * w11 * w11 + v3 * w12 * w12, q12, 0.0, 0.0, 0.0),
        (q02, q12, v2 * w21 * w21 + v3 * w22 * w22, 0.0, 0.0, 0.0),
        (0.0, 0.0, 0.0, bias_walk[0] * bias_walk[0] * dt, 0.0, 0.0),
        (0.0, 0.0, 0.0, 0.0, bias_walk[1] * bias_walk[1] * dt, 0.0),
        (0.0, 0.0, 0.0, 0.0, 0.0, bias_walk[2] * bias_walk[2] * dt),
    )
    return x_new, F, Q
