"""Rigid-body quadrotor dynamics in NED/FRD (docs/architecture.md, section 4), fixed-step RK4.

    m v_dot = m g e3 - R [0, 0, U1]^T - c v          (translation, world NED)
    J w_dot + w x (J w) = M + tau_dist                (rotation, body FRD, J diagonal)
    q_dot = 1/2 q (x) [0, w]                          (attitude, unit quaternion body -> NED)

The state is a flat tuple of 13 floats (position 3, velocity 3, quaternion 4, body rates 3) and the
arithmetic is written out on floats: at 1 kHz physics this is the simulator's hottest code, and
scalar Python is several times faster than numpy on 3-vectors.
"""

from __future__ import annotations

import math

from sitl_iasmc.frames import Vec3, quat_to_euler
from sitl_iasmc.laws import law
from sitl_iasmc.params import AirframeParams

State = tuple[float, ...]  # px py pz vx vy vz qw qx qy qz p q r


class RigidBodyPlant:
    def __init__(self, airframe: AirframeParams):
        self.mass_kg = airframe.mass_kg
        self.inertia = airframe.inertia_kg_m2
        self.gravity = airframe.gravity_m_s2
        self.drag = airframe.linear_drag_n_s_m

    def derivative(self, x: State, u1: float, mx: float, my: float, mz: float) -> State:
        """State derivative for thrust u1 (N) and total body torque (mx, my, mz) (N m)."""
        _, _, _, vx, vy, vz, qw, qx, qy, qz, p, q, r = x
        jx, jy, jz = self.inertia
        m, c = self.mass_kg, self.drag
        # Third column of R (body z axis in NED): thrust acts along -z_body.
        r13 = 2.0 * (qx * qz + qw * qy)
        r23 = 2.0 * (qy * qz - qw * qx)
        r33 = 1.0 - 2.0 * (qx * qx + qy * qy)
        a = u1 / m
        return (
            vx,
            vy,
            vz,
            -a * r13 - c * vx / m,
            -a * r23 - c * vy / m,
            self.gravity - a * r33 - c * vz / m,
            0.5 * (-qx * p - qy * q - qz * r),
            0.5 * (qw * p + qy * r - qz * q),
            0.5 * (qw * q + qz * p - qx * r),
            0.5 * (qw * r + qx * q - qy * p),
            (mx + (jy - jz) * q * r) / jx,
            (my + (jz - jx) * p * r) / jy,
            (mz + (jx - jy) * p * q) / jz,
        )

    def step(self, x: State, dt: float, u1: float, mx: float, my: float, mz: float) -> State:
        """One RK4 step with the inputs held (the law `rk4_step`)."""
        jx, jy, jz = self.inertia
        return rk4_step(x, dt, u1, mx, my, mz, jx, jy, jz, self.mass_kg, self.drag, self.gravity)

    # --- quantities for invariants and outputs ---------------------------------------------------

    @staticmethod
    def euler(x: State) -> Vec3:
        return quat_to_euler((x[6], x[7], x[8], x[9]))

    def rotational_energy(self, x: State) -> float:
        jx, jy, jz = self.inertia
        return 0.5 * (jx * x[10] ** 2 + jy * x[11] ** 2 + jz * x[12] ** 2)

    def angular_momentum_world(self, x: State) -> Vec3:
        """R J w: conserved without torque."""
        jx, jy, jz = self.inertia
        hb = (jx * x[10], jy * x[11], jz * x[12])
        qw, qx, qy, qz = x[6:10]
        rot = (
            (1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qw * qz), 2 * (qx * qz + qw * qy)),
            (2 * (qx * qy + qw * qz), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qw * qx)),
            (2 * (qx * qz - qw * qy), 2 * (qy * qz + qw * qx), 1 - 2 * (qx * qx + qy * qy)),
        )
        return tuple(sum(row[i] * hb[i] for i in range(3)) for row in rot)  # type: ignore[return-value]


