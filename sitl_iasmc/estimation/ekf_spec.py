"""The paper's attitude EKF as an estimator spec (`--estimator ekf`, the default).

The scalar engine and the processes run filterpy's filter (estimation/ekf.py, `scalar`); the laws here
are the same algebra as loops over a flat state, for the fleet kernel (filterpy's ExtendedKalmanFilter
predict / update: F P F^T + Q, then the Joseph form with H = [I 0] and the yaw residual wrapped). A
test holds the two equal step by step to 1e-12 (tests/fleet/test_fleet_ekf.py): they differ in the
last bits of a sum's order, as filterpy's products go through BLAS.

State: x = [phi, theta, psi, b_x, b_y, b_z] at 0, P (6x6, row-major) at 6, initialised at 42.
Scratch: T (6x6) at 0, P2 (6x6) at 36, K (6x3) at 72, I - K H (6x6) at 90.
"""

from __future__ import annotations

import numpy as np

from sitl_iasmc.estimation.ekf import AttitudeEKF
from sitl_iasmc.estimation.model import prediction
from sitl_iasmc.estimation.spec import Estimator
from sitl_iasmc.frames import wrap_pi
from sitl_iasmc.laws import law

X, P, INIT = 0, 6, 42
R, BIAS_VAR0, GYRO_SIGMA, WALK = 0, 3, 6, 9  # the constants
T, P2, K, IKH = 0, 36, 72, 90  # the scratch


def _filter(params) -> AttitudeEKF:
    return AttitudeEKF(params.ekf, params.sensors, params.scenario.control_dt_s)  # one IMU sample a step


def constants(params) -> list[float]:
    ekf = _filter(params)
    return [*np.diag(ekf.R), *ekf.bias_var0, *ekf.gyro_sigma, *ekf.bias_walk]


def initial(params) -> list[float]:
    """The filter before any measurement, read off filterpy's (level, the priors' covariance)."""
    kf = _filter(params).kf
    return [*kf.x.ravel(), *kf.P.ravel(), 0.0]


@law
def ekf_reset(c, s, euler) -> None:
    """filterpy's state from the first measurement (its variances R), zero bias (variances bias_var0)."""
    for r in range(6):
        s[X + r] = 0.0
        for col in range(6):
            s[P + 6 * r + col] = 0.0
    for j in range(3):
        s[X + j] = euler[j]
        s[P + 7 * j] = c[R + j]
        s[P + 7 * (3 + j)] = c[BIAS_VAR0 + j]
    s[INIT] = 1.0


@law
def ekf_predict(c, s, w, gyro, dt: float) -> None:
    """x = f(x); P = F P F^T + Q (the law `prediction` gives f, F and Q). F is [[A, B], [0, I]] (the bias
    only walks), so only its top three rows multiply: half the products of a dense 6x6 sandwich."""
    x_new, F, Q = prediction(
        (s[X], s[X + 1], s[X + 2], s[X + 3], s[X + 4], s[X + 5]),
        gyro,
        dt,
        (c[GYRO_SIGMA], c[GYRO_SIGMA + 1], c[GYRO_SIGMA + 2]),
        (c[WALK], c[WALK + 1], c[WALK + 2]),
    )
    for r in range(6):
        s[X + r] = x_new[r]
    for r in range(3):  # T = F P: the top rows mix, the bottom rows are P's own
        for col in range(6):
            acc = 0.0
            for k in range(6):
                acc += F[r][k] * s[P + 6 * k + col]
            w[T + 6 * r + col] = acc
    for r in range(3, 6):
        for col in range(6):
            w[T + 6 * r + col] = s[P + 6 * r + col]
    for r in range(6):  # P = T F^T + Q: the left columns mix, the right ones are T's own
        for col in range(3):
            acc = 0.0
            for k in range(6):
                acc += w[T + 6 * r + k] * F[col][k]
            s[P + 6 * r + col] = acc + Q[r][col]
        for col in range(3, 6):
            s[P + 6 * r + col] = w[T + 6 * r + col] + Q[r][col]


@law
def ekf_update(c, s, w, z) -> None:
    """filterpy's update with H = [I 0], the yaw residual wrapped, Joseph form; then yaw wrapped. The
    first measurement initialises the filter instead."""
    if s[INIT] == 0.0:
        ekf_reset(c, s, z)
        return
    r0, r1, r2 = c[R], c[R + 1], c[R + 2]
    s00, s01, s02 = s[P] + r0, s[P + 1], s[P + 2]
    s10, s11, s12 = s[P + 6], s[P + 7] + r1, s[P + 8]
    s20, s21, s22 = s[P + 12], s[P + 13], s[P + 14] + r2
    det = s00 * (s11 * s22 - s12 * s21) - s01 * (s10 * s22 - s12 * s20) + s02 * (s10 * s21 - s11 * s20)
    i00, i01, i02 = (s11 * s22 - s12 * s21) / det, (s02 * s21 - s01 * s22) / det, (s01 * s12 - s02 * s11) / det
    i10, i11, i12 = (s12 * s20 - s10 * s22) / det, (s00 * s22 - s02 * s20) / det, (s02 * s10 - s00 * s12) / det
    i20, i21, i22 = (s10 * s21 - s11 * s20) / det, (s01 * s20 - s00 * s21) / det, (s00 * s11 - s01 * s10) / det
    for r in range(6):  # K = P H^T S^-1
        a, b, d = s[P + 6 * r], s[P + 6 * r + 1], s[P + 6 * r + 2]
        w[K + 3 * r] = a * i00 + b * i10 + d * i20
        w[K + 3 * r + 1] = a * i01 + b * i11 + d * i21
        w[K + 3 * r + 2] = a * i02 + b * i12 + d * i22
    y0, y1, y2 = z[0] - s[X], z[1] - s[X + 1], wrap_pi(z[2] - s[X + 2])
    for r in range(6):
        s[X + r] = s[X + r] + (w[K + 3 * r] * y0 + w[K + 3 * r + 1] * y1 + w[K + 3 * r + 2] * y2)
    for r in range(6):  # I - K H
        for col in range(6):
            w[IKH + 6 * r + col] = (1.0 if r == col else 0.0) - (w[K + 3 * r + col] if col < 3 else 0.0)
    for r in range(6):  # T = (I - K H) P
        for col in range(6):
            acc = 0.0
            for k in range(6):
                acc += w[IKH + 6 * r + k] * s[P + 6 * k + col]
            w[T + 6 * r + col] = acc
    for r in range(6):  # P = T (I - K H)^T + K R K^T
        for col in range(6):
            acc = 0.0
            for k in range(6):
                acc += w[T + 6 * r + k] * w[IKH + 6 * col + k]
            w[P2 + 6 * r + col] = acc + (
                w[K + 3 * r] * r0 * w[K + 3 * col]
                + w[K + 3 * r + 1] * r1 * w[K + 3 * col + 1]
                + w[K + 3 * r + 2] * r2 * w[K + 3 * col + 2]
            )
    for r in range(36):
        s[P + r] = w[P2 + r]
    s[X + 2] = wrap_pi(s[X + 2])


@law
def ekf_output(c, s):  # noqa: ARG001
    return (s[X], s[X + 1], s[X + 2]), (s[X + 3], s[X + 4], s[X + 5])


SPEC = Estimator(
    name="ekf",
    state=(("x", 6), ("P", 36), ("initialised", 1)),
    constants=constants,
    initial=initial,
    predict=ekf_predict,
    update=ekf_update,
    output=ekf_output,
    scalar=_filter,
    summary="the paper's EKF on Euler angles and gyro bias (filterpy's, in the scalar engine)",
)
