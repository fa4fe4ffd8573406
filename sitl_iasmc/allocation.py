"""Control allocation: [U1, U2, U3, U4] (thrust N; roll, pitch, yaw torque N m) <-> rotor speeds squared.

The `plus` frame follows the paper's eqs. (12)-(15) in FRD (its matrix (35) is misprinted):
rotor 3 front, 1 back, 2 right, 4 left; rotors 1 and 3 spin counter-clockwise seen from above, so their
drag torque yaws the body clockwise (positive about FRD z):
    U1 = b sum(w_i^2), U2 = b l (w4^2 - w2^2), U3 = b l (w3^2 - w1^2), U4 = d (w1^2 - w2^2 + w3^2 - w4^2).
The `x` frame uses PX4's quad-x numbering: 1 front-right (CCW), 2 back-left (CCW), 3 front-left (CW),
4 back-right (CW), arms at 45 degrees.

Saturation clips each rotor to [w_min, w_max]; the wrench actually applied is recomputed from the
clipped speeds, so a saturated command loses thrust and torque exactly as a real airframe would.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sitl_iasmc.params import AirframeParams, RotorParams

Vec4 = tuple[float, float, float, float]


def allocation_matrix(frame: str, thrust_coeff: float, drag_coeff: float, arm_m: float) -> np.ndarray:
    """A such that [U1, U2, U3, U4] = A @ [w1^2, w2^2, w3^2, w4^2]."""
    b, d, l = thrust_coeff, drag_coeff, arm_m
    if frame == "plus":
        return np.array([[b, b, b, b], [0.0, -b * l, 0.0, b * l], [-b * l, 0.0, b * l, 0.0], [d, -d, d, -d]])
    if frame == "x":
        a = l / math.sqrt(2.0)
        # (x, y) of each rotor in FRD and its spin: +1 counter-clockwise seen from above.
        rotors = [(a, a, 1.0), (-a, -a, 1.0), (a, -a, -1.0), (-a, a, -1.0)]
        return np.array(
            [
                [b] * 4,
                [-y * b for x, y, _ in rotors],  # tau_x = -y T for thrust T along -z
                [x * b for x, y, _ in rotors],  # tau_y = x T
                [spin * d for _, _, spin in rotors],
            ]
        )
    raise ValueError(f"unknown frame {frame!r} (known: plus, x)")


@dataclass(frozen=True)
class Mixer:
    """Allocation and its inverse for one airframe, as plain tuples for the inner loop."""

    forward: tuple[Vec4, Vec4, Vec4, Vec4]
    inverse: tuple[Vec4, Vec4, Vec4, Vec4]
    speed_sq_min: float
    speed_sq_max: float

    @classmethod
    def from_params(cls, airframe: AirframeParams, rotor: RotorParams) -> Mixer:
        a = allocation_matrix(
            airframe.frame, airframe.thrust_coeff_n_s2, airframe.drag_coeff_nm_s2, airframe.arm_length_m
        )
        return cls(
            forward=tuple(tuple(float(v) for v in row) for row in a),
            inverse=tuple(tuple(float(v) for v in row) for row in np.linalg.inv(a)),
            speed_sq_min=rotor.speed_min_rad_s**2,
            speed_sq_max=rotor.speed_max_rad_s**2,
        )

    def clip(self, speeds_sq: Vec4) -> Vec4:
        lo, hi = self.speed_sq_min, self.speed_sq_max
        return tuple(lo if w < lo else hi if w > hi else w for w in speeds_sq)  # type: ignore[return-value]

    def speeds_sq(self, wrench: Vec4) -> Vec4:
        """Unclipped rotor speeds squared that produce the wrench [U1, U2, U3, U4]."""
        u1, u2, u3, u4 = wrench
        return tuple(r[0] * u1 + r[1] * u2 + r[2] * u3 + r[3] * u4 for r in self.inverse)  # type: ignore[return-value]

    def wrench(self, speeds_sq: Vec4) -> Vec4:
        """[U1, U2, U3, U4] produced by rotor speeds squared."""
        w1, w2, w3, w4 = speeds_sq
        return tuple(r[0] * w1 + r[1] * w2 + r[2] * w3 + r[3] * w4 for r in self.forward)  # type: ignore[return-value]

    def allocate(self, wrench: Vec4) -> Vec4:
        """Clipped rotor speeds squared for a wanted wrench."""
        return self.clip(self.speeds_sq(wrench))

    def to_fractions(self, speeds_sq: Vec4) -> Vec4:
        """The `motors` output format: thrust fraction w^2 / w_max^2 per rotor, in 0..1."""
        hi = self.speed_sq_max
        return tuple(w / hi for w in speeds_sq)  # type: ignore[return-value]

    def from_fractions(self, fractions: Vec4) -> Vec4:
        hi = self.speed_sq_max
        return tuple(f * hi for f in fractions)  # type: ignore[return-value]
