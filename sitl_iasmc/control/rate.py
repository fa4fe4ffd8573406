"""What every inner (rate) loop shares: its inputs, its output limits and its telemetry."""

from __future__ import annotations

from dataclasses import dataclass

Vec3 = tuple[float, float, float]


@dataclass(frozen=True, slots=True)
class RateStatus:
    """Telemetry of one rate-loop update (DEBUG_FLOAT_ARRAY on the wire)."""

    sliding: Vec3  # s_i (rad/s); the rate error for PID
    gain: Vec3  # k_i (the unit of `iasmc.k_unit`); fixed k_max for SMC; zeros for PID
    torque_cmd_nm: Vec3  # after the torque limits
    saturated: tuple[bool, bool, bool]


def gyroscopic(inertia: Vec3, rate: Vec3) -> Vec3:
    """The Coriolis terms of J w_dot = U + (Jy - Jz) q r, ...; a model-based loop cancels them."""
    jx, jy, jz = inertia
    p, q, r = rate
    return ((jy - jz) * q * r, (jz - jx) * p * r, (jx - jy) * p * q)


def clamp(v: float, lim: float) -> float:
    return -lim if v < -lim else lim if v > lim else v
