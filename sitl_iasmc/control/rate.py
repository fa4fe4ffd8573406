"""What every inner (rate) loop shares: its interface, its output limits, its saturation feedback and its
telemetry.

A rate loop is PX4's RateControl shape: `update(rate, rate_sp, rate_sp_dot, dt) -> torque`, state inside,
`status()` for telemetry, `reset()`. Gains and limits change only through `set_gains()` and
`set_torque_limit()`, which validate and recompute what depends on them; the parameter protocol,
`--set`, sweeps and tuners all go through them. `set_saturation()` is the allocator's word on the last
command (PX4's setSaturationStatus): an axis the rotors could not serve in some direction stops winding
up its integral (and, for the adaptive loops, its gain) in that direction.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from sitl_iasmc.laws import law
from sitl_iasmc.params import ParamError, update_section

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


class RateLoop:
    """The shared part: gains (a frozen params section), torque limit, saturation feedback."""

    section = ""  # the params section of this loop's gains

    def __init__(self, gains: Any, inertia_kg_m2: Vec3, torque_limit_nm: Vec3):
        self.inertia = inertia_kg_m2
        self.limit = torque_limit_nm
        self.saturation: Vec3 = (0.0, 0.0, 0.0)
        self._gains = gains
        self.set_gains(gains)
        self.reset()

    @property
    def gains(self) -> Any:
        return self._gains

    def set_gains(self, gains: Any = None, **changes: Any) -> Any:
        """Replace the gains (a whole section, or some keys of it), validated like loaded parameters;
        returns the gains now in effect. A ParamError leaves the old gains."""
        base = gains if gains is not None else self._gains
        new = update_section(base, self.section, changes, f"the {self.section} gains")
        self._gains = new
        self._derive()
        return new

    def _derive(self) -> None:
        """Recompute what follows from the gains (subclasses)."""

    def set_torque_limit(self, limit_nm: Vec3) -> None:
        if len(limit_nm) != 3 or not all(v > 0.0 for v in limit_nm):
            raise ParamError(f"torque limit must be three numbers > 0 (got {limit_nm!r})")
        self.limit = tuple(float(v) for v in limit_nm)  # type: ignore[assignment]

    def set_saturation(self, saturation: Vec3) -> None:
        """The allocator's saturation of the last command, per axis (+1, -1, 0); used by the next update."""
        self.saturation = saturation

    def reset(self) -> None:
        self.saturation = (0.0, 0.0, 0.0)

    def status(self) -> RateStatus:
        return self._status
