"""The plain dataclasses the simulation cores exchange, in one process or across two.

The vehicle core produces `ImuSample`, `AttitudeSample` and `TruthState`; the controller core answers
with an `ActuatorCommand` (or a `RateTarget`). Only `sitl_iasmc/link/` turns them into MAVLink messages
(a test greps the tree for it: tests/test_mavlink_boundary.py); the processes carry them inside the
typed messages of `sitl_iasmc/messages.py`. `link/wire.py` rounds them exactly as the wire does, so the
in-process simulation sees the same numbers a socket would deliver.
"""

from __future__ import annotations

from dataclasses import dataclass

from sitl_iasmc.laws import law

Vec3 = tuple[float, float, float]
Vec4 = tuple[float, float, float, float]


@dataclass(frozen=True, slots=True)
class ImuSample:
    time_usec: int  # simulation time since vehicle boot
    gyro_rad_s: Vec3  # FRD, with noise, bias and drift
    accel_m_s2: Vec3  # specific force, FRD
    mag_gauss: Vec3  # body-frame magnetic field


@dataclass(frozen=True, slots=True)
class AttitudeSample:
    time_usec: int
    euler_rad: Vec3  # roll, pitch, yaw (ZYX), the noisy accel/mag attitude measurement


@dataclass(frozen=True, slots=True)
class TruthState:
    time_usec: int
    position_ned_m: Vec3
    velocity_ned_m_s: Vec3
    quaternion: Vec4  # (w, x, y, z), body -> NED
    euler_rad: Vec3
    rates_rad_s: Vec3  # body rates p, q, r


@dataclass(frozen=True, slots=True)
class ActuatorCommand:
    """SET_ACTUATOR_CONTROL_TARGET group 0. `motors`: controls = rotor 1..4 thrust fraction 0..1."""

    time_usec: int  # echoes the IMU sample this command answers
    controls: Vec4
    output: str = "motors"


def within(values, bound: float) -> bool:
    """Every value finite and in -bound..bound (NaN fails v == v; inf fails the bound)."""
    return all(v == v and -bound <= v <= bound for v in values)


@law
def fractions_valid(c) -> bool:
    """Four rotor thrust fractions, each finite and in 0..1 (NaN fails v == v); the fleet kernel's check too."""
    for j in range(4):
        if not (c[j] == c[j] and 0.0 <= c[j] <= 1.0):
            return False
    return True


def controls_valid(cmd: ActuatorCommand) -> bool:
    """Finite and in range for its format: motors 0..1; torques -1..1 and thrust 0..1."""
    c = cmd.controls
    if len(c) != 4:
        return False
    if cmd.output == "motors":
        return fractions_valid(c)
    return cmd.output == "torques" and within(c, 1.0) and c[3] >= 0.0


@dataclass(frozen=True, slots=True)
class RateTarget:
    """SET_ATTITUDE_TARGET with the attitude ignored: body rates and collective thrust for the
    autopilot's own rate loop (the only low-level offboard path PX4 >= 1.14 and ArduPilot accept)."""

    time_usec: int  # echoes the IMU sample (the message carries whole milliseconds)
    rates_rad_s: Vec3
    thrust: float  # collective, 0..1 of full thrust (4 b w_max^2)


# What a controller accepts from the network as a sensor sample: finite, and inside what a real IMU
# reports (2000 deg/s gyro, 32 g accelerometer, a 16 gauss magnetometer: generous for any airframe).
GYRO_RANGE_RAD_S = 35.0
ACCEL_RANGE_M_S2 = 32 * 9.81
MAG_RANGE_GAUSS = 16.0


def imu_valid(s: ImuSample) -> bool:
    return (
        s.time_usec >= 0
        and within(s.gyro_rad_s, GYRO_RANGE_RAD_S)
        and within(s.accel_m_s2, ACCEL_RANGE_M_S2)
        and within(s.mag_gauss, MAG_RANGE_GAUSS)
    )


def attitude_valid(s: AttitudeSample) -> bool:
    """Euler angles as MAVLink ATTITUDE gives them: roll and yaw in [-pi, pi], pitch in [-pi/2, pi/2]."""
    r, p, y = s.euler_rad
    return within((r, y), 3.1416) and within((p,), 1.5708)