@law
def rk4_step(
    x: State,
    dt: float,
    u1: float,
    mx: float,
    my: float,
    mz: float,
    jx: float,
    jy: float,
    jz: float,
    mass_kg: float,
    drag_n_s_m: float,
    g: float,
) -> State:
    """One RK4 step of `RigidBodyPlant.derivative` with thrust u1 and body torque (mx, my, mz) held; the
    quaternion is renormalised afterwards.

    The four stages are the derivative written out on local floats (a test checks that it equals
    textbook RK4 over `derivative` exactly): at 1 kHz this is the simulator's hottest code, and
    the unrolled form runs in about half the time of the loop over tuples.
    """
    px, py, pz, vx, vy, vz, qw, qx, qy, qz, p, q, r = x
    cx, cy, cz = (jy - jz) / jx, (jz - jx) / jy, (jx - jy) / jz
    ax, ay, az = mx / jx, my / jy, mz / jz
    a2 = 2.0 * u1 / mass_kg
    k = drag_n_s_m / mass_kg
    h = 0.5 * dt
    # stage 1
    dvx1 = -a2 * (qx * qz + qw * qy) - k * vx
    dvy1 = -a2 * (qy * qz - qw * qx) - k * vy
    dvz1 = g - 0.5 * a2 * (1.0 - 2.0 * (qx * qx + qy * qy)) - k * vz
    dqw1 = 0.5 * (-qx * p - qy * q - qz * r)
    dqx1 = 0.5 * (qw * p + qy * r - qz * q)
    dqy1 = 0.5 * (qw * q + qz * p - qx * r)
    dqz1 = 0.5 * (qw * r + qx * q - qy * p)
    dp1 = ax + cx * q * r
    dq1 = ay + cy * p * r
    dr1 = az + cz * p * q
    # stage 2 at x + h k1
    vx2 = vx + h * dvx1
    vy2 = vy + h * dvy1
    vz2 = vz + h * dvz1
    qw2 = qw + h * dqw1
    qx2 = qx + h * dqx1
    qy2 = qy + h * dqy1
    qz2 = qz + h * dqz1
    p2 = p + h * dp1
    q2 = q + h * dq1
    r2 = r + h * dr1
    dvx2 = -a2 * (qx2 * qz2 + qw2 * qy2) - k * vx2
    dvy2 = -a2 * (qy2 * qz2 - qw2 * qx2) - k * vy2
    dvz2 = g - 0.5 * a2 * (1.0 - 2.0 * (qx2 * qx2 + qy2 * qy2)) - k * vz2
    dqw2 = 0.5 * (-qx2 * p2 - qy2 * q2 - qz2 * r2)
    dqx2 = 0.5 * (qw2 * p2 + qy2 * r2 - qz2 * q2)
    dqy2 = 0.5 * (qw2 * q2 + qz2 * p2 - qx2 * r2)
    dqz2 = 0.5 * (qw2 * r2 + qx2 * q2 - qy2 * p2)
    dp2 = ax + cx * q2 * r2
    dq2 = ay + cy * p2 * r2
    dr2 = az + cz * p2 * q2
    # stage 3 at x + h k2
    vx3 = vx + h * dvx2
    vy3 = vy + h * dvy2
    vz3 = vz + h * dvz2
    qw3 = qw + h * dqw2
    qx3 = qx + h * dqx2
    qy3 = qy + h * dqy2
    qz3 = qz + h * dqz2
    p3 = p + h * dp2
    q3 = q + h * dq2
    r3 = r + h * dr2
    dvx3 = -a2 * (qx3 * qz3 + qw3 * qy3) - k * vx3
    dvy3 = -a2 * (qy3 * qz3 - qw3 * qx3) - k * vy3
    dvz3 = g - 0.5 * a2 * (1.0 - 2.0 * (qx3 * qx3 + qy3 * qy3)) - k * vz3
    dqw3 = 0.5 * (-qx3 * p3 - qy3 * q3 - qz3 * r3)
    dqx3 = 0.5 * (qw3 * p3 + qy3 * r3 - qz3 * q3)
    dqy3 = 0.5 * (qw3 * q3 + qz3 * p3 - qx3 * r3)
    dqz3 = 0.5 * (qw3 * r3 + qx3 * q3 - qy3 * p3)
    dp3 = ax + cx * q3 * r3
    dq3 = ay + cy * p3 * r3
    dr3 = az + cz * p3 * q3
    # stage 4 at x + dt k3
    vx4 = vx + dt * dvx3
    vy4 = vy + dt * dvy3
    vz4 = vz + dt * dvz3
    qw4 = qw + dt * dqw3
    qx4 = qx + dt * dqx3
    qy4 = qy + dt * dqy3
    qz4 = qz + dt * dqz3
    p4 = p + dt * dp3
    q4 = q + dt * dq3
    r4 = r + dt * dr3
    dvx4 = -a2 * (qx4 * qz4 + qw4 * qy4) - k * vx4
    dvy4 = -a2 * (qy4 * qz4 - qw4 * qx4) - k * vy4
    dvz4 = g - 0.5 * a2 * (1.0 - 2.0 * (qx4 * qx4 + qy4 * qy4)) - k * vz4
    dqw4 = 0.5 * (-qx4 * p4 - qy4 * q4 - qz4 * r4)
    dqx4 = 0.5 * (qw4 * p4 + qy4 * r4 - qz4 * q4)
    dqy4 = 0.5 * (qw4 * q4 + qz4 * p4 - qx4 * r4)
    dqz4 = 0.5 * (qw4 * r4 + qx4 * q4 - qy4 * p4)
    dp4 = ax + cx * q4 * r4
    dq4 = ay + cy * p4 * r4
    dr4 = az + cz * p4 * q4
    w = dt / 6.0
    qw = qw + w * (dqw1 + 2.0 * (dqw2 + dqw3) + dqw4)
    qx = qx + w * (dqx1 + 2.0 * (dqx2 + dqx3) + dqx4)
    qy = qy + w * (dqy1 + 2.0 * (dqy2 + dqy3) + dqy4)
    qz = qz + w * (dqz1 + 2.0 * (dqz2 + dqz3) + dqz4)
    n = 1.0 / math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
    return (
        px + w * (vx + 2.0 * (vx2 + vx3) + vx4),
        py + w * (vy + 2.0 * (vy2 + vy3) + vy4),
        pz + w * (vz + 2.0 * (vz2 + vz3) + vz4),
        vx + w * (dvx1 + 2.0 * (dvx2 + dvx3) + dvx4),
        vy + w * (dvy1 + 2.0 * (dvy2 + dvy3) + dvy4),
        vz + w * (dvz1 + 2.0 * (dvz2 + dvz3) + dvz4),
        qw * n,
        qx * n,
        qy * n,
        qz * n,
        p + w * (dp1 + 2.0 * (dp2 + dp3) + dp4),
        q + w * (dq1 + 2.0 * (dq2 + dq3) + dq4),
        r + w * (dr1 + 2.0 * (dr2 + dr3) + dr4),
    )
