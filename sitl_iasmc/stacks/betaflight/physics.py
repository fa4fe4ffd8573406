"""Our vehicle as Betaflight SITL's simulator: its state packets out, its motor packets in.

Each physics step (scenario.physics_dt_s) the vehicle senses and sends one state packet to UDP 9003:
the gyro sample (noise, bias and drift as in every flight), the specific force, the attitude its
attitude sensor measured last (truth plus its noise, at its rate, held between samples: the firmware
takes the simulator's attitude, having no estimator in SITL) and the standard-atmosphere pressure at its
altitude. The firmware answers one motor packet per state packet, at its next PID step; the answer to
step k's state drives the rotors from step k + 1 (a sample of latency, as on a real flight controller)
behind our actuator delay. The firmware is not lockstepped (its clock is the wall clock scaled by the
rate of our timestamps), so the loop keeps real time: a reply that has not come by the next step's
deadline is a miss, and the rotors hold their last command.
"""

from __future__ import annotations

import math
import socket
import time
from dataclasses import dataclass, field

from sitl_iasmc.frames import euler_to_quat
from sitl_iasmc.samples import ActuatorCommand
from sitl_iasmc.stacks import StackError, layout
from sitl_iasmc.stacks.betaflight import protocol
from vehicle.model import VehicleModel

HOST = "127.0.0.1"
SEA_LEVEL_PA = 101325.0


def pressure_pa(altitude_m: float) -> float:
    """The standard atmosphere's pressure at altitude_m (troposphere)."""
    return SEA_LEVEL_PA * (1.0 - 2.25577e-5 * altitude_m) ** 5.25588


class PortInUse(StackError):
    """A port the firmware talks to is held by something else (another simulator, another firmware)."""


@dataclass
class LinkStats:
    sent: int = 0
    replies: int = 0
    missed: int = 0  # state packets not answered by the next one's deadline
    late: int = 0  # of those, answered later (the answer drives the rotors one step later)
    bad: int = 0  # datagrams on the motor port that were not a motor packet (size, NaN, out of 0..1)
    deadline_misses: int = 0  # steps that began after their wall-clock time had passed
    latency_us: list[float] = field(default_factory=list)

    def summary(self) -> dict:
        lat = sorted(self.latency_us)

        def q(p: float) -> float | None:
            return round(lat[min(len(lat) - 1, int(p * len(lat)))], 1) if lat else None

        return {
            "state_packets": self.sent,
            "motor_replies": self.replies,
            "missed_replies": self.missed,
            "late_replies": self.late,
            "bad_packets": self.bad,
            "deadline_misses": self.deadline_misses,
            "reply_latency_us_p50": q(0.5),
            "reply_latency_us_p99": q(0.99),
        }


class BetaflightLink:
    """The three UDP flows with the firmware on 127.0.0.1 (its ports are fixed in its source)."""

    def __init__(self) -> None:
        self.motors_in = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.motors_in.bind((HOST, protocol.MOTOR_PORT))
        except OSError as exc:
            self.motors_in.close()
            raise PortInUse(
                f"UDP {protocol.MOTOR_PORT} (Betaflight's motor output) is in use: another simulator is running ({exc.strerror})"
            ) from None
        self.out = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.stats = LinkStats()
        self._sent = 0.0

    def close(self) -> None:
        self.motors_in.close()
        self.out.close()

    def drain(self) -> None:
        self.motors_in.setblocking(False)
        try:
            while True:
                self.motors_in.recv(64)
        except (BlockingIOError, OSError):
            pass

    def rc(self, t_s: float, channels) -> None:
        self.out.sendto(protocol.rc_packet(t_s, channels), (HOST, protocol.RC_PORT))

    def late(self):
        """The newest motor packet that came after its deadline (still the firmware's latest word), or None."""
        newest = None
        self.motors_in.setblocking(False)
        try:
            while True:
                m = protocol.motors(self.motors_in.recv(64))
                if m is None:
                    self.stats.bad += 1
                else:
                    newest = m
                    self.stats.late += 1
        except (BlockingIOError, OSError):
            pass
        return newest

    def send_state(self, packet: bytes) -> None:
        self._sent = time.monotonic()
        self.out.sendto(packet, (HOST, protocol.STATE_PORT))
        self.stats.sent += 1

    def await_reply(self, deadline: float):
        """The motor packet answering the last state packet, waited for until `deadline` (monotonic)."""
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                self.stats.missed += 1
                return None
            self.motors_in.settimeout(left)
            try:
                data = self.motors_in.recv(64)
            except TimeoutError:
                continue
            except OSError:
                self.stats.missed += 1
                return None
            m = protocol.motors(data)
            if m is None:
                self.stats.bad += 1
                continue
            self.stats.replies += 1
            self.stats.latency_us.append((time.monotonic() - self._sent) * 1e6)
            return m


class VehicleForBetaflight:
    """The vehicle's side of each step: what it sends, and what it does with the firmware's answer."""

    def __init__(self, vehicle: VehicleModel, frame: str):
        self.vehicle = vehicle
        self.order = layout.rotor_order(frame, protocol.LAYOUTS[frame], "Betaflight (as configured)")
        self.attitude = vehicle.truth().euler_rad  # the last attitude measurement (the first sample replaces it)
        self.rejected = 0

    def sense(self, t_s: float):
        """(the state packet at firmware time t_s, imu, truth, bias_true) for the vehicle as it is now."""
        imu, att, truth = self.vehicle.sense()
        if att is not None:
            self.attitude = att.euler_rad
        bias_true = self.vehicle.gyro.total_bias
        q = euler_to_quat(*self.attitude)
        packet = protocol.state_packet(t_s, imu.gyro_rad_s, imu.accel_m_s2, q, pressure_pa(-truth.position_ned_m[2]))
        return packet, imu, truth, bias_true

    def actuate(self, outputs) -> None:
        v = self.vehicle
        cmd = ActuatorCommand(v.time_usec, layout.thrust_fractions(outputs, self.order), "motors")
        if not v.actuate(cmd):
            self.rejected += 1


def rest_packet(t_s: float, euler, gravity: float) -> bytes:
    """A state packet of the vehicle held still on a stand (before the flight starts)."""
    return protocol.state_packet(t_s, (0.0, 0.0, 0.0), (0.0, 0.0, -gravity), euler_to_quat(*euler), SEA_LEVEL_PA)


def fraction_of_speed(thrust_n: float, thrust_coeff: float, speed_max: float) -> float:
    """The motor output u that gives each of four rotors a quarter of thrust_n (w = u w_max)."""
    return math.sqrt(max(thrust_n, 0.0) / (4.0 * thrust_coeff)) / speed_max
