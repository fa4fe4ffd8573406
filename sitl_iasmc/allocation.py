"""Control allocation: [U1, U2, U3, U4] (thrust N; roll, pitch, yaw torque N m) <-> rotor speeds squared.

The `plus` frame follows the paper's eqs. (12)-(15) in FRD (its matrix (35) is misprinted):
rotor 3 front, 1 back, 2 right, 4 left; rotors 1 and 3 spin counter-clockwise seen from above, so their
drag torque yaws the body clockwise (positive about FRD z):
    U1 = b sum(w_i^2), U2 = b l (w4^2 - w2^2), U3 = b l (w3^2 - w1^2), U4 = d (w1^2 - w2^2 + w3^2 - w4^2).
The `x` frame uses PX4's quad-x numbering: 1 front-right (CCW), 2 back-left (CCW), 3 front-left (CW),
4 back-right (CW), arms at 45 degrees.

Saturation: a wrench the rotors can give is given exactly. One they cannot is desaturated in PX4's order
(its ControlAllocationSequentialDesaturation with airmode off): roll and pitch are kept, then collective
thrust, and yaw gives way first. Thrust may go down, never up, to bring a rotor back inside its limits.
What remains outside [w_min^2, w_max^2] is clipped, and the wrench actually applied is recomputed from
the clipped speeds. `Allocation.saturation` tells each rate loop which way its axis was cut, as PX4's
allocator tells its rate controller (setSaturationStatus), for anti-windup and adaptation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sitl_iasmc.laws import law
from sitl_iasmc.params import AirframeParams, RotorParams

Vec3 = tuple[float, float, float]
Vec4 = tuple[float, float, float, float]
Mat4 = tuple[Vec4, Vec4, Vec4, Vec4]

SATURATION_TOL_NM = 1e-9  # an axis is cut when its applied torque misses the request by more than this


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


# --- the laws (sitl_iasmc/laws.py) -------------------------------------------------------------------


@law
def apply4(m: Mat4, v: Vec4) -> Vec4:
    """m @ v for a 4x4 matrix of row tuples, each row summed left to right."""
    return (
        m[0][0] * v[0] + m[0][1] * v[1] + m[0][2] * v[2] + m[0][3] * v[3],
        m[1][0] * v[0] + m[1][1] * v[1] + m[1][2] * v[2] + m[1][3] * v[3],
        m[2][0] * v[0] + m[2][1] * v[1] + m[2][2] * v[2] + m[2][3] * v[3],
        m[3][0] * v[0] + m[3][1] * v[1] + m[3][2] * v[2] + m[3][3] * v[3],
    )


@law
def clip4(v: Vec4, lo: float, hi: float) -> Vec4:
    return (
        lo if v[0] < lo else hi if v[0] > hi else v[0],
        lo if v[1] < lo else hi if v[1] > hi else v[1],
        lo if v[2] < lo else hi if v[2] > hi else v[2],
        lo if v[3] < lo else hi if v[3] > hi else v[3],
    )


@law
def desaturation_gain(sq: Vec4, direction: Vec4, lo: float, hi: float) -> float:
    """How far to move sq along direction to bring the rotors inside [lo, hi] (PX4's
    computeDesaturationGain: the most negative plus the most positive correction)."""
    k_min = 0.0
    k_max = 0.0
    scale = max(max(abs(direction[0]), abs(direction[1])), max(abs(direction[2]), abs(direction[3])))
    for i in range(4):
        v = direction[i]
        if abs(v) <= 1e-9 * scale:  # a rotor this axis does not move (the inverse's round-off is not a lever)
            continue
        if sq[i] < lo:
            k = (lo - sq[i]) / v
            k_min = k if k < k_min else k_min
            k_max = k if k > k_max else k_max
        if sq[i] > hi:
            k = (hi - sq[i]) / v
            k_min = k if k < k_min else k_min
            k_max = k if k > k_max else k_max
    return k_min + k_max


@law
def desaturate(sq: Vec4, direction: Vec4, lo: float, hi: float, reduce_only: bool) -> Vec4:
    """Move sq along direction to unsaturate it, twice (the second pass halved), as PX4 does; with
    reduce_only, only moves that reduce the direction's quantity (thrust) are made."""
    out = sq
    for half in (False, True):
        g = desaturation_gain(out, direction, lo, hi)
        if half:
            g = 0.5 * g
        if g == 0.0 or (reduce_only and g > 0.0):
            return out
        out = (
            out[0] + g * direction[0],
            out[1] + g * direction[1],
            out[2] + g * direction[2],
            out[3] + g * direction[3],
        )
    return out


@law
def allocate(inverse: Mat4, wrench: Vec4, lo: float, hi: float) -> Vec4:
    """Rotor speeds squared for a wanted wrench, desaturated in PX4's order, then clipped to [lo, hi].

    A wrench the rotors can give (to within round-off) is given exactly: clip(inverse @ wrench). Only one
    they cannot is desaturated: without yaw first (roll, pitch and thrust must fit alone, as in PX4),
    then yaw is added and cut to fit."""
    sq = apply4(inverse, wrench)
    tol = 1e-9 * hi
    if lo - tol <= min(min(sq[0], sq[1]), min(sq[2], sq[3])) and max(max(sq[0], sq[1]), max(sq[2], sq[3])) <= hi + tol:
        return clip4(sq, lo, hi)
    t, r, p, y = wrench
    m = inverse
    base = (
        m[0][0] * t + m[0][1] * r + m[0][2] * p,
        m[1][0] * t + m[1][1] * r + m[1][2] * p,
        m[2][0] * t + m[2][1] * r + m[2][2] * p,
        m[3][0] * t + m[3][1] * r + m[3][2] * p,
    )
    thrust_dir = (m[0][0], m[1][0], m[2][0], m[3][0])
    base = desaturate(base, thrust_dir, lo, hi, True)  # thrust comes down, never up
    base = desaturate(base, (m[0][1], m[1][1], m[2][1], m[3][1]), lo, hi, False)  # then roll gives way
    base = desaturate(base, (m[0][2], m[1][2], m[2][2], m[3][2]), lo, hi, False)  # then pitch
    sq = (base[0] + m[0][3] * y, base[1] + m[1][3] * y, base[2] + m[2][3] * y, base[3] + m[3][3] * y)
    sq = desaturate(sq, (m[0][3], m[1][3], m[2][3], m[3][3]), lo, hi, False)  # yaw gives way first
    sq = desaturate(sq, thrust_dir, lo, hi, True)  # what yaw cannot fix: thrust down
    return clip4(sq, lo, hi)


