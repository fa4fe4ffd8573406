"""A PX4-style rate PID (mc_rate_control's RateControl), the second baseline:

    torque = J (P e + I + D d(-w_f)/dt),   e = w_d - w
P on the rate error; I integrated with a clamp and frozen while the output saturates in the error's
direction; D on the low-pass-filtered measured rate (not on the error, so setpoint steps do not kick).
Gains are in angular-acceleration units and multiplied by J, so one set suits any airframe.
"""

from __future__ import annotations

import math

from sitl_iasmc.control.rate import RateStatus, Vec3, clamp
from sitl_iasmc.params import PidParams


class RatePID:
    def __init__(self, params: PidParams, inertia_kg_m2: Vec3, torque_limit_nm: Vec3):
        self.params = params
        self.inertia = inertia_kg_m2
        self.limit = torque_limit_nm
        self.reset()

    def reset(self) -> None:
        self.integral = [0.0, 0.0, 0.0]
        self._rate_f: list[float] | None = None
        self._status = RateStatus((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (False, False, False))

    def update(self, rate: Vec3, rate_sp: Vec3, rate_sp_dot: Vec3, dt: float) -> Vec3:  # noqa: ARG002
        p = self.params
        # First-order low-pass on the measured rate for the D term.
        alpha = dt / (dt + 1.0 / (2.0 * math.pi * p.d_cutoff_hz)) if dt > 0.0 else 1.0
        prev = self._rate_f if self._rate_f is not None else list(rate)
        filtered = [f + alpha * (r - f) for f, r in zip(prev, rate)]
        self._rate_f = filtered
        torque, errors, saturated = [0.0] * 3, [0.0] * 3, [False] * 3
        for i in range(3):
            e = rate_sp[i] - rate[i]
            d_rate = (filtered[i] - prev[i]) / dt if dt > 0.0 else 0.0
            accel = p.kp_per_s[i] * e + self.integral[i] - p.kd[i] * d_rate
            u = self.inertia[i] * accel
            limited = clamp(u, self.limit[i])
            saturated[i] = limited != u
            if not (saturated[i] and e * u > 0.0):
                lim = p.integrator_limit_rad_s2[i]
                self.integral[i] = clamp(self.integral[i] + p.ki_per_s2[i] * e * dt, lim)
            torque[i], errors[i] = limited, e
        self._status = RateStatus(tuple(errors), (0.0, 0.0, 0.0), tuple(torque), tuple(saturated))  # type: ignore[arg-type]
        return tuple(torque)  # type: ignore[return-value]

    def status(self) -> RateStatus:
        return self._status
