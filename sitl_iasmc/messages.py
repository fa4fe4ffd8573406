"""The MAVLink services the processes use, as plain dataclasses (no pymavlink), the way MAVSDK-Python's
plugins expose them: SI units in the field names, plain ints for enums (`sitl_iasmc.mavconst`).

The processes and their pure logic (autopilot rules, handshake, parameter server, lockstep) take and
return these; `sitl_iasmc/link/codec.py` alone converts them to and from MAVLink messages. `source` is
who sent a received message (system id, component id), filled in by the codec and ignored on sending
(the link's own identity goes out); `target` is who a message is addressed to ((0, 0): everyone).
Each class names its MAVLink message in `kind`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from sitl_iasmc.mavconst import (
    MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
    MAV_MODE_FLAG_SAFETY_ARMED,
    MAV_SEVERITY_INFO,
    MAV_STATE_ACTIVE,
    px4_main_mode,
    px4_sub_mode,
)
from sitl_iasmc.samples import AttitudeSample, ImuSample, TruthState, Vec3, Vec4

Address = tuple[int, int]  # (system id, component id)
ANYONE: Address = (0, 0)
STATUSTEXT_MAX = 50  # characters a STATUSTEXT carries


def addressed_to(target: Address, sysid: int, compid: int) -> bool:
    """MAVLink addressing: 0 is the broadcast system or component."""
    return target[0] in (sysid, 0) and target[1] in (compid, 0)


@dataclass(frozen=True, slots=True)
class Heartbeat:
    kind: ClassVar[str] = "HEARTBEAT"
    mav_type: int
    autopilot: int
    base_mode: int = 0
    custom_mode: int = 0
    system_status: int = MAV_STATE_ACTIVE
    source: Address = ANYONE

    @property
    def armed(self) -> bool:
        return bool(self.base_mode & MAV_MODE_FLAG_SAFETY_ARMED)

    @property
    def custom_mode_enabled(self) -> bool:
        return bool(self.base_mode & MAV_MODE_FLAG_CUSTOM_MODE_ENABLED)

    @property
    def px4_main_mode(self) -> int:
        return px4_main_mode(self.custom_mode)

    @property
    def px4_sub_mode(self) -> int:
        return px4_sub_mode(self.custom_mode)


@dataclass(frozen=True, slots=True)
class StatusText:
    kind: ClassVar[str] = "STATUSTEXT"
    text: str  # cut to STATUSTEXT_MAX bytes on the wire
    severity: int = MAV_SEVERITY_INFO
    source: Address = ANYONE


@dataclass(frozen=True, slots=True)
class CommandLong:
    kind: ClassVar[str] = "COMMAND_LONG"
    command: int
    params: tuple[float, ...] = ()  # param1..param7 (padded with 0.0)
    target: Address = ANYONE
    confirmation: int = 0  # 0 first, then the retry count
    source: Address = ANYONE

    def __post_init__(self):
        if len(self.params) != 7:
            object.__setattr__(self, "params", tuple(self.params[:7]) + (0.0,) * (7 - len(self.params)))

    @property
    def param1(self) -> float:
        return self.params[0]

    @property
    def param2(self) -> float:
        return self.params[1]


@dataclass(frozen=True, slots=True)
class CommandAck:
    kind: ClassVar[str] = "COMMAND_ACK"
    command: int
    result: int
    target: Address = ANYONE  # who sent the command
    source: Address = ANYONE


@dataclass(frozen=True, slots=True)
class AutopilotVersion:
    kind: ClassVar[str] = "AUTOPILOT_VERSION"
    capabilities: int
    flight_sw_version: int = 0
    uid: int = 0
    source: Address = ANYONE


@dataclass(frozen=True, slots=True)
class ParamRequestList:
    kind: ClassVar[str] = "PARAM_REQUEST_LIST"
    target: Address = ANYONE
    source: Address = ANYONE


@dataclass(frozen=True, slots=True)
class ParamRequestRead:
    kind: ClassVar[str] = "PARAM_REQUEST_READ"
    name: str  # empty: read by index
    index: int = -1
    target: Address = ANYONE
    source: Address = ANYONE


@dataclass(frozen=True, slots=True)
class ParamSet:
    kind: ClassVar[str] = "PARAM_SET"
    name: str
    value: float  # every parameter here is REAL32
    target: Address = ANYONE
    source: Address = ANYONE


@dataclass(frozen=True, slots=True)
class ParamValue:
    kind: ClassVar[str] = "PARAM_VALUE"
    name: str
    value: float
    count: int
    index: int
    source: Address = ANYONE


@dataclass(frozen=True, slots=True)
class TimeSync:
    """tc1_ns = 0: a request stamped ts1_ns by the asker; else the answer, tc1_ns on the answerer's clock."""

    kind: ClassVar[str] = "TIMESYNC"
    tc1_ns: int
    ts1_ns: int
    source: Address = ANYONE


@dataclass(frozen=True, slots=True)
class SysStatus:
    kind: ClassVar[str] = "SYS_STATUS"
    sensors_present: int = 0
    sensors_enabled: int = 0
    sensors_health: int = 0
    voltage_battery_mv: int = 0
    errors_comm: int = 0
    errors_count: tuple[int, int, int, int] = (0, 0, 0, 0)  # errors_count1..4 (each process says which)
    source: Address = ANYONE


@dataclass(frozen=True, slots=True)
class HighresImu:
    kind: ClassVar[str] = "HIGHRES_IMU"
    sample: ImuSample
    source: Address = ANYONE


@dataclass(frozen=True, slots=True)
class Attitude:
    """ATTITUDE: the attitude measurement (whole milliseconds on the wire), with the body rates beside it."""

    kind: ClassVar[str] = "ATTITUDE"
    sample: AttitudeSample
    rates_rad_s: Vec3 = (0.0, 0.0, 0.0)
    source: Address = ANYONE