@law
def saturation_direction(wanted: float, applied: float) -> float:
    """+1 if the axis got less than it asked for (it could not go further up), -1 if more, else 0."""
    if applied < wanted - SATURATION_TOL_NM:
        return 1.0
    if applied > wanted + SATURATION_TOL_NM:
        return -1.0
    return 0.0


# --- the mixer of one airframe -----------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class Allocation:
    """What the mixer made of a wanted wrench."""

    speeds_sq: Vec4  # rotor speeds squared, inside the limits
    applied: Vec4  # [U1, U2, U3, U4] those speeds give
    saturation: Vec3  # per torque axis (roll, pitch, yaw): +1 cut from above, -1 from below, 0 free


@dataclass(frozen=True)
class Mixer:
    """Allocation and its inverse for one airframe, as plain tuples for the inner loop."""

    forward: Mat4
    inverse: Mat4
    speed_sq_min: float
    speed_sq_max: float
    thrust_coeff_n_s2: float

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
            thrust_coeff_n_s2=airframe.thrust_coeff_n_s2,
        )

    @property
    def full_thrust_n(self) -> float:
        """Collective thrust with every rotor at w_max: the scale of thrust fractions on the wire."""
        return 4.0 * self.thrust_coeff_n_s2 * self.speed_sq_max

    def clip(self, speeds_sq: Vec4) -> Vec4:
        return clip4(speeds_sq, self.speed_sq_min, self.speed_sq_max)

    def speeds_sq(self, wrench: Vec4) -> Vec4:
        """Unclipped rotor speeds squared that produce the wrench [U1, U2, U3, U4]."""
        return apply4(self.inverse, wrench)

    def wrench(self, speeds_sq: Vec4) -> Vec4:
        """[U1, U2, U3, U4] produced by rotor speeds squared."""
        return apply4(self.forward, speeds_sq)

    def allocate(self, wrench: Vec4) -> Vec4:
        """Rotor speeds squared for a wanted wrench: desaturated in PX4's order, inside the limits."""
        return allocate(self.inverse, wrench, self.speed_sq_min, self.speed_sq_max)

    def allocation(self, wrench: Vec4) -> Allocation:
        """`allocate`, with the wrench it applies and which torque axes it had to cut."""
        sq = self.allocate(wrench)
        applied = self.wrench(sq)
        sat = tuple(saturation_direction(wrench[i], applied[i]) for i in (1, 2, 3))
        return Allocation(sq, applied, sat)  # type: ignore[arg-type]

    def to_fractions(self, speeds_sq: Vec4) -> Vec4:
        """The `motors` output format: thrust fraction w^2 / w_max^2 per rotor, in 0..1."""
        hi = self.speed_sq_max
        return (speeds_sq[0] / hi, speeds_sq[1] / hi, speeds_sq[2] / hi, speeds_sq[3] / hi)

    def from_fractions(self, fractions: Vec4) -> Vec4:
        hi = self.speed_sq_max
        return (fractions[0] * hi, fractions[1] * hi, fractions[2] * hi, fractions[3] * hi)

    def hover_authority_nm(self, hover_thrust_n: float) -> Vec3:
        """The largest torque each axis can have alone at hover thrust, inside the rotor limits (the
        smaller of its two directions)."""
        base = self.speeds_sq((hover_thrust_n, 0.0, 0.0, 0.0))
        lo, hi = self.speed_sq_min, self.speed_sq_max
        out = []
        for axis in (1, 2, 3):
            col = [row[axis] for row in self.inverse]
            up = min(((hi if c > 0 else lo) - b) / c for b, c in zip(base, col) if c != 0.0)
            down = min(((lo if c > 0 else hi) - b) / -c for b, c in zip(base, col) if c != 0.0)
            out.append(max(0.0, min(up, down)))
        return tuple(out)  # type: ignore[return-value]


def authority_warnings(airframe: AirframeParams, rotor: RotorParams, torque_limit_nm: Vec3) -> list[str]:
    """One line per torque limit the rotors cannot reach at hover (a warning, not an error: the paper's
    own yaw limit is one; requests beyond the authority are cut by the mixer, yaw first)."""
    mixer = Mixer.from_params(airframe, rotor)
    reach = mixer.hover_authority_nm(airframe.mass_kg * airframe.gravity_m_s2)
    lines = []
    for axis, lim, r in zip(("roll", "pitch", "yaw"), torque_limit_nm, reach):
        if lim > r * (1.0 + 1e-9):
            lines.append(
                f"actuator.torque_limit_nm {axis} {lim:g} N m exceeds what the rotors give at hover, "
                f"{r:.3f} N m: requests beyond it are cut by the mixer ({'yaw first' if axis == 'yaw' else 'thrust kept'})"
            )
    return lines
