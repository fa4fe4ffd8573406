"""Rotors: transport delay on the commands, optional first-order motor lag, speed limits.

A command stamped t takes effect at t + delay_s (the actuator transport delay). Speeds are clipped to
[w_min, w_max]; the wrench applied to the body is recomputed from the clipped speeds by the mixer.
"""

from __future__ import annotations

import math
from collections import deque

from sitl_iasmc.allocation import Mixer, Vec4, clip4
from sitl_iasmc.laws import law


@law
def motor_lag(speeds: Vec4, target_sq: Vec4, dt: float, time_constant_s: float) -> Vec4:
    """Exact first-order step on speed (not speed squared): w += (1 - e^(-dt/T)) (w_cmd - w)."""
    a = 1.0 - math.exp(-dt / time_constant_s)
    return (
        speeds[0] + a * (math.sqrt(target_sq[0]) - speeds[0]),
        speeds[1] + a * (math.sqrt(target_sq[1]) - speeds[1]),
        speeds[2] + a * (math.sqrt(target_sq[2]) - speeds[2]),
        speeds[3] + a * (math.sqrt(target_sq[3]) - speeds[3]),
    )


@law
def rotor_speeds(speeds: Vec4, target_sq: Vec4, dt: float, time_constant_s: float, lo: float, hi: float):
    """(speeds, speeds squared acting over the coming physics step): the target itself without a motor
    lag, else the lagged speeds, clipped to the limits."""
    if time_constant_s <= 0.0:
        return speeds, target_sq
    speeds = motor_lag(speeds, target_sq, dt, time_constant_s)
    return speeds, clip4(squares4(speeds), lo, hi)


@law
def squares4(w: Vec4) -> Vec4:
    return (w[0] * w[0], w[1] * w[1], w[2] * w[2], w[3] * w[3])


@law
def roots4(sq: Vec4) -> Vec4:
    return (math.sqrt(sq[0]), math.sqrt(sq[1]), math.sqrt(sq[2]), math.sqrt(sq[3]))


class Rotors:
    def __init__(self, mixer: Mixer, delay_s: float, motor_time_constant_s: float, initial_speeds_sq: Vec4):
        self.mixer = mixer
        self.delay_us = int(round(delay_s * 1e6))
        self.time_constant_s = motor_time_constant_s
        self._pending: deque[tuple[int, Vec4]] = deque()
        self._target_sq = mixer.clip(initial_speeds_sq)
        self._speeds = roots4(self._target_sq)

    def command(self, time_usec: int, speeds_sq: Vec4) -> None:
        """Queue rotor speeds squared commanded at time_usec; they act after the transport delay."""
        self._pending.append((time_usec + self.delay_us, self.mixer.clip(speeds_sq)))

    def speeds_sq(self, time_usec: int, dt: float) -> Vec4:
        """Rotor speeds squared acting over [time_usec, time_usec + dt]."""
        pending = self._pending
        while pending and pending[0][0] <= time_usec:
            self._target_sq = pending.popleft()[1]
        m = self.mixer
        self._speeds, sq = rotor_speeds(
            self._speeds, self._target_sq, dt, self.time_constant_s, m.speed_sq_min, m.speed_sq_max
        )
        return sq
