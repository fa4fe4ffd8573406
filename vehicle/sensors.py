"""Sensors: gyro (white noise + constant bias + random-walk drift), accelerometer (specific force),
magnetometer (body-frame field), and the accel/mag Euler-angle attitude measurement of the paper.

Each draws from its own seeded stream, and each draws the same number of samples whatever the
controller does, so every controller sees the same realisation.
"""

from __future__ import annotations

import math

from sitl_iasmc.frames import Mat3, Vec3, wrap_pi
from sitl_iasmc.params import SensorParams
from vehicle.noise import GaussianStream


class Gyro:
    def __init__(self, params: SensorParams, sample_dt_s: float, noise: GaussianStream, walk: GaussianStream):
        self.sigma = params.gyro_noise_rad_s
        self.bias = params.gyro_bias_rad_s
        self._walk_step = tuple(s * math.sqrt(sample_dt_s) for s in params.gyro_bias_walk_rad_s_sqrt_s)
        self.drift: Vec3 = (0.0, 0.0, 0.0)
        self._noise, self._walk = noise, walk

    @property
    def total_bias(self) -> Vec3:
        return tuple(b + d for b, d in zip(self.bias, self.drift))  # type: ignore[return-value]

    def sample(self, rates: Vec3) -> Vec3:
        n = self._noise.next3()
        w = self._walk.next3()
        out = tuple(r + b + d + s * e for r, b, d, s, e in zip(rates, self.bias, self.drift, self.sigma, n))
        self.drift = tuple(d + k * e for d, k, e in zip(self.drift, self._walk_step, w))  # type: ignore[assignment]
        return out  # type: ignore[return-value]


def _body_from_world(rot: Mat3, v: Vec3) -> Vec3:
    """R^T v."""
    return (
        rot[0] * v[0] + rot[3] * v[1] + rot[6] * v[2],
        rot[1] * v[0] + rot[4] * v[1] + rot[7] * v[2],
        rot[2] * v[0] + rot[5] * v[1] + rot[8] * v[2],
    )


class Accelerometer:
    def __init__(self, params: SensorParams, noise: GaussianStream):
        self.sigma = params.accel_noise_m_s2
        self._noise = noise

    def sample(self, specific_force_body: Vec3) -> Vec3:
        n = self._noise.next3()
        return tuple(f + s * e for f, s, e in zip(specific_force_body, self.sigma, n))  # type: ignore[return-value]


class Magnetometer:
    def __init__(self, params: SensorParams, noise: GaussianStream):
        self.sigma = params.mag_noise_gauss
        self.field_ned = params.mag_field_ned_gauss
        self._noise = noise

    def sample(self, rot: Mat3) -> Vec3:
        n = self._noise.next3()
        body = _body_from_world(rot, self.field_ned)
        return tuple(f + s * e for f, s, e in zip(body, self.sigma, n))  # type: ignore[return-value]


class AttitudeSensor:
    """Truth Euler angles plus Gaussian noise, at its own rate (whole microseconds)."""

    def __init__(self, params: SensorParams, noise: GaussianStream):
        self.sigma = tuple(math.radians(s) for s in params.attitude_noise_deg)
        self.period_us = int(round(1e6 / params.attitude_rate_hz))
        self._next_us = 0
        self._noise = noise

    def due(self, time_usec: int) -> bool:
        return time_usec >= self._next_us

    def sample(self, time_usec: int, euler: Vec3) -> Vec3:
        while self._next_us <= time_usec:
            self._next_us += self.period_us
        n = self._noise.next3()
        phi, theta, psi = (a + s * e for a, s, e in zip(euler, self.sigma, n))
        return (phi, theta, wrap_pi(psi))


def specific_force_body(rot: Mat3, thrust_n: float, mass_kg: float, drag: float, velocity: Vec3) -> Vec3:
    """What an ideal accelerometer reads (FRD): thrust and drag per unit mass; gravity does not show."""
    drag_body = _body_from_world(rot, velocity)
    k = drag / mass_kg
    return (-k * drag_body[0], -k * drag_body[1], -thrust_n / mass_kg - k * drag_body[2])
