"""A PX4-style rate PID (mc_rate_control's RateControl), the second baseline:

    torque = J (P e + I + D d(-w_f)/dt),   e = w_d - w
P on the rate error; I integrated with a clamp and frozen while the output saturates in the error's
direction (the loop's own limit, or the allocator's); D on the low-pass-filtered measured rate (not on
the error, so setpoint steps do not kick). Gains are in angular-acceleration units and multiplied by J,
so one set suits any airframe.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sitl_iasmc.control.rate import Vec3, clamp, winding_up
from sitl_iasmc.control.spec import Controller, gain
from sitl_iasmc.laws import law


@dataclass(frozen=True)
class PidParams:
    """PX4-style rate loop; gains in angular-acceleration units (multiplied by J to give N m)."""

    kp_per_s: Vec3 = gain(
        (30.0, 30.0, 20.0),
        unit="1/s",
        check="nonneg",
        doc="rate P",
        param=("PID_P", 0.0, 1000.0),
        tune=("P", 0.5, 500.0),
    )
    ki_per_s2: Vec3 = gain(
        (60.0, 60.0, 40.0),
        unit="1/s^2",
        check="nonneg",
        doc="rate I",
        param=("PID_I", 0.0, 10000.0),
        tune=("I", 0.0, 5000.0, "log0", 1.0),
    )
    kd: Vec3 = gain(
        (0.3, 0.3, 0.0),
        unit="1",
        check="nonneg",
        doc="rate D, on the filtered measured rate (rad/s^2 of command per rad/s^2 of rate change)",
        param=("PID_D", 0.0, 10.0),
        tune=("D", 0.0, 3.0, "log0", 1e-3),
    )
    integrator_limit_rad_s2: Vec3 = gain(
        (40.0, 40.0, 30.0), unit="rad/s^2", check="nonneg", doc="clamp of the integral term"
    )
    d_cutoff_hz: float = gain(
        30.0,
        unit="Hz",
        check="positive",
        doc="low-pass cutoff of the D term's measured rate",
        tune=("D_cutoff", 2.0, 100.0),
    )


@law
def rate_filter_alpha(dt: float, cutoff_hz: float) -> float:
    """First-order low-pass coefficient for the D term's measured rate."""
    return dt / (dt + 1.0 / (2.0 * math.pi * cutoff_hz)) if dt > 0.0 else 1.0


@law
def low_pass(filtered: float, value: float, alpha: float) -> float:
    return filtered + alpha * (value - filtered)


@law
def pid_channel(
    e: float,
    rate_f_prev: float,
    rate_f: float,
    integral: float,
    kp: float,
    ki: float,
    kd: float,
    integral_limit: float,
    inertia: float,
    limit: float,
    dt: float,
    saturation: float,
) -> tuple[float, float, bool]:
    """One channel: (torque, integral, saturated)."""
    d_rate = (rate_f - rate_f_prev) / dt if dt > 0.0 else 0.0
    accel = kp * e + integral - kd * d_rate
    u = inertia * accel
    torque = clamp(u, limit)
    saturated = torque != u
    if not winding_up(saturated, e, u, saturation):
        integral = clamp(integral + ki * e * dt, integral_limit)
    return torque, integral, saturated


KP, KI, KD, ILIM, CUTOFF = 0, 3, 6, 9, 12  # the constants
INTEGRAL, RATE_F, STARTED = 0, 3, 6  # the state: integral, filtered rate, filter started


def constants(g: PidParams, inertia: Vec3) -> list[float]:  # noqa: ARG001 - J comes with each step
    return [*g.kp_per_s, *g.ki_per_s2, *g.kd, *g.integrator_limit_rad_s2, g.d_cutoff_hz]


def initial(g: PidParams) -> list[float]:  # noqa: ARG001
    return [0.0] * 7


@law
def pid_axis(
    c, s, j: int, e: float, prev: float, filtered: float, inertia: float, limit: float, dt: float, saturation: float
) -> tuple[float, bool]:
    torque, integral, saturated = pid_channel(
        e, prev, filtered, s[INTEGRAL + j], c[KP + j], c[KI + j], c[KD + j], c[ILIM + j], inertia, limit, dt, saturation
    )
    s[INTEGRAL + j] = integral
    return torque, saturated


@law
def pid_step(
    c,
    s,
    rate: Vec3,
    rate_sp: Vec3,
    rate_sp_dot: Vec3,  # noqa: ARG001 - the PID has no feed-forward
    inertia: Vec3,
    limit: Vec3,
    dt: float,
    saturation: Vec3,
) -> tuple[Vec3, Vec3, tuple[bool, bool, bool]]:
    alpha = rate_filter_alpha(dt, c[CUTOFF])
    if s[STARTED] == 0.0:  # the filter starts at the first measured rate
        s[RATE_F], s[RATE_F + 1], s[RATE_F + 2] = rate[0], rate[1], rate[2]
        s[STARTED] = 1.0
    p0, p1, p2 = s[RATE_F], s[RATE_F + 1], s[RATE_F + 2]
    f0, f1, f2 = low_pass(p0, rate[0], alpha), low_pass(p1, rate[1], alpha), low_pass(p2, rate[2], alpha)
    s[RATE_F], s[RATE_F + 1], s[RATE_F + 2] = f0, f1, f2
    e0, e1, e2 = rate_sp[0] - rate[0], rate_sp[1] - rate[1], rate_sp[2] - rate[2]
    t0, x0 = pid_axis(c, s, 0, e0, p0, f0, inertia[0], limit[0], dt, saturation[0])
    t1, x1 = pid_axis(c, s, 1, e1, p1, f1, inertia[1], limit[1], dt, saturation[1])
    t2, x2 = pid_axis(c, s, 2, e2, p2, f2, inertia[2], limit[2], dt, saturation[2])
    return (t0, t1, t2), (e0, e1, e2), (x0, x1, x2)


SPEC = CONTROLLER = Controller(
    name="pid",
    params=PidParams,
    state=(("integral", 3), ("rate_filtered", 3), ("started", 1)),
    constants=constants,
    initial=initial,
    step=pid_step,
    summary="a PX4-style rate PID (mc_rate_control), the second baseline",
    sliding="the rate error w_d - w (rad/s): a PID has no sliding surface",
)
