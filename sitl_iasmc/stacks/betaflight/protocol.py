"""Betaflight 4.6 SITL's packets, frames and sticks, as its source defines them (pure: no sockets).

Packets (src/platform/SIMULATOR/target/SITL/target.h; none packed, little endian on x86-64):
- `fdm_packet`, ours -> UDP 9003: timestamp s, gyro rpy[3] rad/s, accelerometer xyz[3] m/s^2,
  orientation quaternion wxyz[4], velocity xyz[3], position xyz[3], pressure Pa: 18 doubles, 144 bytes;
- `rc_packet`, ours -> UDP 9004: timestamp s, 16 channels uint16 (1000..2000 us): 40 bytes;
- `servo_packet`, the firmware's -> UDP 9002: motor_speed[4] float32 0..1: 16 bytes, one per state
  packet it took (sitl.c's updateLock).
The firmware's serial port UART1 (MSP and the CLI) is TCP 5761.

Frames (sitl.c updateState, imu.c): Betaflight negates the packet's pitch and yaw rates into its own FLU
body frame and the accelerometer into a specific force, and takes the attitude from the packet (SITL
compiles no attitude estimator): so it gets our FRD body rates as they are, the FRD-to-NED quaternion
as it is, and (-fx, fy, fz) of our FRD specific force (level at rest: (0, 0, -g)). Its angles: roll
positive right wing down, pitch positive nose down (the opposite of ours), yaw a heading.

Motors (sitl.c pwmCompleteMotorUpdate, mixer_init.c): motor_speed[0..3] are, for QUADX, front right,
rear left, front left, rear right, and for QUADP right, left, front, rear; disarmed 0, armed at least
0.055 (motor_idle 5.5 %), at most 1.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass

FDM = struct.Struct("<18d")
RC = struct.Struct("<d16H")
SERVO = struct.Struct("<4f")
STATE_PORT, MOTOR_PORT, RC_PORT, CLI_PORT = 9003, 9002, 9004, 5761

IDLE = 0.055  # the armed motors' least output (motor_idle 550 of 10,000)
THROTTLE_MIN_US, THROTTLE_MAX_US = 1050, 2000  # min_check and the stick's top: the throttle range
ARM_AUX, ARM_US = 4, 1800  # AUX1 (channel 5) above 1700 arms (the `aux 0 0 0 1700 2100 0 0` line)
STICK_RATE_DEG_S = 200.0  # rc_rate = srate = 20 on every axis: sticks linear, full deflection 200 deg/s
YAW_RATE_MAX_DEG_S = STICK_RATE_DEG_S

# (x, y, spin) of each motor_speed index in FRD, spin +1 counter-clockwise seen from above: the firmware's
# mixer as we configure it (QUADX default spins; QUADP with yaw_motors_reversed ON, which gives ours)
LAYOUTS = {
    "x": ((1, 1, 1), (-1, -1, 1), (1, -1, -1), (-1, 1, -1)),
    "plus": ((0, 1, -1), (0, -1, -1), (1, 0, 1), (-1, 0, 1)),
}
MIXERS = {"x": ("QUADX", "OFF"), "plus": ("QUADP", "ON")}  # mixer, yaw_motors_reversed


@dataclass(frozen=True)
class Sticks:
    """What the pilot's sticks mean with our configuration: angle mode's angle at full deflection."""

    angle_limit_deg: int

    def channels(self, roll_deg: float, pitch_deg: float, yaw_rate_deg_s: float, throttle: float, armed: bool):
        """The 16 channels for our FRD attitude targets (roll right wing down, pitch nose up, yaw rate
        nose right) and a throttle of 0..1 of the stick's range; AUX1 high arms."""
        lim = float(self.angle_limit_deg)
        ch = [1500] * 16
        ch[0] = _us(1500.0 + 500.0 * roll_deg / lim)
        ch[1] = _us(1500.0 - 500.0 * pitch_deg / lim)  # Betaflight's pitch is nose down
        ch[2] = 1000 if throttle <= 0.0 else _us(THROTTLE_MIN_US + throttle * (THROTTLE_MAX_US - THROTTLE_MIN_US))
        ch[3] = _us(1500.0 + 500.0 * yaw_rate_deg_s / YAW_RATE_MAX_DEG_S)
        ch[ARM_AUX] = ARM_US if armed else 1000
        return ch


def _us(v: float) -> int:
    return int(min(2000, max(1000, round(v))))


def throttle_for(motor: float) -> float:
    """The throttle stick (0..1 of its range) whose motor output before mixing is `motor` (0..1): the
    firmware's linear throttle, from motor_idle to full."""
    return min(1.0, max(0.0, (motor - IDLE) / (1.0 - IDLE)))


def state_packet(t_s: float, rates_frd, specific_force_frd, quat_frd_to_ned, pressure_pa: float) -> bytes:
    fx, fy, fz = specific_force_frd
    n = math.sqrt(sum(q * q for q in quat_frd_to_ned))  # the firmware does not normalise it
    q = tuple(v / n for v in quat_frd_to_ned)
    return FDM.pack(t_s, *rates_frd, -fx, fy, fz, *q, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, pressure_pa)


def rc_packet(t_s: float, channels) -> bytes:
    return RC.pack(t_s, *channels)


def motors(data: bytes) -> tuple[float, float, float, float] | None:
    """The four motor outputs of a servo packet, or None if it is not one (size, NaN, out of 0..1)."""
    if len(data) != SERVO.size:
        return None
    m = SERVO.unpack(data)
    if not all(v == v and 0.0 <= v <= 1.0 for v in m):
        return None
    return m  # type: ignore[return-value]


def config_lines(frame: str, angle_limit_deg: int) -> list[str]:
    """The CLI lines that set the firmware up for our flight (then `save`, which writes eeprom.bin)."""
    mixer, reversed_ = MIXERS[frame]
    lines = [
        f"mixer {mixer}",
        f"set yaw_motors_reversed = {reversed_}",
        "aux 0 0 0 1700 2100 0 0",  # ARM on AUX1
        "aux 1 1 1 900 2100 0 0",  # ANGLE always (AUX2's whole range)
        "set runaway_takeoff_prevention = OFF",
        "set pwr_on_arm_grace = 0",
        "set small_angle = 180",
        # its PID loop at our state rate, 1 kHz (its 8 kHz gyro task sees each sample 8 times): one PID step
        # per gyro sample, as the PID's fixed dT assumes, and CPU left for the rest of its tasks
        "set pid_process_denom = 8",
        f"set angle_limit = {angle_limit_deg}",
    ]
    rate = int(STICK_RATE_DEG_S / 10)
    for axis in ("roll", "pitch", "yaw"):  # centre rate = max rate: linear sticks
        lines += [f"set {axis}_rc_rate = {rate}", f"set {axis}_srate = {rate}", f"set {axis}_expo = 0"]
    return lines


def angle_limit_for(amplitudes_deg) -> int:
    """angle_limit for a reference of these roll, pitch amplitudes: 1.5x the larger, 10..80 (its range)."""
    return int(min(80, max(10, math.ceil(1.5 * max(abs(a) for a in amplitudes_deg)))))
