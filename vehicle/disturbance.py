"""Disturbance torques on the body (N m), each axis independent.

- `gauss-markov`: first-order Gauss-Markov process with stationary sigma and correlation time tau,
  stepped exactly at the physics rate: x <- a x + sigma sqrt(1 - a^2) n, a = exp(-dt / tau),
  started from its stationary distribution.
- `white`: a fresh N(0, sigma^2) sample every control step, held over it.
- `none`: zero.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from sitl_iasmc.laws import law
from sitl_iasmc.params import DisturbanceParams
from vehicle.noise import GaussianStream

Vec3 = tuple[float, float, float]


ZERO3 = (0.0, 0.0, 0.0)


def gauss_markov_coefficients(physics_dt_s: float, correlation_time_s: float) -> tuple[float, float]:
    """(a, b): x <- a x + b sigma n is the exact discretisation over one physics step."""
    a = math.exp(-physics_dt_s / correlation_time_s)
    return a, math.sqrt(1.0 - a * a)


@law
def scaled3(sigma: Vec3, n: Vec3) -> Vec3:
    return (sigma[0] * n[0], sigma[1] * n[1], sigma[2] * n[2])


@law
def gauss_markov_step(value: Vec3, a: float, b: float, sigma: Vec3, n: Vec3) -> Vec3:
    return (
        a * value[0] + b * sigma[0] * n[0],
        a * value[1] + b * sigma[1] * n[1],
        a * value[2] + b * sigma[2] * n[2],
    )


@law
def disturbance_substep(value: Vec3, n: Vec3, gauss_markov: bool, a: float, b: float, sigma: Vec3):
    """(the torque over the coming physics step, the one after it): a Gauss-Markov process moves on
    with its draw `n`; white noise and none are held over the control period."""
    if gauss_markov:
        return value, gauss_markov_step(value, a, b, sigma, n)
    return value, value


def start(model: str, sigma: Vec3, draw3: Callable[[], Vec3]) -> Vec3:
    """The torque at t = 0: a Gauss-Markov process from its stationary distribution (one draw of its
    stream), else zero. The fleet engine starts its vehicles with this too."""
    return scaled3(sigma, draw3()) if model == "gauss-markov" else (0.0, 0.0, 0.0)


class DisturbanceTorque:
    def __init__(self, params: DisturbanceParams, physics_dt_s: float, stream: GaussianStream):
        self.model = params.model
        self.sigma = params.sigma_nm
        self._stream = stream
        self._a, self._b = gauss_markov_coefficients(physics_dt_s, params.correlation_time_s)
        self.gauss_markov = self.model == "gauss-markov"
        self.value: Vec3 = start(self.model, self.sigma, self._stream.next3)

    def on_control_step(self) -> None:
        if self.model == "white":
            self.value = scaled3(self.sigma, self._stream.next3())

    def on_physics_step(self) -> Vec3:
        """The torque acting over the coming physics step."""
        current, self.value = disturbance_substep(
            self.value, self.physics_draw(), self.gauss_markov, self._a, self._b, self.sigma
        )
        return current

    def physics_draw(self) -> Vec3:
        """The draw a physics step takes from the stream (a Gauss-Markov process's; none otherwise)."""
        return self._stream.next3() if self.gauss_markov else ZERO3
