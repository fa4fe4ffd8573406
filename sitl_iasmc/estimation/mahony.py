"""Mahony's explicit complementary filter on SO(3), with gyro bias (`--estimator mahony`).

R. Mahony, T. Hamel, J.-M. Pflimlin, "Nonlinear complementary filters on the special orthogonal group",
IEEE Trans. Automatic Control 53(5), 2008 (the explicit complementary filter, section V); PX4's
attitude_estimator_q is of this family. Here the attitude measurement is the vehicle's Euler angles (the
ATTITUDE sensor), so the correction is the rotation from the estimate to the measurement:

    q_e = q^* (x) q_m,  w_mes = 2 vec(q_e) sign(q_e,w)         (body axes, rad)
    between measurements:  q <- q (x) exp((w_gyro - b) dt / 2)
    at a measurement:      q <- q (x) exp(k_p T w_mes / 2),   b <- b - k_i T w_mes

T is the measurement period: the correction of the continuous filter, k_p w_mes and -k_i w_mes, held over
the period until the next one. The first measurement sets q, with zero bias.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sitl_iasmc.control.spec import gain
from sitl_iasmc.estimation.spec import Estimator
from sitl_iasmc.frames import euler_to_quat, quat_to_euler
from sitl_iasmc.laws import law


@dataclass(frozen=True)
class MahonyParams:
    """[mahony]: the complementary filter's gains."""

    k_p_per_s: float = gain(
        2.0, unit="1/s", check="positive", doc="attitude correction gain: how fast the estimate follows the measurement"
    )
    k_i_per_s2: float = gain(
        0.3, unit="1/s^2", check="nonneg", doc="bias gain: how fast the bias estimate integrates the correction"
    )
    bias_max_rad_s: float = gain(0.1, unit="rad/s", check="positive", doc="bound of the bias estimate")


KP, KI, PERIOD, BIAS_MAX = 0, 1, 2, 3  # constants
Q, B, INIT = 0, 4, 7  # state: quaternion (w, x, y, z), bias, initialised


def constants(params) -> list[float]:
    m = params.mahony
    return [m.k_p_per_s, m.k_i_per_s2, 1.0 / params.sensors.attitude_rate_hz, m.bias_max_rad_s]


def initial(params) -> list[float]:  # noqa: ARG001
    return [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]


@law
def rotate_by(s, vx: float, vy: float, vz: float) -> None:
    """q <- q (x) exp(v / 2): the rotation vector v (body axes), normalised after."""
    angle = math.sqrt(vx * vx + vy * vy + vz * vz)
    half = 0.5 * angle
    k = math.sin(half) / angle if angle > 1e-12 else 0.5
    dw, dx, dy, dz = math.cos(half), k * vx, k * vy, k * vz
    w, x, y, z = s[Q], s[Q + 1], s[Q + 2], s[Q + 3]
    nw = w * dw - x * dx - y * dy - z * dz
    nx = w * dx + x * dw + y * dz - z * dy
    ny = w * dy - x * dz + y * dw + z * dx
    nz = w * dz + x * dy - y * dx + z * dw
    n = math.sqrt(nw * nw + nx * nx + ny * ny + nz * nz)
    s[Q], s[Q + 1], s[Q + 2], s[Q + 3] = nw / n, nx / n, ny / n, nz / n


@law
def mahony_predict(c, s, w, gyro, dt: float) -> None:  # noqa: ARG001
    rotate_by(s, (gyro[0] - s[B]) * dt, (gyro[1] - s[B + 1]) * dt, (gyro[2] - s[B + 2]) * dt)


@law
def mahony_update(c, s, w, euler) -> None:  # noqa: ARG001
    m = euler_to_quat(euler[0], euler[1], euler[2])
    if s[INIT] == 0.0:
        s[Q], s[Q + 1], s[Q + 2], s[Q + 3] = m[0], m[1], m[2], m[3]
        s[INIT] = 1.0
        return
    w0, x0, y0, z0 = s[Q], -s[Q + 1], -s[Q + 2], -s[Q + 3]  # q^*, then q_e = q^* (x) q_m
    ew = w0 * m[0] - x0 * m[1] - y0 * m[2] - z0 * m[3]
    ex = w0 * m[1] + x0 * m[0] + y0 * m[3] - z0 * m[2]
    ey = w0 * m[2] - x0 * m[3] + y0 * m[0] + z0 * m[1]
    ez = w0 * m[3] + x0 * m[2] - y0 * m[1] + z0 * m[0]
    sign = 1.0 if ew >= 0.0 else -1.0  # the shorter way round
    mx, my, mz = 2.0 * sign * ex, 2.0 * sign * ey, 2.0 * sign * ez
    g = c[KP] * c[PERIOD]
    rotate_by(s, g * mx, g * my, g * mz)
    h, top = c[KI] * c[PERIOD], c[BIAS_MAX]
    for j in range(3):
        b = s[B + j] - h * (mx if j == 0 else my if j == 1 else mz)
        s[B + j] = -top if b < -top else top if b > top else b


@law
def mahony_output(c, s):  # noqa: ARG001
    return quat_to_euler((s[Q], s[Q + 1], s[Q + 2], s[Q + 3])), (s[B], s[B + 1], s[B + 2])


SPEC = Estimator(
    name="mahony",
    state=(("q", 4), ("bias", 3), ("initialised", 1)),
    constants=constants,
    initial=initial,
    predict=mahony_predict,
    update=mahony_update,
    output=mahony_output,
    params=MahonyParams,
    section="mahony",
    summary="Mahony's explicit complementary filter on SO(3), with gyro bias (PX4's attitude_estimator_q family)",
)
