"""Our vehicle as ArduPilot SITL's physics, its JSON backend (`vehicle --physics-for ardupilot`).

As ArduPilot's libraries/SITL/SIM_JSON.cpp and libraries/SITL/examples/JSON/ describe it:
- the physics binds UDP 9002 (+ 10 x instance) and answers each servo packet to its sender's address;
- a servo packet is `uint16 magic, uint16 frame_rate, uint32 frame_count, uint16 pwm[16]` (magic 18458,
  40 bytes) or pwm[32] (magic 29569, 72 bytes), little endian;
- each new frame_count steps the physics once and gets one reply: "\\n" + JSON + "\\n" in one datagram,
  compact (SIM_JSON's parser finds a key and reads its value two characters on, and older ones read
  vectors with sscanf "[%f, %f, %f]"-style patterns: no spaces), never NaN: `timestamp` (s, ours),
  `imu.gyro` (FRD rad/s), `imu.accel_body` (FRD specific force m/s^2, level at rest (0, 0, -g)),
  `position` (NED m from home), `velocity` (NED m/s), `quaternion` (w, x, y, z body to NED);
- a repeated frame_count (ArduPilot resends after about 1 s without a reply) gets the same reply again
  without a step; a lower one means ArduPilot restarted: the flight starts over;
- pwm[0..3] are the quad X motors (FRAME_CLASS 1, FRAME_TYPE 1): front right CCW, rear left CCW, front
  left CW, rear right CW; 1000..2000 us is 0..1 (0: a channel ArduPilot does not drive).
We step our physics_dt-sized control step per frame (frame_rate is ArduPilot's wish; the JSON backend
lets the physics keep its own, and ArduPilot's clock follows our timestamps). Until a motor output rises
above idle (ArduPilot armed and spinning) the vehicle stands still; then the scenario's flight starts.
"""

from __future__ import annotations

import json
import math
import socket
import struct
import time
from collections.abc import Callable
from dataclasses import dataclass

from sitl_iasmc.params import Params
from sitl_iasmc.reference import HarmonicReference
from sitl_iasmc.samples import ActuatorCommand
from sitl_iasmc.stacks import StackError, layout
from sitl_iasmc.stacks.record import StackRecorder
from vehicle.model import VehicleModel

PORT = 9002
STEP_S = 0.001
SERVO16 = struct.Struct("<HHI16H")
SERVO32 = struct.Struct("<HHI32H")
MAGIC16, MAGIC32 = 18458, 29569
LAYOUT: layout.Layout = ((1, 1, 1), (-1, -1, 1), (1, -1, -1), (-1, 1, -1))  # quad X Motor1..4
SPINNING = 0.05  # a motor output above this (of 0..1) means ArduPilot armed and spins its motors
SILENT_S = 5.0  # no servo packet for this long after the flight began: ArduPilot stopped
NAME = "ardupilot"


@dataclass(frozen=True)
class ServoPacket:
    frame_rate: int
    frame_count: int
    pwm: tuple[int, ...]


def parse_servo(data: bytes) -> ServoPacket | None:
    """A servo packet, or None for anything else (wrong size or magic)."""
    if len(data) == SERVO16.size:
        magic, rate, count, *pwm = SERVO16.unpack(data)
        return ServoPacket(rate, count, tuple(pwm)) if magic == MAGIC16 else None
    if len(data) == SERVO32.size:
        magic, rate, count, *pwm = SERVO32.unpack(data)
        return ServoPacket(rate, count, tuple(pwm)) if magic == MAGIC32 else None
    return None


def outputs(pwm: tuple[int, ...]) -> tuple[float, float, float, float]:
    """The four motors' outputs 0..1 (pwm 1000..2000 us; 0 or below 1000: off)."""
    return tuple(min(1.0, max(0.0, (p - 1000) / 1000.0)) if p >= 1000 else 0.0 for p in pwm[:4])  # type: ignore[return-value]


def reply(t_s: float, gyro, accel, position, velocity, quaternion) -> bytes:
    """One JSON frame, as SIM_JSON parses it."""
    for v in (t_s, *gyro, *accel, *position, *velocity, *quaternion):
        if not math.isfinite(v):
            raise ValueError("a JSON frame of ArduPilot's cannot carry NaN or infinity")
    doc = {
        "timestamp": round(t_s, 9),
        "imu": {"gyro": list(gyro), "accel_body": list(accel)},
        "position": list(position),
        "velocity": list(velocity),
        "quaternion": list(quaternion),
    }
    return ("\n" + json.dumps(doc, separators=(",", ":")) + "\n").encode()


@dataclass
class JsonStats:
    frames: int = 0
    replies: int = 0
    repeats: int = 0  # frame_count seen again (a resend): the same reply, no step
    restarts: int = 0  # frame_count went down: ArduPilot restarted, the flight started over
    bad: int = 0  # datagrams that were not a servo packet


