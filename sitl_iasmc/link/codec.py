"""The one MAVLink codec: core dataclasses <-> MAVLink 2 messages, and whole-datagram parsing.

Floats travel as float32; `link/wire.py` applies exactly that rounding for the in-process path, so a
sample decoded here equals `wire.imu(sample)` bit for bit (a test checks it).
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass, field

from sitl_iasmc.frames import quat_to_euler
from sitl_iasmc.link.mavlink import MAV
from sitl_iasmc.samples import ActuatorCommand, AttitudeSample, ImuSample, RateTarget, TruthState

HIGHRES_IMU_FIELDS = 0x1FF  # xacc..zmag: accel, gyro, mag updated
OUTPUT_GROUP = {"motors": 0, "torques": 0}


def imu_to_msg(s: ImuSample):
    a, g, m = s.accel_m_s2, s.gyro_rad_s, s.mag_gauss
    return MAV.MAVLink_highres_imu_message(
        s.time_usec, a[0], a[1], a[2], g[0], g[1], g[2], m[0], m[1], m[2], 0.0, 0.0, 0.0, 0.0, HIGHRES_IMU_FIELDS, 0
    )


def msg_to_imu(msg) -> ImuSample:
    return ImuSample(
        int(msg.time_usec),
        (msg.xgyro, msg.ygyro, msg.zgyro),
        (msg.xacc, msg.yacc, msg.zacc),
        (msg.xmag, msg.ymag, msg.zmag),
    )


def attitude_to_msg(s: AttitudeSample, rates=(0.0, 0.0, 0.0)):
    e = s.euler_rad
    return MAV.MAVLink_attitude_message(s.time_usec // 1000, e[0], e[1], e[2], rates[0], rates[1], rates[2])


def msg_to_attitude(msg) -> AttitudeSample:
    return AttitudeSample(int(msg.time_boot_ms) * 1000, (msg.roll, msg.pitch, msg.yaw))


def truth_to_msg(s: TruthState):
    """HIL_STATE_QUATERNION, as simulators send ground truth (position in 1e-7 deg / mm unused: 0)."""
    v = s.velocity_ned_m_s
    w = s.rates_rad_s
    return MAV.MAVLink_hil_state_quaternion_message(
        s.time_usec,
        list(s.quaternion),
        w[0],
        w[1],
        w[2],
        0,
        0,
        int(round(-s.position_ned_m[2] * 1000)),
        _i16(v[0] * 100),
        _i16(v[1] * 100),
        _i16(v[2] * 100),
        0,
        0,
        0,
        0,
        0,
    )


def attitude_quaternion_to_msg(s: TruthState):
    q, w = s.quaternion, s.rates_rad_s
    return MAV.MAVLink_attitude_quaternion_message(
        s.time_usec // 1000, q[0], q[1], q[2], q[3], w[0], w[1], w[2], [0.0] * 4
    )


def local_position_to_msg(s: TruthState):
    p, v = s.position_ned_m, s.velocity_ned_m_s
    return MAV.MAVLink_local_position_ned_message(s.time_usec // 1000, p[0], p[1], p[2], v[0], v[1], v[2])


def msg_to_truth_euler(msg) -> tuple[float, float, float]:
    return quat_to_euler(tuple(msg.attitude_quaternion))  # type: ignore[arg-type]


def command_to_msg(cmd: ActuatorCommand, target_system: int, target_component: int):
    controls = list(cmd.controls) + [0.0] * (8 - len(cmd.controls))
    return MAV.MAVLink_set_actuator_control_target_message(
        cmd.time_usec, OUTPUT_GROUP[cmd.output], target_system, target_component, controls
    )


def msg_to_command(msg, output: str = "motors") -> ActuatorCommand:
    return ActuatorCommand(int(msg.time_usec), tuple(msg.controls[:4]), output)  # type: ignore[arg-type]


ATTITUDE_IGNORE = 128  # ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE: body rates + thrust only


def rate_target_to_msg(rt: RateTarget, target_system: int, target_component: int):
    r = rt.rates_rad_s
    return MAV.MAVLink_set_attitude_target_message(
        rt.time_usec // 1000,
        target_system,
        target_component,
        ATTITUDE_IGNORE,
        [1.0, 0.0, 0.0, 0.0],
        r[0],
        r[1],
        r[2],
        rt.thrust,
    )


def msg_to_rate_target(msg) -> RateTarget:
    return RateTarget(
        int(msg.time_boot_ms) * 1000, (msg.body_roll_rate, msg.body_pitch_rate, msg.body_yaw_rate), msg.thrust
    )


def _i16(v: float) -> int:
    if not math.isfinite(v):
        return 0
    return max(-32768, min(32767, int(round(v))))


ANNOUNCED_SOURCES_MAX = 16  # STATUSTEXTs about signing rejects: one per source, this many sources at most


@dataclass
class ParseStats:
    datagrams: int = 0
    messages: int = 0
    bad_datagrams: int = 0  # undecodable bytes, bad CRC, missing / wrong / replayed signature
    unknown_messages: int = 0  # well-formed frames with a message id the common dialect lacks: dropped
    errors: list[str] = field(default_factory=list)  # the last few reasons, for logs
    # signing rejects by claimed source (sysid, compid) and reason: unsigned | wrong key | replayed
    signing_rejects: dict[tuple[int, int], dict[str, int]] = field(default_factory=dict)
    to_announce: list[str] = field(default_factory=list)  # one line per new source, taken by the process

    def note(self, reason: str) -> None:
        self.bad_datagrams += 1
        self.errors = (self.errors + [reason])[-10:]

    def note_signing(self, source: tuple[int, int], reason: str) -> None:
        per = self.signing_rejects.get(source)
        if per is None:
            n = len(self.signing_rejects)
            per = self.signing_rejects[source] = {}
            if n < ANNOUNCED_SOURCES_MAX:
                self.to_announce.append(f"Signing: rejected {reason} msg from {source[0]}:{source[1]}")
            elif n == ANNOUNCED_SOURCES_MAX:
                self.to_announce.append("Signing: more sources rejected, counted only")
        per[reason] = per.get(reason, 0) + 1

    def take_announcements(self) -> list[str]:
        """The signing-reject lines not yet told (each source once), emptied."""
        lines, self.to_announce = self.to_announce, []
        return lines

    def signing_summary(self) -> str:
        """'1:191 unsigned 3, replayed 2; 7:7 wrong-key 1' (for the log at exit)."""
        return "; ".join(
            f"{a}:{b} " + ", ".join(f"{r} {n}" for r, n in per.items()) for (a, b), per in self.signing_rejects.items()
        )

    @property
    def signing_rejected(self) -> int:
        return sum(sum(v.values()) for v in self.signing_rejects.values())


class DatagramParser:
    """Parses one whole UDP datagram at a time with a pymavlink MAVLink object.

    The parser state is cleared before each datagram so a truncated or garbled one cannot leak bytes
    into the next; bad bytes are counted, never raised.
    """

    def __init__(self, mav, signing_key: bytes | None = None):
        self.mav = mav
        self.mav.robust_parsing = True
        self.stats = ParseStats()
        self._key = signing_key

    def parse(self, data: bytes) -> list:
        """The messages in one datagram, or none: a datagram with any undecodable bytes is dropped whole
        and counted once as bad. Its frames belong together (an IMU sample and the attitude measured at
        that instant): half a damaged datagram would make a lockstep step differ from the clean one, where
        dropping it makes the sender resend it whole."""
        mav = self.mav
        mav.buf = bytearray()
        mav.buf_index = 0
        mav.expected_length = MAV.HEADER_LEN_V1 + 2
        mav.have_prefix_error = False
        self.stats.datagrams += 1
        try:
            msgs = mav.parse_buffer(data) or []
        except Exception as exc:  # noqa: BLE001 - pymavlink raises several types on malformed input
            self.stats.note(f"{type(exc).__name__}: {exc}")
            return []
        good, reasons = [], []
        for m in msgs:
            if m.get_type() == "BAD_DATA":
                reason = getattr(m, "reason", "")
                reasons.append(f"bad data: {reason}")
                if reason == "Invalid signature" and self._key is not None:
                    self._classify(bytes(m.data))
            elif isinstance(m, MAV.MAVLink_unknown):
                self.stats.unknown_messages += 1
            else:
                good.append(m)
        if mav.buf_len() > 0:
            reasons.append(f"{mav.buf_len()} trailing bytes")
        if reasons:
            self.stats.note("; ".join(reasons))
            return []
        self.stats.messages += len(good)
        return good

    def _classify(self, frame: bytes) -> None:
        """Why a frame failed the signature check: none, another key, or ours on an old timestamp."""
        if len(frame) < 12 or frame[0] != MAV.PROTOCOL_MARKER_V2:
            return
        source = (frame[5], frame[6])
        if not frame[2] & MAV.MAVLINK_IFLAG_SIGNED:
            self.stats.note_signing(source, "unsigned")
            return
        ours = hashlib.sha256(self._key + frame[:-6]).digest()[:6] == frame[-6:]
        self.stats.note_signing(source, "replayed" if ours else "wrong-key")
