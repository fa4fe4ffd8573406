"""What crossing the wire does to a value: MAVLink carries floats as IEEE float32.

The in-process simulation passes every sample and command through these functions, so it sees
bit for bit what a socket would deliver, and a lockstep two-process run can reproduce it exactly.
"""

from __future__ import annotations

import struct

from sitl_iasmc.frames import quat_to_euler
from sitl_iasmc.samples import ActuatorCommand, AttitudeSample, ImuSample, TruthState, Vec3, Vec4

_F3 = struct.Struct("<3f")
_F4 = struct.Struct("<4f")


def f32x3(v: Vec3) -> Vec3:
    return _F3.unpack(_F3.pack(*v))


def f32x4(v: Vec4) -> Vec4:
    return _F4.unpack(_F4.pack(*v))


def imu(sample: ImuSample) -> ImuSample:
    return ImuSample(sample.time_usec, f32x3(sample.gyro_rad_s), f32x3(sample.accel_m_s2), f32x3(sample.mag_gauss))


def attitude(sample: AttitudeSample) -> AttitudeSample:
    # ATTITUDE carries time_boot_ms: the wire keeps whole milliseconds.
    return AttitudeSample((sample.time_usec // 1000) * 1000, f32x3(sample.euler_rad))


def command(cmd: ActuatorCommand) -> ActuatorCommand:
    return ActuatorCommand(cmd.time_usec, f32x4(cmd.controls), cmd.output)


def truth_euler(truth: TruthState) -> Vec3:
    """What a controller fed ground truth gets: HIL_STATE_QUATERNION's float32 quaternion, as Euler."""
    return quat_to_euler(f32x4(truth.quaternion))
