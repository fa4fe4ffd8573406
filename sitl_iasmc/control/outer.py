"""Outer loop: PD on Euler angles to body-rate setpoints (DESIGN.md section 5).

    eta_dot_cmd = eta_dot_d + Kp e + Kd (eta_dot_d - eta_dot_meas),   e = eta_d - eta (yaw wrapped)
    w_d = W^-1(eta) eta_dot_cmd, each axis limited to +-rate_limit

Resolved open choice (derivative structure): the D term acts on the rate error against the reference's
analytic eta_dot_d, with eta_dot_meas = W(eta) w_meas from the gyro, so no noisy angle is differentiated;
eta_dot_d also enters as feed-forward, without which the sinusoids lag by more than 0.5 deg.

Resolved open choice (w_dot_d): `analytic` differentiates the reference, w_dot_d = d/dt[W^-1(eta_d)
eta_dot_d], exactly; `numeric` differences successive w_d, which carries the gyro and estimate noise
through 1/dt into the inner loop's feed-forward (the test suite shows the yaw torque chattering).
"""

from __future__ import annotations

import math

from sitl_iasmc.frames import Vec3, body_rates, euler_rates, wrap_pi
from sitl_iasmc.params import OuterLoopParams
from sitl_iasmc.reference import AttitudeSetpoint


class AttitudePD:
    def __init__(self, params: OuterLoopParams, rate_sp_dot: str = "analytic"):
        self.kp, self.kd = params.kp, params.kd
        self.feedforward = params.feedforward
        self.rate_limit = math.radians(params.rate_limit_deg_s)
        self.rate_sp_dot_mode = rate_sp_dot
        self.reset()

    def reset(self) -> None:
        self._last_rate_sp: Vec3 | None = None
        self.error: Vec3 = (0.0, 0.0, 0.0)

    def update(self, euler: Vec3, rates_meas: Vec3, sp: AttitudeSetpoint, dt: float) -> tuple[Vec3, Vec3]:
        """(w_d, w_dot_d) for the estimated attitude and measured body rates."""
        phi, theta, psi = euler
        e = (sp.eta[0] - phi, sp.eta[1] - theta, wrap_pi(sp.eta[2] - psi))
        eta_dot_meas = euler_rates(phi, theta, *rates_meas)
        ff = sp.eta_dot if self.feedforward else (0.0, 0.0, 0.0)
        cmd = tuple(
            f + kp * ei + kd * (dd - dm)
            for f, kp, kd, ei, dd, dm in zip(ff, self.kp, self.kd, e, sp.eta_dot, eta_dot_meas)
        )
        lim = self.rate_limit
        rate_sp = tuple(max(-lim, min(lim, w)) for w in body_rates(phi, theta, *cmd))
        if self.rate_sp_dot_mode == "analytic" or self._last_rate_sp is None or dt <= 0.0:
            rate_sp_dot = sp.rates_dot if self.feedforward else (0.0, 0.0, 0.0)
        else:
            rate_sp_dot = tuple((a - b) / dt for a, b in zip(rate_sp, self._last_rate_sp))
        self._last_rate_sp = rate_sp  # type: ignore[assignment]
        self.error = e
        return rate_sp, rate_sp_dot  # type: ignore[return-value]
