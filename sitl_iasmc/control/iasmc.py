"""Improved Adaptive Sliding Mode Control on body rates (the paper's inner loop), per channel i:

    e_i = w_d,i - w_i
    s_i = e_i + lambda_i * integral(e_i)                            (integral surface)
    U_i = J_i (w_dot_d,i + lambda_i e_i) - gyro_i + J_i k_i sat(s_i / phi_i)
    k_dot_i = gamma_i |s_i| - rho_i k_i,  k_i kept in [0, k_max,i]
    U_i limited to +-torque_limit_i

The first two terms are the equivalent control (eqs. 30-32 with the rate as the sliding variable, so
s_dot = 0 on the surface); the third is the adaptive switching term (eq. 33) with the boundary layer.

Deviation from the paper (a misprint): eq. 33 prints U_eq - k sat(s/phi) with e = x_d - x; with that sign
the switching term pushes the error away from the surface (s_dot = -k sat(s/phi) needs +J k sat with
e = w_d - w, since w_dot enters s_dot with a minus). The code uses + J k sat, which makes V = s^2/2
decrease outside the boundary layer (a closed-loop test checks it).

Anti-windup and adaptation (ours; the paper is silent): while the torque limit or the allocator holds an
axis and its error pushes further that way, the integral and the gain k of that axis are held. Growing
k against a limit would only wind it up.

Resolved open choices (the paper leaves them open; docs/architecture.md lists them all):
- Surface: `integral` (above) by default. The paper's s = e_dot + lambda e would need the angular
  acceleration, which no sensor gives; s = e + lambda int(e) has the same dynamics one derivative up and
  rejects a constant disturbance torque with zero steady error. `proportional` (s = e, U = J (w_dot_d +
  lambda e) - gyro + J k sat(s/phi)) leaves a steady error of tau_dist / (J lambda); a test shows it.
- Unit of k: `rad_s2` by default, k is an angular acceleration and the switching torque is J k sat(.).
  The discrete loop gain of the boundary layer is then h k / phi = 0.005 * 2 / 0.03 = 0.33 < 2 at
  200 Hz. Taken literally in N m (`nm`), the gain is h k / (phi J) = 0.005 * 0.2 / (0.03 * 0.008) ~ 4 > 2
  already at k(0): the discrete loop overshoots the boundary layer every step and chatters between
  the torque limits; a test measures it.
- Initial state: integral 0, k = k_init.
"""

from __future__ import annotations

from sitl_iasmc.control.rate import RateLoop, RateStatus, Vec3, clamp, gyroscopic, winding_up
from sitl_iasmc.laws import law


@law
def sliding_mode_channel(
    e: float,
    rate_sp_dot: float,
    gyro: float,
    integral: float,
    k: float,
    lam: float,
    inertia: float,
    k_scale: float,
    boundary: float,
    limit: float,
    dt: float,
    integral_surface: bool,
    saturation: float,
) -> tuple[float, float, float, bool, bool]:
    """One channel of the sliding-mode rate loops: (torque, s, integral, saturated, held).

    Switching: k sat(s / boundary), or k sign(s) with boundary 0 (the classical SMC). `held`: the axis
    winds up against a limit (see `winding_up`), so its integral was kept and its gain must be."""
    candidate = integral + e * dt if integral_surface else 0.0
    s = e + lam * candidate
    if boundary > 0.0:
        x = s / boundary
        switch = k * (-1.0 if x < -1.0 else 1.0 if x > 1.0 else x)
    else:
        switch = k * (1.0 if s > 0.0 else -1.0 if s < 0.0 else 0.0)
    u = inertia * (rate_sp_dot + lam * e) - gyro + k_scale * switch
    torque = clamp(u, limit)
    saturated = torque != u
    held = winding_up(saturated, e, u, saturation)
    return torque, s, integral if held else candidate, saturated, held


@law
def adapt_gain(k: float, s: float, gamma: float, rho: float, k_max: float, dt: float, held: bool) -> float:
    """k_dot = gamma |s| - rho k (explicit Euler), projected onto [0, k_max]; held while winding up."""
    if held:
        return k
    k = k + dt * (gamma * abs(s) - rho * k)
    return 0.0 if k < 0.0 else k_max if k > k_max else k


class IASMC(RateLoop):
    section = "iasmc"

    def _derive(self) -> None:
        g = self.gains
        self.integral_surface = g.surface != "proportional"
        # The switching torque per unit of k: J for k in rad/s^2, 1 for k in N m.
        self.k_scale = self.inertia if g.k_unit == "rad_s2" else (1.0, 1.0, 1.0)
        if hasattr(self, "k"):  # a lowered k_max takes effect at once
            self.k = [min(k, km) for k, km in zip(self.k, g.k_max)]

    def reset(self) -> None:
        super().reset()
        self.error_integral = [0.0, 0.0, 0.0]
        self.k = list(self.gains.k_init)
        self._status = RateStatus((0.0, 0.0, 0.0), tuple(self.k), (0.0, 0.0, 0.0), (False, False, False))  # type: ignore[arg-type]

    def update(self, rate: Vec3, rate_sp: Vec3, rate_sp_dot: Vec3, dt: float) -> Vec3:
        g = self.gains
        gyro = gyroscopic(self.inertia, rate)
        torque, sliding, saturated = [0.0] * 3, [0.0] * 3, [False] * 3
        for i in range(3):
            tau, s, self.error_integral[i], saturated[i], held = sliding_mode_channel(
                rate_sp[i] - rate[i],
                rate_sp_dot[i],
                gyro[i],
                self.error_integral[i],
                self.k[i],
                g.lambda_per_s[i],
                self.inertia[i],
                self.k_scale[i],
                g.boundary_rad_s[i],
                self.limit[i],
                dt,
                self.integral_surface,
                self.saturation[i],
            )
            self.k[i] = adapt_gain(self.k[i], s, g.gamma[i], g.rho[i], g.k_max[i], dt, held)
            torque[i], sliding[i] = tau, s
        self._status = RateStatus(tuple(sliding), tuple(self.k), tuple(torque), tuple(saturated))  # type: ignore[arg-type]
        return tuple(torque)  # type: ignore[return-value]
