"""Reference attitude trajectories with analytic first and second derivatives.

A sum of harmonics per axis, eta_d,i(t) = sum_j A_ij sin(w_ij t + p_ij). `sinusoid` is one harmonic
(the paper's attitude study); `multi-harmonic` adds two more (the paper's EKF study). Derivatives are
exact, which is how the inner loop gets w_dot_d without differentiating anything noisy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sitl_iasmc.frames import Vec3, body_rates, body_rates_dot
from sitl_iasmc.params import ReferenceParams


@dataclass(frozen=True)
class AttitudeSetpoint:
    """Desired Euler angles (rad), their rates and accelerations, and the body rates/accels they imply."""

    eta: Vec3
    eta_dot: Vec3
    eta_ddot: Vec3

    @property
    def rates(self) -> Vec3:
        return body_rates(self.eta[0], self.eta[1], *self.eta_dot)

    @property
    def rates_dot(self) -> Vec3:
        return body_rates_dot(self.eta, self.eta_dot, self.eta_ddot)


class HarmonicReference:
    def __init__(self, params: ReferenceParams):
        rows = [(params.amplitude_deg, params.freq_rad_s, params.phase_rad)]
        if params.kind == "multi-harmonic":
            rows += [
                (params.amplitude2_deg, params.freq2_rad_s, params.phase2_rad),
                (params.amplitude3_deg, params.freq3_rad_s, params.phase3_rad),
            ]
        # Per axis: a list of (amplitude rad, frequency rad/s, phase rad), zero amplitudes dropped.
        self._axes = [[(math.radians(a[i]), w[i], p[i]) for a, w, p in rows if a[i] != 0.0] for i in range(3)]

    def at(self, t: float) -> AttitudeSetpoint:
        eta, eta_dot, eta_ddot = [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]
        for i, harmonics in enumerate(self._axes):
            for amp, w, p in harmonics:
                s, c = math.sin(w * t + p), math.cos(w * t + p)
                eta[i] += amp * s
                eta_dot[i] += amp * w * c
                eta_ddot[i] -= amp * w * w * s
        return AttitudeSetpoint(tuple(eta), tuple(eta_dot), tuple(eta_ddot))  # type: ignore[arg-type]
