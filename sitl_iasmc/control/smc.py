"""Classical sliding mode control, the paper's baseline: the IASMC's surface and equivalent control
with a fixed gain k and the sign function instead of k(t) sat(s/phi). It switches the full J k every
step the sign of s flips, which is the chattering the paper sets out to remove. Its gains are the
`[smc]` section (`smc.boundary_rad_s` > 0 gives it a boundary layer, for comparison).
"""

from __future__ import annotations

from sitl_iasmc.control.iasmc import sliding_mode_channel
from sitl_iasmc.control.rate import RateLoop, RateStatus, Vec3, gyroscopic


class ClassicalSMC(RateLoop):
    section = "smc"

    def _derive(self) -> None:
        g = self.gains
        self.integral_surface = g.surface != "proportional"
        self.k_scale = self.inertia if g.k_unit == "rad_s2" else (1.0, 1.0, 1.0)
        self.k = list(g.k)  # fixed: a new k takes effect at the next update

    def reset(self) -> None:
        super().reset()
        self.error_integral = [0.0, 0.0, 0.0]
        self._status = RateStatus((0.0, 0.0, 0.0), tuple(self.k), (0.0, 0.0, 0.0), (False, False, False))  # type: ignore[arg-type]

    def update(self, rate: Vec3, rate_sp: Vec3, rate_sp_dot: Vec3, dt: float) -> Vec3:
        g = self.gains
        gyro = gyroscopic(self.inertia, rate)
        torque, sliding, saturated = [0.0] * 3, [0.0] * 3, [False] * 3
        for i in range(3):
            torque[i], sliding[i], self.error_integral[i], saturated[i], _ = sliding_mode_channel(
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
        self._status = RateStatus(tuple(sliding), tuple(self.k), tuple(torque), tuple(saturated))  # type: ignore[arg-type]
        return tuple(torque)  # type: ignore[return-value]
