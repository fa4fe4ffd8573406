"""Outer loop: PD on Euler angles to body-rate setpoints.

    eta_dot_cmd = eta_dot_d + Kp e + Kd (eta_dot_d - eta_dot_meas),   e = eta_d - eta (yaw wrapped)
    w_d = W^-1(eta) eta_dot_cmd, each axis limited to +-rate_limit

Resolved open choice (derivative structure): the D term acts on the rate error against the reference's
analytic eta_dot_d, with eta_dot_meas = W(eta) w_meas from the gyro, so no noisy angle is differentiated;
eta_dot_d also enters as feed-forward, without which the sinusoids lag by more than 0.5 deg.

Resolved open choice (w_dot_d, `outer_loop.rate_sp_dot`): `analytic` gives the inner loop the body
angular acceleration of the reference itself, d/dt[W^-1(eta_d) eta_dot_d], computed exactly from the
reference's derivatives. That is the feed-forward of the desired motion, not the exact derivative of the
commanded w_d = W^-1(eta) eta_dot_cmd (which also moves with the estimated attitude and the PD terms);
the difference is of the order of the tracking error. `numeric` differences successive w_d, which carries
the gyro and estimate noise through 1/dt into the inner loop's feed-forward (the test suite shows the
yaw torque chattering).
"""

from __future__ import annotations

import math
from typing import Any

from sitl_iasmc.frames import Vec3, body_rates, euler_rates, wrap_pi
from sitl_iasmc.laws import law
from sitl_iasmc.params import OuterLoopParams, update_section
from sitl_iasmc.reference import AttitudeSetpoint


@law
def attitude_pd(
    euler: Vec3,
    rates_meas: Vec3,
    eta_d: Vec3,
    eta_dot_d: Vec3,
    kp: Vec3,
    kd: Vec3,
    feedforward: bool,
    rate_limit: float,
) -> tuple[Vec3, Vec3]:
    """(w_d, e): body-rate setpoints for the estimated attitude and the measured body rates, and the
    attitude error they answer."""
    phi, theta, psi = euler
    e = (eta_d[0] - phi, eta_d[1] - theta, wrap_pi(eta_d[2] - psi))
    dm = euler_rates(phi, theta, rates_meas[0], rates_meas[1], rates_meas[2])
    ff = eta_dot_d if feedforward else (0.0, 0.0, 0.0)
    c0 = ff[0] + kp[0] * e[0] + kd[0] * (eta_dot_d[0] - dm[0])
    c1 = ff[1] + kp[1] * e[1] + kd[1] * (eta_dot_d[1] - dm[1])
    c2 = ff[2] + kp[2] * e[2] + kd[2] * (eta_dot_d[2] - dm[2])
    w = body_rates(phi, theta, c0, c1, c2)
    lim = rate_limit
    return (max(-lim, min(lim, w[0])), max(-lim, min(lim, w[1])), max(-lim, min(lim, w[2]))), e


@law
def rate_sp_difference(rate_sp: Vec3, last: Vec3, dt: float) -> Vec3:
    return ((rate_sp[0] - last[0]) / dt, (rate_sp[1] - last[1]) / dt, (rate_sp[2] - last[2]) / dt)


class AttitudePD:
    section = "outer_loop"

    def __init__(self, gains: OuterLoopParams):
        self._gains = gains
        self.set_gains(gains)
        self.reset()

    @property
    def gains(self) -> OuterLoopParams:
        return self._gains

    def set_gains(self, gains: OuterLoopParams | None = None, **changes: Any) -> OuterLoopParams:
        """Replace the gains (a whole section, or some keys), validated like loaded parameters."""
        new = update_section(gains if gains is not None else self._gains, self.section, changes, "the outer_loop gains")
        self._gains = new
        self.kp, self.kd, self.feedforward = new.kp, new.kd, new.feedforward
        self.rate_limit = math.radians(new.rate_limit_deg_s)
        self.rate_sp_dot_mode = new.rate_sp_dot
        return new

    def reset(self) -> None:
        self._last_rate_sp: Vec3 | None = None
        self.error: Vec3 = (0.0, 0.0, 0.0)

    def update(self, euler: Vec3, rates_meas: Vec3, sp: AttitudeSetpoint, dt: float) -> tuple[Vec3, Vec3]:
        """(w_d, w_dot_d) for the estimated attitude and measured body rates."""
        rate_sp, self.error = attitude_pd(
            euler, rates_meas, sp.eta, sp.eta_dot, self.kp, self.kd, self.feedforward, self.rate_limit
        )
        if self.rate_sp_dot_mode == "analytic" or self._last_rate_sp is None or dt <= 0.0:
            rate_sp_dot = sp.rates_dot if self.feedforward else (0.0, 0.0, 0.0)
        else:
            rate_sp_dot = rate_sp_difference(rate_sp, self._last_rate_sp, dt)
        self._last_rate_sp = rate_sp
        return rate_sp, rate_sp_dot
