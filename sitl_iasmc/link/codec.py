"""The one MAVLink codec: core and typed dataclasses <-> MAVLink 2 messages, and whole-datagram parsing.

`encode(item)` and `decode(msg)` convert the typed messages of `sitl_iasmc/messages.py` (what the
processes and their pure logic speak); the sample functions below convert the core samples directly.

Floats travel as float32; `link/wire.py` applies exactly that rounding for the in-process path, so a
sample decoded here equals `wire.imu(sample)` bit for bit (a test checks it).
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass, field

from sitl_iasmc import messages as m
from sitl_iasmc.frames import quat_to_euler
from sitl_iasmc.link.mavlink import MAV
from sitl_iasmc.samples import ActuatorCommand, AttitudeSample, ImuSample, TruthState

HIGHRES_IMU_FIELDS = 0x1FF  # xacc..zmag: accel, gyro, mag updated
OUTPUT_GROUP = {"motors": 0, "torques": 0}


def imu_to_msg(s: ImuSample):
    a, g, b = s.accel_m_s2, s.gyro_rad_s, s.mag_gauss
    return MAV.MAVLink_highres_imu_message(
        s.time_usec, a[0], a[1], a[2], g[0], g[1], g[2], b[0], b[1], b[2], 0.0, 0.0, 0.0, 0.0, HIGHRES_IMU_FIELDS, 0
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
    return _enc_hil_state(m.HilStateQuaternion.of(s))


def msg_to_truth_euler(msg) -> tuple[float, float, float]:
    return quat_to_euler(tuple(msg.attitude_quaternion))  # type: ignore[arg-type]


def command_to_msg(cmd: ActuatorCommand, target_system: int, target_component: int):
    controls = list(cmd.controls) + [0.0] * (8 - len(cmd.controls))
    return MAV.MAVLink_set_actuator_control_target_message(
        cmd.time_usec, OUTPUT_GROUP[cmd.output], target_system, target_component, controls
    )


def msg_to_command(msg, output: str = "motors") -> ActuatorCommand:
    return ActuatorCommand(int(msg.time_usec), tuple(msg.controls[:4]), output)  # type: ignore[arg-type]


def _i16(v: float) -> int:
    if not math.isfinite(v):
        return 0
    return max(-32768, min(32767, int(round(v))))


# --- typed messages (sitl_iasmc/messages.py) <-> MAVLink -------------------------------------------


def _text(raw) -> str:
    """A char[] field as text (pymavlink gives str or bytes), without its NUL padding."""
    if isinstance(raw, bytes):
        raw = raw.decode(errors="replace")
    return raw.rstrip("\x00")


def _enc_hil_state(h: m.HilStateQuaternion):
    v, w = h.velocity_ned_m_s, h.rates_rad_s
    return MAV.MAVLink_hil_state_quaternion_message(
        h.time_usec,
        list(h.quaternion),
        w[0],
        w[1],
        w[2],
        0,
        0,
        int(round(-h.position_ned_m[2] * 1000)),
        _i16(v[0] * 100),
        _i16(v[1] * 100),
        _i16(v[2] * 100),
        0,
        0,
        0,
        0,
        0,
    )


def _enc_autopilot_version(v: m.AutopilotVersion):
    z8 = [0] * 8
    return MAV.MAVLink_autopilot_version_message(
        v.capabilities, v.flight_sw_version, 0, 0, 0, z8, z8, z8, 0, 0, v.uid, [0] * 18
    )


def _enc_sys_status(s: m.SysStatus):
    c = [min(max(int(v), 0), 65535) for v in (s.errors_comm, *s.errors_count)]
    return MAV.MAVLink_sys_status_message(
        s.sensors_present, s.sensors_enabled, s.sensors_health, 0, s.voltage_battery_mv, -1, -1, 0, *c
    )


def _controls8(controls) -> list[float]:
    return list(controls) + [0.0] * (8 - len(controls))


_ENCODERS = {
    m.Heartbeat: lambda h: MAV.MAVLink_heartbeat_message(
        h.mav_type, h.autopilot, h.base_mode, h.custom_mode, h.system_status, 3
    ),
    m.StatusText: lambda t: MAV.MAVLink_statustext_message(t.severity, t.text.encode()[: m.STATUSTEXT_MAX], 0, 0),
    m.CommandLong: lambda c: MAV.MAVLink_command_long_message(*c.target, c.command, c.confirmation, *c.params),
    m.CommandAck: lambda a: MAV.MAVLink_command_ack_message(a.command, a.result, 0, 0, *a.target),
    m.AutopilotVersion: _enc_autopilot_version,
    m.ParamRequestList: lambda r: MAV.MAVLink_param_request_list_message(*r.target),
    m.ParamRequestRead: lambda r: MAV.MAVLink_param_request_read_message(*r.target, r.name.encode(), r.index),
    m.ParamSet: lambda p: MAV.MAVLink_param_set_message(*p.target, p.name.encode(), p.value, MAV.MAV_PARAM_TYPE_REAL32),
    m.ParamValue: lambda p: MAV.MAVLink_param_value_message(
        p.name.encode(), float(p.value), MAV.MAV_PARAM_TYPE_REAL32, p.count, p.index
    ),
    m.TimeSync: lambda t: MAV.MAVLink_timesync_message(t.tc1_ns, t.ts1_ns),
    m.SysStatus: _enc_sys_status,
    m.HighresImu: lambda h: imu_to_msg(h.sample),
    m.Attitude: lambda a: attitude_to_msg(a.sample, a.rates_rad_s),
    m.HilStateQuaternion: _enc_hil_state,
    m.AttitudeQuaternion: lambda a: MAV.MAVLink_attitude_quaternion_message(
        a.time_boot_ms, *a.quaternion, *a.rates_rad_s, [0.0] * 4
    ),
    m.LocalPositionNed: lambda p: MAV.MAVLink_local_position_ned_message(
        p.time_boot_ms, *p.position_ned_m, *p.velocity_ned_m_s
    ),
    m.ActuatorControlTarget: lambda a: MAV.MAVLink_set_actuator_control_target_message(
        a.time_usec, a.group, *a.target, _controls8(a.controls)
    ),
    m.SetAttitudeTarget: lambda a: MAV.MAVLink_set_attitude_target_message(
        a.time_boot_ms, *a.target, a.type_mask, list(a.quaternion), *a.body_rates_rad_s, a.thrust
    ),
    m.AttitudeTarget: lambda a: MAV.MAVLink_attitude_target_message(
        a.time_boot_ms, a.type_mask, list(a.quaternion), *a.body_rates_rad_s, a.thrust
    ),
    m.DebugFloatArray: lambda d: MAV.MAVLink_debug_float_array_message(
        d.time_usec, d.name.encode(), d.array_id, list(d.data) + [0.0] * (58 - len(d.data))
    ),
    m.FileTransfer: lambda f: MAV.MAVLink_file_transfer_protocol_message(
        0, *f.target, list(f.payload.ljust(251, b"\0"))
    ),
}


def _enc_hil_sensor(h: m.HilSensor):
    a, g, b = h.accel_m_s2, h.gyro_rad_s, h.mag_gauss
    return MAV.MAVLink_hil_sensor_message(
        h.time_usec, a[0], a[1], a[2], g[0], g[1], g[2], b[0], b[1], b[2], h.abs_pressure_hpa, 0.0,
        h.pressure_alt_m, h.temperature_c, h.fields_updated, h.id,
    )  # fmt: skip


def _enc_hil_gps(h: m.HilGps):
    vn, ve, vd = h.velocity_ned_cm_s
    speed = int(round(math.hypot(vn, ve)))
    cog = int(round(math.degrees(math.atan2(ve, vn)) % 360.0 * 100)) if speed > 0 else 65535
    return MAV.MAVLink_hil_gps_message(
        h.time_usec, h.fix_type, h.lat_e7, h.lon_e7, h.alt_mm, h.eph_cm, h.epv_cm, min(speed, 65535), vn, ve, vd,
        cog, h.satellites, 0, 0,
    )  # fmt: skip


_ENCODERS[m.HilSensor] = _enc_hil_sensor
_ENCODERS[m.HilGps] = _enc_hil_gps
_ENCODERS[m.HilActuatorControls] = lambda h: MAV.MAVLink_hil_actuator_controls_message(
    h.time_usec, list(h.controls) + [0.0] * (16 - len(h.controls)), h.mode, h.flags
)


def encode(item):
    """The MAVLink message for a typed message (sitl_iasmc/messages.py); a MAVLink message as it is."""
    enc = _ENCODERS.get(type(item))
    return enc(item) if enc is not None else item


def _target(msg) -> m.Address:
    return (msg.target_system, msg.target_component)


_DECODERS = {
    MAV.MAVLink_heartbeat_message: lambda x, src: m.Heartbeat(
        x.type, x.autopilot, x.base_mode, x.custom_mode, x.system_status, src
    ),
    MAV.MAVLink_statustext_message: lambda x, src: m.StatusText(_text(x.text), x.severity, src),
    MAV.MAVLink_command_long_message: lambda x, src: m.CommandLong(
        x.command,
        (x.param1, x.param2, x.param3, x.param4, x.param5, x.param6, x.param7),
        _target(x),
        x.confirmation,
        src,
    ),
    MAV.MAVLink_command_ack_message: lambda x, src: m.CommandAck(
        x.command, x.result, (x.target_system, x.target_component), src
    ),
    MAV.MAVLink_autopilot_version_message: lambda x, src: m.AutopilotVersion(
        x.capabilities, x.flight_sw_version, x.uid, src
    ),
    MAV.MAVLink_param_request_list_message: lambda x, src: m.ParamRequestList(_target(x), src),
    MAV.MAVLink_param_request_read_message: lambda x, src: m.ParamRequestRead(
        _text(x.param_id), x.param_index, _target(x), src
    ),
    MAV.MAVLink_param_set_message: lambda x, src: m.ParamSet(_text(x.param_id), x.param_value, _target(x), src),
    MAV.MAVLink_param_value_message: lambda x, src: m.ParamValue(
        _text(x.param_id), x.param_value, x.param_count, x.param_index, src
    ),
    MAV.MAVLink_timesync_message: lambda x, src: m.TimeSync(x.tc1, x.ts1, src),
    MAV.MAVLink_sys_status_message: lambda x, src: m.SysStatus(
        x.onboard_control_sensors_present,
        x.onboard_control_sensors_enabled,
        x.onboard_control_sensors_health,
        x.voltage_battery,
        x.errors_comm,
        (x.errors_count1, x.errors_count2, x.errors_count3, x.errors_count4),
        src,
    ),
    MAV.MAVLink_highres_imu_message: lambda x, src: m.HighresImu(msg_to_imu(x), src),
    MAV.MAVLink_attitude_message: lambda x, src: m.Attitude(
        msg_to_attitude(x), (x.rollspeed, x.pitchspeed, x.yawspeed), src
    ),
    MAV.MAVLink_hil_state_quaternion_message: lambda x, src: m.HilStateQuaternion(
        int(x.time_usec),
        tuple(x.attitude_quaternion),
        (x.rollspeed, x.pitchspeed, x.yawspeed),
        (0.0, 0.0, -x.alt / 1000.0),
        (x.vx / 100.0, x.vy / 100.0, x.vz / 100.0),
        src,
    ),
    MAV.MAVLink_attitude_quaternion_message: lambda x, src: m.AttitudeQuaternion(
        x.time_boot_ms, (x.q1, x.q2, x.q3, x.q4), (x.rollspeed, x.pitchspeed, x.yawspeed), src
    ),
    MAV.MAVLink_local_position_ned_message: lambda x, src: m.LocalPositionNed(
        x.time_boot_ms, (x.x, x.y, x.z), (x.vx, x.vy, x.vz), src
    ),
    MAV.MAVLink_set_actuator_control_target_message: lambda x, src: m.ActuatorControlTarget(
        int(x.time_usec), tuple(x.controls), x.group_mlx, _target(x), src
    ),
    MAV.MAVLink_set_attitude_target_message: lambda x, src: m.SetAttitudeTarget(
        int(x.time_boot_ms),
        x.type_mask,
        tuple(x.q),
        (x.body_roll_rate, x.body_pitch_rate, x.body_yaw_rate),
        x.thrust,
        _target(x),
        src,
    ),
    MAV.MAVLink_attitude_target_message: lambda x, src: m.AttitudeTarget(
        x.time_boot_ms, tuple(x.q), (x.body_roll_rate, x.body_pitch_rate, x.body_yaw_rate), x.thrust, x.type_mask, src
    ),
    MAV.MAVLink_debug_float_array_message: lambda x, src: m.DebugFloatArray(
        int(x.time_usec), _text(x.name), x.array_id, tuple(x.data), src
    ),
    MAV.MAVLink_file_transfer_protocol_message: lambda x, src: m.FileTransfer(bytes(x.payload), _target(x), src),
    MAV.MAVLink_hil_actuator_controls_message: lambda x, src: m.HilActuatorControls(
        int(x.time_usec), tuple(x.controls), x.mode, int(x.flags), src
    ),
    MAV.MAVLink_hil_sensor_message: lambda x, src: m.HilSensor(
        int(x.time_usec),
        (x.xacc, x.yacc, x.zacc),
        (x.xgyro, x.ygyro, x.zgyro),
        (x.xmag, x.ymag, x.zmag),
        x.abs_pressure,
        x.pressure_alt,
        x.temperature,
        x.fields_updated,
        x.id,
        src,
    ),  # fmt: skip
    MAV.MAVLink_hil_gps_message: lambda x, src: m.HilGps(
        int(x.time_usec), x.lat, x.lon, x.alt, (x.vn, x.ve, x.vd), x.eph, x.epv, x.fix_type, x.satellites_visible, src
    ),
}


def decode(msg):
    """The typed message (sitl_iasmc/messages.py) a received MAVLink message carries; `Other` for kinds
    the processes do not read."""
    src = (msg.get_srcSystem(), msg.get_srcComponent())
    dec = _DECODERS.get(type(msg))
    return dec(msg, src) if dec is not None else m.Other(msg.get_type(), src)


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
        for x in msgs:
            if x.get_type() == "BAD_DATA":
                reason = getattr(x, "reason", "")
                reasons.append(f"bad data: {reason}")
                if reason == "Invalid signature" and self._key is not None:
                    self._classify(bytes(x.data))
            elif isinstance(x, MAV.MAVLink_unknown):
                self.stats.unknown_messages += 1
            else:
                good.append(x)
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
