"""Sensors: gyro (white noise + constant bias + random-walk drift), accelerometer (specific force),
magnetometer (body-frame field), and the accel/mag Euler-angle attitude measurement of the paper.

Each draws from its own seeded stream, and each draws the same number of samples whatever the
controller does, so every controller sees the same realisation. The arithmetic is in laws
(sitl_iasmc/laws.py), shared with the fleet engine.
"""

from __future__ import annotations

import math

from sitl_iasmc.frames import Mat3, Vec3, wrap_pi
from sitl_iasmc.laws import law
from sitl_iasmc.params import SensorParams
from vehicle.noise import GaussianStream


@law
def gyro_reading(rates: Vec3, bias: Vec3, drift: Vec3, sigma: Vec3, n: Vec3) -> Vec3:
    """True rates + constant bias + drift + white noise."""
    return (
        rates[0] + bias[0] + drift[0] + sigma[0] * n[0],
        rates[1] + bias[1] + drift[1] + sigma[1] * n[1],
        rates[2] + bias[2] + drift[2] + sigma[2] * n[2],
    )


@law
def gyro_sample(rates: Vec3, bias: Vec3, drift: Vec3, sigma: Vec3, walk_step: Vec3, n: Vec3, w: Vec3):
    """(the reading, the drift after it): the rates read with the bias and drift so far, then the drift
    walks one step (`n`: the white noise's draw, `w`: the walk's)."""
    return gyro_reading(rates, bias, drift, sigma, n), noisy3(drift, walk_step, w)


@law
def add3(a: Vec3, b: Vec3) -> Vec3:
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


@law
def noisy3(value: Vec3, sigma: Vec3, n: Vec3) -> Vec3:
    """value + sigma * n per axis (also the bias random walk: drift + step * n)."""
    return (value[0] + sigma[0] * n[0], value[1] + sigma[1] * n[1], value[2] + sigma[2] * n[2])


@law
def body_from_world(rot: Mat3, v: Vec3) -> Vec3:
    """R^T v."""
    return (
        rot[0] * v[0] + rot[3] * v[1] + rot[6] * v[2],
        rot[1] * v[0] + rot[4] * v[1] + rot[7] * v[2],
        rot[2] * v[0] + rot[5] * v[1] + rot[8] * v[2],
    )


@law
def specific_force_body(rot: Mat3, thrust_n: float, mass_kg: float, drag: float, velocity: Vec3) -> Vec3:
    """What an ideal accelerometer reads (FRD): thrust and drag per unit mass; gravity does not show."""
    drag_body = body_from_world(rot, velocity)
    k = drag / mass_kg
    return (-k * drag_body[0], -k * drag_body[1], -thrust_n / mass_kg - k * drag_body[2])


@law
def attitude_reading(euler: Vec3, sigma: Vec3, n: Vec3) -> Vec3:
    """Truth Euler angles plus noise, yaw wrapped to [-pi, pi)."""
    phi, theta, psi = noisy3(euler, sigma, n)
    return (phi, theta, wrap_pi(psi))


class Gyro:
    def __init__(self, params: SensorParams, sample_dt_s: float, noise: GaussianStream, walk: GaussianStream):
        self.sigma = params.gyro_noise_rad_s
        self.bias = params.gyro_bias_rad_s
        self.walk_step = walk_steps(params, sample_dt_s)
        self.drift: Vec3 = (0.0, 0.0, 0.0)
        self._noise, self._walk = noise, walk

    @property
    def total_bias(self) -> Vec3:
        return add3(self.bias, self.drift)

    def sample(self, rates: Vec3) -> Vec3:
        n = self._noise.next3()
        w = self._walk.next3()
        out, self.drift = gyro_sample(rates, self.bias, self.drift, self.sigma, self.walk_step, n, w)
        return out


def walk_steps(params: SensorParams, sample_dt_s: float) -> Vec3:
    """The bias random walk's standard deviation per sample."""
    return tuple(s * math.sqrt(sample_dt_s) for s in params.gyro_bias_walk_rad_s_sqrt_s)  # type: ignore[return-value]


class Accelerometer:
    def __init__(self, params: SensorParams, noise: GaussianStream):
        self.sigma = params.accel_noise_m_s2
        self._noise = noise

    def sample(self, specific_force_body: Vec3) -> Vec3:
        return noisy3(specific_force_body, self.sigma, self._noise.next3())


class Magnetometer:
    def __init__(self, params: SensorParams, noise: GaussianStream):
        self.sigma = params.mag_noise_gauss
        self.field_ned = params.mag_field_ned_gauss
        self._noise = noise

    def sample(self, rot: Mat3) -> Vec3:
        n = self._noise.next3()
        return noisy3(body_from_world(rot, self.field_ned), self.sigma, n)


def attitude_sigma_rad(params: SensorParams) -> Vec3:
    return tuple(math.radians(s) for s in params.attitude_noise_deg)  # type: ignore[return-value]


def attitude_period_us(params: SensorParams) -> int:
    return int(round(1e6 / params.attitude_rate_hz))


@law
def next_due(next_us: int, time_usec: int, period_us: int) -> int:
    """The next sample's time after one taken at time_usec (whole periods from the first)."""
    while next_us <= time_usec:
        next_us += period_us
    return next_us


class AttitudeSensor:
    """Truth Euler angles plus Gaussian noise, at its own rate (whole microseconds)."""

    def __init__(self, params: SensorParams, noise: GaussianStream):
        self.sigma = attitude_sigma_rad(params)
        self.period_us = attitude_period_us(params)
        self._next_us = 0
        self._noise = noise

    def due(self, time_usec: int) -> bool:
        return time_usec >= self._next_us

    def sample(self, time_usec: int, euler: Vec3) -> Vec3:
        self._next_us = next_due(self._next_us, time_usec, self.period_us)
        return attitude_reading(euler, self.sigma, self._noise.next3())
