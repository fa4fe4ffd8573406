"""A PX4-style rate PID (mc_rate_control's RateControl), the second baseline:

    torque = J (P e + I + D d(-w_f)/dt),   e = w_d - w
P on the rate error; I integrated with a clamp and frozen while the output saturates in the error's
direction (the loop's own limit, or the allocator's); D on the low-pass-filtered measured rate (not on
the error, so setpoint steps do not kick). Gains are in angular-acceleration units and multiplied by J,
so one set suits any airframe.
"""

from __future__ import annotations

import math

from sitl_iasmc.control.rate import RateLoop, RateStatus, Vec3, clamp, winding_up
from sitl_iasmc.laws import law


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


class RatePID(RateLoop):
    section = "pid"

    def reset(self) -> None:
        super().reset()
        self.integral = [0.0, 0.0, 0.0]
        self._rate_f: list[float] | None = None
        self._status = RateStatus((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (False, False, False))

    def update(self, rate: Vec3, rate_sp: Vec3, rate_sp_dot: Vec3, dt: float) -> Vec3:  # noqa: ARG002
        g = self.gains
        alpha = rate_filter_alpha(dt, g.d_cutoff_hz)
        prev = self._rate_f if self._rate_f is not None else list(rate)
        filtered = [
            low_pass(prev[0], rate[0], alpha),
            low_pass(prev[1], rate[1], alpha),
            low_pass(prev[2], rate[2], alpha),
        ]
        self._rate_f = filtered
        torque, errors, saturated = [0.0] * 3, [0.0] * 3, [False] * 3
        for i in range(3):
            e = rate_sp[i] - rate[i]
            torque[i], self.integral[i], saturated[i] = pid_channel(
                e,
                prev[i],
                filtered[i],
                self.integral[i],
                g.kp_per_s[i],
                g.ki_per_s2[i],
                g.kd[i],
                g.integrator_limit_rad_s2[i],
                self.inertia[i],
                self.limit[i],
                dt,
                self.saturation[i],
            )
            errors[i] = e
        self._status = RateStatus(tuple(errors), (0.0, 0.0, 0.0), tuple(torque), tuple(saturated))  # type: ignore[arg-type]
        return tuple(torque)  # type: ignore[return-value]
