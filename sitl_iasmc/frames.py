"""Attitude conventions: world NED, body FRD, Euler ZYX (yaw, pitch, roll) as in MAVLink's ATTITUDE.

Everything here works on plain float tuples: these run in the inner loop hundreds of thousands of times,
where a 3-element numpy call costs more than the arithmetic. Each is a law (sitl_iasmc/laws.py), compiled
for the fleet engine too. R maps body to world: v_ned = R v_frd.
"""

from __future__ import annotations

import math

from sitl_iasmc.laws import law

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]  # (w, x, y, z), body -> NED
Mat3 = tuple[float, float, float, float, float, float, float, float, float]  # row-major

_TWO_PI = 2.0 * math.pi


@law
def wrap_pi(angle: float) -> float:
    """Wrap an angle to [-pi, pi)."""
    return (angle + math.pi) % _TWO_PI - math.pi


@law
def euler_to_matrix(phi: float, theta: float, psi: float) -> Mat3:
    """R = Rz(psi) Ry(theta) Rx(phi), row-major."""
    sf, cf = math.sin(phi), math.cos(phi)
    st, ct = math.sin(theta), math.cos(theta)
    sp, cp = math.sin(psi), math.cos(psi)
    return (
        ct * cp,
        sf * st * cp - cf * sp,
        cf * st * cp + sf * sp,
        ct * sp,
        sf * st * sp + cf * cp,
        cf * st * sp - sf * cp,
        -st,
        sf * ct,
        cf * ct,
    )


@law
def euler_to_quat(phi: float, theta: float, psi: float) -> Quat:
    cf, sf = math.cos(phi / 2), math.sin(phi / 2)
    ct, st = math.cos(theta / 2), math.sin(theta / 2)
    cp, sp = math.cos(psi / 2), math.sin(psi / 2)
    return (
        cf * ct * cp + sf * st * sp,
        sf * ct * cp - cf * st * sp,
        cf * st * cp + sf * ct * sp,
        cf * ct * sp - sf * st * cp,
    )


@law
def quat_to_euler(q: Quat) -> Vec3:
    w, x, y, z = q
    phi = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    sin_theta = 2.0 * (w * y - z * x)
    theta = math.asin(1.0 if sin_theta > 1.0 else -1.0 if sin_theta < -1.0 else sin_theta)
    psi = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return (phi, theta, psi)


@law
def quat_to_matrix(q: Quat) -> Mat3:
    w, x, y, z = q
    return (
        1 - 2 * (y * y + z * z),
        2 * (x * y - w * z),
        2 * (x * z + w * y),
        2 * (x * y + w * z),
        1 - 2 * (x * x + z * z),
        2 * (y * z - w * x),
        2 * (x * z - w * y),
        2 * (y * z + w * x),
        1 - 2 * (x * x + y * y),
    )


@law
def euler_rates(phi: float, theta: float, p: float, q: float, r: float) -> Vec3:
    """eta_dot = W(phi, theta) omega: body rates to Euler-angle rates (singular at theta = +-90 deg)."""
    sf, cf = math.sin(phi), math.cos(phi)
    ct = math.cos(theta)
    tt = math.tan(theta)
    return (p + (sf * q + cf * r) * tt, cf * q - sf * r, (sf * q + cf * r) / ct)


@law
def body_rates(phi: float, theta: float, dphi: float, dtheta: float, dpsi: float) -> Vec3:
    """omega = W^-1(phi, theta) eta_dot (the paper's T, eq. 16)."""
    sf, cf = math.sin(phi), math.cos(phi)
    st, ct = math.sin(theta), math.cos(theta)
    return (dphi - st * dpsi, cf * dtheta + sf * ct * dpsi, -sf * dtheta + cf * ct * dpsi)


@law
def body_rates_dot(eta: Vec3, eta_dot: Vec3, eta_ddot: Vec3) -> Vec3:
    """d/dt [W^-1(eta) eta_dot]: the body angular acceleration of a given Euler-angle motion."""
    phi, theta, _ = eta
    dphi, dtheta, dpsi = eta_dot
    ddphi, ddtheta, ddpsi = eta_ddot
    sf, cf = math.sin(phi), math.cos(phi)
    st, ct = math.sin(theta), math.cos(theta)
    p_dot = ddphi - ct * dtheta * dpsi - st * ddpsi
    q_dot = -sf * dphi * dtheta + cf * ddtheta + cf * ct * dphi * dpsi - sf * st * dtheta * dpsi + sf * ct * ddpsi
    r_dot = -cf * dphi * dtheta - sf * ddtheta - sf * ct * dphi * dpsi - cf * st * dtheta * dpsi + cf * ct * ddpsi
    return (p_dot, q_dot, r_dot)
