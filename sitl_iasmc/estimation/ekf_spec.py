"""The paper's attitude EKF as an estimator spec (`--estimator ekf`, the default).

The scalar engine and the processes run filterpy's filter (estimation/ekf.py, `scalar`). The fleet kernel
runs `ekf_predict` and `ekf_update` below: filterpy's ExtendedKalmanFilter arithmetic in filterpy's order
(F P F^T + Q; then K from scipy's inv, the Joseph form with H = [I 0], the yaw residual wrapped), through
the BLAS and LAPACK calls numpy and scipy make (numba's np.dot and np.linalg.inv call the same routines),
so the two give the same bits step for step (tests/fleet/test_fleet_ekf.py). Hand-written loops over 6x6
arrays, as before, differ in a sum's order: 1e-12 per step, 2e-5 in a metric after 60 s of closed loop.
They cost about a fifth of the kernel's time more (bench fleet).

State: x = [phi, theta, psi, b_x, b_y, b_z] at 0, P (6x6, row-major) at 6, initialised at 42.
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
def ekf_output(c, s):  # noqa: ARG001
    return (s[X], s[X + 1], s[X + 2]), (s[X + 3], s[X + 4], s[X + 5])


# --- the fleet's: filterpy's arithmetic in filterpy's order ------------------------------------------
# Not laws (numpy's matrix products): compiled by numba into the kernel; in Python, np.linalg.inv would be
# numpy's (LAPACK gesv), not scipy's, so the scalar engine runs filterpy's filter itself.

_H = np.hstack((np.eye(3), np.zeros((3, 3))))
_I6 = np.eye(6)
_I3 = np.eye(3)


def ekf_predict(c, s, w, gyro, dt: float) -> None:  # noqa: ARG001
    x_new, F_t, Q_t = prediction(
        (s[X], s[X + 1], s[X + 2], s[X + 3], s[X + 4], s[X + 5]),
        gyro,
        dt,
        (c[GYRO_SIGMA], c[GYRO_SIGMA + 1], c[GYRO_SIGMA + 2]),
        (c[WALK], c[WALK + 1], c[WALK + 2]),
    )
    F = np.empty((6, 6))
    Q = np.empty((6, 6))
    for r in range(6):
        s[X + r] = x_new[r]
        for col in range(6):
            F[r, col] = F_t[r][col]
            Q[r, col] = Q_t[r][col]
    P = np.empty((6, 6))
    for r in range(36):
        P[r // 6, r % 6] = s[P_AT + r]
    P = np.dot(np.dot(F, P), F.T) + Q
    for r in range(36):
        s[P_AT + r] = P[r // 6, r % 6]


def ekf_update(c, s, w, z) -> None:  # noqa: ARG001 - numpy allocates its own
    if s[INIT] == 0.0:
        ekf_reset(c, s, z)
        return
    P = np.empty((6, 6))
    x = np.empty((6, 1))
    for r in range(36):
        P[r // 6, r % 6] = s[P_AT + r]
    for r in range(6):
        x[r, 0] = s[X + r]
    R = np.zeros((3, 3))
    for j in range(3):
        R[j, j] = c[R_AT + j]
    H = _H
    PHT = np.dot(P, H.T)
    S = np.dot(H, PHT) + R
    SI = np.linalg.inv(S)  # scipy.linalg.inv, as filterpy: LAPACK getrf + getri, which numba calls too
    K = np.dot(PHT, SI)
    y = np.empty((3, 1))
    y[0, 0], y[1, 0], y[2, 0] = z[0] - x[0, 0], z[1] - x[1, 0], wrap_pi(z[2] - x[2, 0])
    x = x + np.dot(K, y)
    I_KH = _I6 - np.dot(K, H)
    P = np.dot(np.dot(I_KH, P), I_KH.T) + np.dot(np.dot(K, R), K.T)
    for r in range(6):
        s[X + r] = x[r, 0]
    for r in range(36):
        s[P_AT + r] = P[r // 6, r % 6]
    s[X + 2] = wrap_pi(s[X + 2])


P_AT, R_AT = P, R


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
