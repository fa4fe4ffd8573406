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

from sitl_iasmc.estimation.model import prediction
from sitl_iasmc.estimation.spec import Estimator
from sitl_iasmc.frames import wrap_pi
from sitl_iasmc.laws import law

X, P, INIT = 0, 6, 42
R, BIAS_VAR0, GYRO_SIGMA, WALK = 0, 3, 6, 9  # the constants


def _filter(params):
    # filterpy (with scipy.stats) takes about a second to import: only when a filter is made, so that a
    # command that lists the estimators (every command's start) does not pay for it
    from sitl_iasmc.estimation.ekf import AttitudeEKF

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
_HT = np.ascontiguousarray(_H.T)  # (H.T's values; numpy's dot copies a transposed operand the same way)
# the scratch: views of it stand for filterpy's intermediate arrays, so a step allocates nothing but inv's
F_AT, Q_AT, T_AT = 0, 36, 72  # predict
PHT_AT, S_AT, R3_AT, K_AT, Y_AT, KY_AT, KH_AT, IKH_AT, T1_AT, P1_AT, KR_AT, KRK_AT = (
    0,
    18,
    27,
    36,
    54,
    57,
    63,
    99,
    135,
    171,
    207,
    225,
)  # update (261 floats)


def ekf_predict(c, s, w, gyro, dt: float) -> None:
    """x = f(x); P = dot(F, P).dot(F.T) + Q, as filterpy's predict."""
    x_new, F_t, Q_t = prediction(
        (s[X], s[X + 1], s[X + 2], s[X + 3], s[X + 4], s[X + 5]),
        gyro,
        dt,
        (c[GYRO_SIGMA], c[GYRO_SIGMA + 1], c[GYRO_SIGMA + 2]),
        (c[WALK], c[WALK + 1], c[WALK + 2]),
    )
    F = w[F_AT : F_AT + 36].reshape((6, 6))
    Q = w[Q_AT : Q_AT + 36].reshape((6, 6))
    T = w[T_AT : T_AT + 36].reshape((6, 6))
    for r in range(6):
        s[X + r] = x_new[r]
        for col in range(6):
            F[r, col] = F_t[r][col]
            Q[r, col] = Q_t[r][col]
    P = s[P_AT : P_AT + 36].reshape((6, 6))
    np.dot(F, P, T)
    np.dot(T, F.T, P)
    for r in range(6):
        for col in range(6):
            P[r, col] = P[r, col] + Q[r, col]


def ekf_update(c, s, w, z) -> None:
    """filterpy's update: K = P H^T inv(H P H^T + R), x += K y (yaw residual wrapped), the Joseph form."""
    if s[INIT] == 0.0:
        ekf_reset(c, s, z)
        return
    P = s[P_AT : P_AT + 36].reshape((6, 6))
    R = w[R3_AT : R3_AT + 9].reshape((3, 3))
    for r in range(3):
        for col in range(3):
            R[r, col] = c[R_AT + r] if r == col else 0.0
    PHT = w[PHT_AT : PHT_AT + 18].reshape((6, 3))
    np.dot(P, _HT, PHT)
    S = w[S_AT : S_AT + 9].reshape((3, 3))
    np.dot(_H, PHT, S)
    for r in range(3):
        for col in range(3):
            S[r, col] = S[r, col] + R[r, col]
    SI = np.linalg.inv(S)  # scipy.linalg.inv, as filterpy: LAPACK getrf + getri, which numba calls too
    K = w[K_AT : K_AT + 18].reshape((6, 3))
    np.dot(PHT, SI, K)
    y = w[Y_AT : Y_AT + 3].reshape((3, 1))
    y[0, 0], y[1, 0], y[2, 0] = z[0] - s[X], z[1] - s[X + 1], wrap_pi(z[2] - s[X + 2])
    Ky = w[KY_AT : KY_AT + 6].reshape((6, 1))
    np.dot(K, y, Ky)
    for r in range(6):
        s[X + r] = s[X + r] + Ky[r, 0]
    KH = w[KH_AT : KH_AT + 36].reshape((6, 6))
    np.dot(K, _H, KH)
    IKH = w[IKH_AT : IKH_AT + 36].reshape((6, 6))
    for r in range(6):
        for col in range(6):
            IKH[r, col] = (1.0 if r == col else 0.0) - KH[r, col]
    T1 = w[T1_AT : T1_AT + 36].reshape((6, 6))
    P1 = w[P1_AT : P1_AT + 36].reshape((6, 6))
    np.dot(IKH, P, T1)
    np.dot(T1, IKH.T, P1)
    KR = w[KR_AT : KR_AT + 18].reshape((6, 3))
    KRK = w[KRK_AT : KRK_AT + 36].reshape((6, 6))
    np.dot(K, R, KR)
    np.dot(KR, K.T, KRK)
    for r in range(6):
        for col in range(6):
            P[r, col] = P1[r, col] + KRK[r, col]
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
