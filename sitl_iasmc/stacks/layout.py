"""Which of our rotors each motor output of another flight stack drives, and how its output becomes a
rotor speed (pure).

A stack names its motors in its own order (PX4's and ArduPilot's quad X: front right, rear left, front
left, rear right; Betaflight's after its SITL remap, likewise for QUADX). Each is matched to the rotor of
our airframe at the same place with the same spin (airframe.frame, sitl_iasmc/allocation.py); a stack
whose layout our airframe does not have is refused in one line.

Rotor speed: a stack's output u (0..1) is the rotor's speed as a fraction of rotor.speed_max_rad_s,
w = u w_max (clipped to rotor.speed_min..max by our rotors): an ESC holds speed in proportion to its
command, as PX4's and ArduPilot's Gazebo models take it. Thrust then goes as u^2, which the stacks' own
controllers meet on real vehicles too. Our `motors` command carries w^2 / w_max^2, so u^2.
"""

from __future__ import annotations

from sitl_iasmc.allocation import allocation_matrix
from sitl_iasmc.params import ParamError

Layout = tuple[tuple[int, int, int], ...]  # (sign of x, sign of y, spin) per stack motor; FRD, +1 = CCW


def _sign(v: float) -> int:
    return 0 if abs(v) < 1e-12 else (1 if v > 0 else -1)


def our_layout(frame: str) -> Layout:
    """(sign x, sign y, spin) of each of our rotors: x from the pitch row (x T), y from the roll row
    (-y T), spin from the yaw row (+ for counter-clockwise)."""
    a = allocation_matrix(frame, 1.0, 1.0, 1.0)
    return tuple((_sign(a[2][i]), _sign(-a[1][i]), _sign(a[3][i])) for i in range(4))


def rotor_order(frame: str, stack: Layout, who: str) -> tuple[int, ...]:
    """Our rotor index for each of the stack's motors."""
    ours = our_layout(frame)
    order = []
    for place in stack:
        if place not in ours:
            raise ParamError(
                f"{who}'s motor layout does not match airframe.frame = {frame} (no rotor at x {place[0]:+d}, "
                f"y {place[1]:+d} spinning {'CCW' if place[2] > 0 else 'CW'}): set airframe.frame to match it"
            )
        order.append(ours.index(place))
    return tuple(order)


def thrust_fractions(outputs, order: tuple[int, ...]) -> tuple[float, float, float, float]:
    """Our `motors` controls (w^2 / w_max^2 per rotor, in our order) for the stack's outputs u (0..1)."""
    out = [0.0, 0.0, 0.0, 0.0]
    for u, rotor in zip(outputs, order):
        u = min(1.0, max(0.0, float(u)))
        out[rotor] = u * u
    return (out[0], out[1], out[2], out[3])
