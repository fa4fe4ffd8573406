"""Rotors: transport delay on the commands, optional first-order motor lag, speed limits.

A command stamped t takes effect at t + delay_s (the actuator transport delay). Speeds are clipped to
[w_min, w_max]; the wrench applied to the body is recomputed from the clipped speeds by the mixer.
"""

from __future__ import annotations

import math
from collections import deque

from sitl_iasmc.allocation import Mixer, Vec4


class Rotors:
    def __init__(self, mixer: Mixer, delay_s: float, motor_time_constant_s: float, initial_speeds_sq: Vec4):
        self.mixer = mixer
        self.delay_us = int(round(delay_s * 1e6))
        self.time_constant_s = motor_time_constant_s
        self._pending: deque[tuple[int, Vec4]] = deque()
        self._target_sq = mixer.clip(initial_speeds_sq)
        self._speeds = tuple(math.sqrt(w) for w in self._target_sq)

    def command(self, time_usec: int, speeds_sq: Vec4) -> None:
        """Queue rotor speeds squared commanded at time_usec; they act after the transport delay."""
        self._pending.append((time_usec + self.delay_us, self.mixer.clip(speeds_sq)))

    def speeds_sq(self, time_usec: int, dt: float) -> Vec4:
        """Rotor speeds squared acting over [time_usec, time_usec + dt]."""
        pending = self._pending
        while pending and pending[0][0] <= time_usec:
            self._target_sq = pending.popleft()[1]
        if self.time_constant_s <= 0.0:
            return self._target_sq
        # Exact first-order step on speed (not speed squared): w += (1 - e^(-dt/T)) (w_cmd - w).
        a = 1.0 - math.exp(-dt / self.time_constant_s)
        self._speeds = tuple(w + a * (math.sqrt(c) - w) for w, c in zip(self._speeds, self._target_sq))
        return self.mixer.clip(tuple(w * w for w in self._speeds))  # type: ignore[arg-type]