@dataclass(frozen=True, slots=True)
class HilStateQuaternion:
    """Ground truth as simulators send it: only the altitude of the position travels (mm), the velocity
    in cm/s."""

    kind: ClassVar[str] = "HIL_STATE_QUATERNION"
    time_usec: int
    quaternion: Vec4  # (w, x, y, z), body -> NED
    rates_rad_s: Vec3
    position_ned_m: Vec3 = (0.0, 0.0, 0.0)
    velocity_ned_m_s: Vec3 = (0.0, 0.0, 0.0)
    source: Address = ANYONE

    @classmethod
    def of(cls, t: TruthState) -> HilStateQuaternion:
        return cls(t.time_usec, t.quaternion, t.rates_rad_s, t.position_ned_m, t.velocity_ned_m_s)


@dataclass(frozen=True, slots=True)
class HilSensor:
    """HIL_SENSOR, a simulator's IMU to PX4 (SimulatorMavlink.cpp): FRD specific force m/s^2, rates rad/s,
    field gauss, pressure hPa; `fields_updated` says which groups are new (each group only whole);
    `id` 0 drives PX4's clock in lockstep."""

    kind: ClassVar[str] = "HIL_SENSOR"
    time_usec: int
    accel_m_s2: Vec3
    gyro_rad_s: Vec3
    mag_gauss: Vec3
    abs_pressure_hpa: float
    pressure_alt_m: float
    temperature_c: float
    fields_updated: int
    id: int = 0
    source: Address = ANYONE


@dataclass(frozen=True, slots=True)
class HilGps:
    """HIL_GPS: lat/lon in 1e-7 deg, alt in mm, eph/epv (PX4 reads cm), velocities in cm/s NED."""

    kind: ClassVar[str] = "HIL_GPS"
    time_usec: int
    lat_e7: int
    lon_e7: int
    alt_mm: int
    velocity_ned_cm_s: tuple[int, int, int]
    eph_cm: int = 30
    epv_cm: int = 50
    fix_type: int = 3
    satellites: int = 12
    source: Address = ANYONE


@dataclass(frozen=True, slots=True)
class HilActuatorControls:
    """HIL_ACTUATOR_CONTROLS, PX4's outputs to its simulator: motors 0..1; `mode` bit 128 armed, `flags`
    bit 0 lockstep."""

    kind: ClassVar[str] = "HIL_ACTUATOR_CONTROLS"
    time_usec: int
    controls: tuple[float, ...]
    mode: int
    flags: int
    source: Address = ANYONE

    @property
    def armed(self) -> bool:
        return bool(self.mode & MAV_MODE_FLAG_SAFETY_ARMED)


@dataclass(frozen=True, slots=True)
class AttitudeQuaternion:
    kind: ClassVar[str] = "ATTITUDE_QUATERNION"
    time_boot_ms: int
    quaternion: Vec4
    rates_rad_s: Vec3
    source: Address = ANYONE

    @classmethod
    def of(cls, t: TruthState) -> AttitudeQuaternion:
        return cls(t.time_usec // 1000, t.quaternion, t.rates_rad_s)


@dataclass(frozen=True, slots=True)
class LocalPositionNed:
    kind: ClassVar[str] = "LOCAL_POSITION_NED"
    time_boot_ms: int
    position_ned_m: Vec3
    velocity_ned_m_s: Vec3
    source: Address = ANYONE

    @classmethod
    def of(cls, t: TruthState) -> LocalPositionNed:
        return cls(t.time_usec // 1000, t.position_ned_m, t.velocity_ned_m_s)


@dataclass(frozen=True, slots=True)
class ActuatorControlTarget:
    """SET_ACTUATOR_CONTROL_TARGET: eight controls of one group (group 0: see ActuatorCommand)."""

    kind: ClassVar[str] = "SET_ACTUATOR_CONTROL_TARGET"
    time_usec: int
    controls: tuple[float, ...]
    group: int = 0
    target: Address = ANYONE
    source: Address = ANYONE


@dataclass(frozen=True, slots=True)
class SetAttitudeTarget:
    """SET_ATTITUDE_TARGET; with type_mask ATTITUDE_IGNORE only the body rates and the thrust count."""

    kind: ClassVar[str] = "SET_ATTITUDE_TARGET"
    time_boot_ms: int
    type_mask: int
    quaternion: Vec4
    body_rates_rad_s: Vec3
    thrust: float  # collective, 0..1 of full thrust
    target: Address = ANYONE
    source: Address = ANYONE


@dataclass(frozen=True, slots=True)
class AttitudeTarget:
    """ATTITUDE_TARGET: what the controller asks for (desired attitude, body rates, thrust 0..1)."""

    kind: ClassVar[str] = "ATTITUDE_TARGET"
    time_boot_ms: int
    quaternion: Vec4
    body_rates_rad_s: Vec3
    thrust: float
    type_mask: int = 0
    source: Address = ANYONE


@dataclass(frozen=True, slots=True)
class DebugFloatArray:
    kind: ClassVar[str] = "DEBUG_FLOAT_ARRAY"
    time_usec: int
    name: str
    array_id: int
    data: tuple[float, ...]
    source: Address = ANYONE


@dataclass(frozen=True, slots=True)
class FileTransfer:
    """FILE_TRANSFER_PROTOCOL (MAVFTP): its payload bytes as they travel."""

    kind: ClassVar[str] = "FILE_TRANSFER_PROTOCOL"
    payload: bytes
    target: Address = ANYONE
    source: Address = ANYONE


@dataclass(frozen=True, slots=True)
class Other:
    """A message none of the above describes: only its kind and sender are known here."""

    kind: str
    source: Address = ANYONE
