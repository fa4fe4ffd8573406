"""Disturbance torques on the body (N m), each axis independent.

- `gauss-markov`: first-order Gauss-Markov process with stationary sigma and correlation time tau,
  stepped exactly at the physics rate: x <- a x + sigma sqrt(1 - a^2) n, a = exp(-dt / tau),
  started from its stationary distribution.
- `white`: a fresh N(0, sigma^2) sample every control step, held over it.
- `none`: zero.
"""

from __future__ import annotations

import math

from sitl_iasmc.params import DisturbanceParams
from vehicle.noise import GaussianStream

Vec3 = tuple[float, float, float]


class DisturbanceTorque:
    def __init__(self, params: DisturbanceParams, physics_dt_s: float, stream: GaussianStream):
        self.model = params.model
        self.sigma = params.sigma_nm
        self._stream = stream
        self._a = math.exp(-physics_dt_s / params.correlation_time_s)
        self._b = math.sqrt(1.0 - self._a * self._a)
        self.value: Vec3 = (0.0, 0.0, 0.0)
        if self.model == "gauss-markov":
            self.value = self._draw()

    def _draw(self) -> Vec3:
        n = self._stream.next3()
        return (self.sigma[0] * n[0], self.sigma[1] * n[1], self.sigma[2] * n[2])

    def on_control_step(self) -> None:
        if self.model == "white":
            self.value = self._draw()

    def on_physics_step(self) -> Vec3:
        """The torque acting over the coming physics step."""
        if self.model == "gauss-markov":
            n = self._stream.next3()
            a, b = self._a, self._b
            sx, sy, sz = self.sigma
            current = v = self.value
            self.value = (a * v[0] + b * sx * n[0], a * v[1] + b * sy * n[1], a * v[2] + b * sz * n[2])
            return current
        return self.value
