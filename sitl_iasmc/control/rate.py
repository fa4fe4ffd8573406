"""What every inner (rate) loop shares: its telemetry and the laws of limits and saturation feedback.

The loop's interface is sitl_iasmc/control/spec.py (a `Controller`, run in Python by its `RateLoop`).
Saturation feedback is the allocator's word on the last command (PX4's setSaturationStatus): an axis
the rotors could not serve in some direction stops winding up its integral (and, for the adaptive
loops, its gain) in that direction.
"""

from __future__ import annotations

from dataclasses import dataclass

from sitl_iasmc.laws import law

Vec3 = tuple[float, float, float]


@dataclass(frozen=True, slots=True)
class RateStatus:
    """Telemetry of one rate-loop update (DEBUG_FLOAT_ARRAY on the wire)."""

    sliding: Vec3  # s_i (rad/s); the rate error for PID
    gain: Vec3  # k_i (the unit of `k_unit`); the fixed k for SMC; zeros for PID
    torque_cmd_nm: Vec3  # after the torque limits
    saturated: tuple[bool, bool, bool]  # the loop's own torque limit held the command


@law
def gyroscopic(inertia: Vec3, rate: Vec3) -> Vec3:
    """The Coriolis terms of J w_dot = U + (Jy - Jz) q r, ...; a model-based loop cancels them."""
    jx, jy, jz = inertia
    p, q, r = rate
    return ((jy - jz) * q * r, (jz - jx) * p * r, (jx - jy) * p * q)


@law
def clamp(v: float, lim: float) -> float:
    return -lim if v < -lim else lim if v > lim else v


@law
def winding_up(saturated: bool, e: float, u: float, saturation: float) -> bool:
    """Anti-windup: the error pushes further into a limit, the loop's own (its torque clamp held u) or
    the allocator's (saturation = +1 / -1: the rotors could not give more / less on this axis)."""
    return (saturated and e * u > 0.0) or saturation * e > 0.0
