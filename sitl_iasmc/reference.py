"""Reference attitude trajectories with analytic first and second derivatives.

A sum of harmonics per axis, eta_d,i(t) = sum_j A_ij sin(w_ij t + p_ij). `sinusoid` is one harmonic
(the paper's attitude study); `multi-harmonic` adds two more (the paper's EKF study). Derivatives are
exact, which is how the inner loop gets w_dot_d without differentiating anything noisy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sitl_iasmc.frames import Vec3, body_rates, body_rates_dot
from sitl_iasmc.laws import law
from sitl_iasmc.params import ReferenceParams

Harmonic = tuple[float, float, float]  # amplitude (rad), frequency (rad/s), phase (rad)
AxisHarmonics = tuple[Harmonic, Harmonic, Harmonic]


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


def harmonics(params: ReferenceParams) -> tuple[AxisHarmonics, AxisHarmonics, AxisHarmonics]:
    """Per axis, three (amplitude rad, frequency, phase); a `sinusoid` has zero amplitude in the last two."""
    rows = [(params.amplitude_deg, params.freq_rad_s, params.phase_rad)]
    if params.kind == "multi-harmonic":
        rows += [
            (params.amplitude2_deg, params.freq2_rad_s, params.phase2_rad),
            (params.amplitude3_deg, params.freq3_rad_s, params.phase3_rad),
        ]
    rows += [((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))] * (3 - len(rows))
    return tuple(tuple((math.radians(a[i]), w[i], p[i]) for a, w, p in rows) for i in range(3))  # type: ignore[return-value]


@law
def harmonic_axis(t: float, axis: AxisHarmonics) -> Vec3:
    """(eta, eta_dot, eta_ddot) of one axis at t; zero amplitudes are skipped."""
    eta, eta_dot, eta_ddot = 0.0, 0.0, 0.0
    for j in range(3):
        amp, w, p = axis[j]
        if amp != 0.0:
            s, c = math.sin(w * t + p), math.cos(w * t + p)
            eta += amp * s
            eta_dot += amp * w * c
            eta_ddot -= amp * w * w * s
    return eta, eta_dot, eta_ddot


class HarmonicReference:
    def __init__(self, params: ReferenceParams):
        self.axes = harmonics(params)

    def at(self, t: float) -> AttitudeSetpoint:
        r, p, y = (harmonic_axis(t, axis) for axis in self.axes)
        return AttitudeSetpoint((r[0], p[0], y[0]), (r[1], p[1], y[1]), (r[2], p[2], y[2]))
