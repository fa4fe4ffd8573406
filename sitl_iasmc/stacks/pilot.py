"""The pilot of a stack flown in angle mode (pure): the scenario's reference as stick targets.

Roll and pitch: the reference's angles themselves (angle mode holds the angle the stick asks for). Yaw:
angle mode's yaw stick asks for a rate, so the pilot asks for the reference's yaw rate and closes the yaw
angle with a proportional term on the attitude the firmware is given (K_YAW). Thrust: as our companion
controller does, the hover thrust over cos(roll) cos(pitch) of that attitude, plus a vertical-speed term
on the truth (K_VZ: a pilot's thumb holding height; the attitude study has no altitude sensor in the
loop). These are the pilot's, documented, not the firmware's.
"""

from __future__ import annotations

import math

from sitl_iasmc.frames import Vec3, wrap_pi
from sitl_iasmc.reference import AttitudeSetpoint

K_YAW = 2.0  # 1/s: yaw rate asked per radian of yaw error
K_VZ = 1.0  # 1/s: acceleration (m/s^2) asked per m/s of sinking


def angle_mode_targets(
    sp: AttitudeSetpoint, attitude: Vec3, sink_m_s: float, mass_kg: float, gravity: float
) -> tuple[float, float, float, float]:
    """(roll deg, pitch deg, yaw rate deg/s, thrust N) for the setpoint, given the attitude the firmware
    sees and the vehicle's sinking speed (NED z velocity)."""
    yaw_rate = sp.eta_dot[2] + K_YAW * wrap_pi(sp.eta[2] - attitude[2])
    tilt = max(math.cos(attitude[0]) * math.cos(attitude[1]), 0.5)
    thrust = mass_kg * (gravity + K_VZ * sink_m_s) / tilt
    return math.degrees(sp.eta[0]), math.degrees(sp.eta[1]), math.degrees(yaw_rate), thrust
