"""Improved Adaptive Sliding Mode Control on body rates (the paper's inner loop), per channel i:

    e_i = w_d,i - w_i
    s_i = e_i + lambda_i * integral(e_i)                            (integral surface)
    U_i = J_i (w_dot_d,i + lambda_i e_i) - gyro_i + J_i k_i sat(s_i / phi_i)
    k_dot_i = gamma_i |s_i| - rho_i k_i,  k_i kept in [0, k_max,i]
    U_i limited to +-torque_limit_i; the integral stops growing while that limit holds it (anti-windup)

The first two terms are the equivalent control (eqs. 30-32 with the rate as the sliding variable, so
s_dot = 0 on the surface); the third is the adaptive switching term (eq. 33) with the boundary layer.

Resolved open choices (DESIGN.md section 5):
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

from sitl_iasmc.control.rate import RateStatus, Vec3, clamp, gyroscopic
from sitl_iasmc.params import IasmcParams


class IASMC:
    def __init__(self, params: IasmcParams, inertia_kg_m2: Vec3, torque_limit_nm: Vec3):
        self.params = params
        self.inertia = inertia_kg_m2
        self.limit = torque_limit_nm
        self.integral = params.surface != "proportional"
        # The switching torque per unit of k: J for k in rad/s^2, 1 for k in N m.
        self.k_scale = inertia_kg_m2 if params.k_unit == "rad_s2" else (1.0, 1.0, 1.0)
        self.reset()

    def reset(self) -> None:
        self.error_integral = [0.0, 0.0, 0.0]
        self.k = list(self.params.k_init)
        self._status = RateStatus((0.0, 0.0, 0.0), tuple(self.k), (0.0, 0.0, 0.0), (False, False, False))  # type: ignore[arg-type]

    def update(self, rate: Vec3, rate_sp: Vec3, rate_sp_dot: Vec3, dt: float) -> Vec3:
        p = self.params
        gyro = gyroscopic(self.inertia, rate)
        torque, sliding, saturated = [0.0] * 3, [0.0] * 3, [False] * 3
        for i in range(3):
            e = rate_sp[i] - rate[i]
            lam, J = p.lambda_per_s[i], self.inertia[i]
            integral = self.error_integral[i] + e * dt if self.integral else 0.0
            s = e + lam * integral
            u = J * (rate_sp_dot[i] + lam * e) - gyro[i] + self.k_scale[i] * self.switching(i, s)
            limited = clamp(u, self.limit[i])
            saturated[i] = limited != u
            # Anti-windup: keep the integral while the limit holds the torque in the error's direction.
            if not (saturated[i] and e * u > 0.0):
                self.error_integral[i] = integral
            self.adapt(i, s, dt)
            torque[i], sliding[i] = limited, s
        self._status = RateStatus(tuple(sliding), tuple(self.k), tuple(torque), tuple(saturated))  # type: ignore[arg-type]
        return tuple(torque)  # type: ignore[return-value]

    def switching(self, i: int, s: float) -> float:
        """k_i sat(s_i / phi_i), in the unit of k."""
        x = s / self.params.boundary_rad_s[i]
        return self.k[i] * (-1.0 if x < -1.0 else 1.0 if x > 1.0 else x)

    def adapt(self, i: int, s: float, dt: float) -> None:
        """k_dot = gamma |s| - rho k (explicit Euler), projected onto [0, k_max]."""
        p = self.params
        k = self.k[i] + dt * (p.gamma[i] * abs(s) - p.rho[i] * self.k[i])
        self.k[i] = 0.0 if k < 0.0 else p.k_max[i] if k > p.k_max[i] else k

    def status(self) -> RateStatus:
        return self._status