class ArduPilotPhysics:
    def __init__(
        self, params: Params, seed: int, instance: int = 0, say: Callable[[str], None] = print, bind: str = "127.0.0.1"
    ):
        sc = params.scenario
        if abs(sc.control_dt_s - STEP_S) > 1e-12:
            raise StackError(f"our ArduPilot physics steps {STEP_S * 1e3:g} ms: scenario.control_dt_s must be {STEP_S}")
        self.params, self.seed, self.say = params, seed, say
        self.order = layout.rotor_order(params.airframe.frame, LAYOUT, "ArduPilot's quad X (FRAME_TYPE 1)")
        self.port, self.bind = PORT + 10 * instance, bind
        self.reference = HarmonicReference(params.reference)
        self.steps_total = int(round(sc.duration_s / STEP_S))
        self.stats = JsonStats()
        self.ended = ""
        self.wall_s = 0.0
        self._start_flight()

    def _start_flight(self) -> None:
        self.vehicle = VehicleModel(self.params, self.seed)
        self.recorder = StackRecorder(self.params, self.seed, STEP_S, NAME)
        self.flying = False
        self.t_s = 0.0
        self.last_count: int | None = None
        self.last_reply: bytes | None = None

    def serve(self, stop: Callable[[], bool] = lambda: False) -> None:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
            try:
                sock.bind((self.bind, self.port))
            except OSError as exc:
                raise StackError(
                    f"UDP {self.port} (ArduPilot's JSON physics port) is in use ({exc.strerror})"
                ) from None
            sock.settimeout(0.5)
            self.say(f"ArduPilot JSON physics on UDP {self.bind}:{self.port} (arducopter --model JSON:127.0.0.1)")
            start, last_packet = None, time.monotonic()
            while not stop():
                try:
                    data, peer = sock.recvfrom(256)
                except TimeoutError:
                    if self.flying and time.monotonic() - last_packet > SILENT_S:
                        self.ended = f"ArduPilot sent nothing for {SILENT_S:g} s"
                        break
                    continue
                last_packet = time.monotonic()
                packet = parse_servo(data)
                if packet is None:
                    self.stats.bad += 1
                    continue
                answer = self.frame(packet)
                if answer is not None:
                    sock.sendto(answer, peer)
                    self.stats.replies += 1
                if self.flying and start is None:
                    start = time.monotonic()
                if self.ended:
                    break
            if start is not None:
                self.wall_s = time.monotonic() - start
        self.ended = self.ended or "stopped"

    def frame(self, p: ServoPacket) -> bytes | None:
        """The reply to one servo packet (stepping the physics if it is a new frame)."""
        self.stats.frames += 1
        if self.last_count is not None and p.frame_count == self.last_count:
            self.stats.repeats += 1
            return self.last_reply
        if self.last_count is not None and p.frame_count < self.last_count:
            self.stats.restarts += 1
            self.say("ArduPilot restarted (its frame count went down): the flight starts over")
            self._start_flight()
        self.last_count = p.frame_count
        motors = outputs(p.pwm)
        v = self.vehicle
        if not self.flying and max(motors) > SPINNING:
            self.flying = True
            self.say(f"ArduPilot spins its motors at its t = {self.t_s:.3f} s: the flight starts")
        if self.flying:  # the outputs answer the state last sent: they drive the rotors over this step
            truth, bias, gyro = self._sent
            v.actuate(ActuatorCommand(v.time_usec, layout.thrust_fractions(motors, self.order), "motors"))
            v.advance()
            self.recorder.add(
                truth, bias, v.applied_wrench, self.reference.at(truth.time_usec * 1e-6).eta, gyro, motors
            )
            imu, _, truth = v.sense()
            accel, gyro = imu.accel_m_s2, imu.gyro_rad_s
            self._sent = (truth, v.gyro.total_bias, gyro)
            if len(self.recorder) >= self.steps_total:
                self.ended = "the scenario's duration"
        else:  # on its stand
            truth = v.truth()
            accel, gyro = (0.0, 0.0, -self.params.airframe.gravity_m_s2), (0.0, 0.0, 0.0)
            self._sent = (truth, v.gyro.total_bias, gyro)
        self.t_s += STEP_S
        self.last_reply = reply(self.t_s, gyro, accel, truth.position_ned_m, truth.velocity_ned_m_s, truth.quaternion)
        return self.last_reply

    def results(self):
        flight = {"completed": len(self.recorder) >= self.steps_total, "failsafe_steps": 0}
        link = {"repeats": self.stats.repeats, "restarts": self.stats.restarts, "bad_packets": self.stats.bad}
        rec, run = self.recorder.results("lockstep", self.wall_s, link, flight)
        run["stack"] = {
            "firmware": "ArduPilot (its SITL JSON backend)",
            "interface": f"UDP {self.port}, one JSON frame per servo packet, {1 / STEP_S:g} Hz steps",
            "ended_by": self.ended,
            "messages": vars(self.stats),
        }
        return rec, run
