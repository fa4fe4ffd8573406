"""The vehicle's autopilot face: PX4's arming, mode and offboard rules, and its command handling.

No sockets and no clock: every handler takes a typed message (sitl_iasmc/messages.py) and the time
`now_s`, and returns the typed messages to send, so the rules are tested by calling them. The runner
(vehicle/runner.py) owns the sockets and the clocks.

Rules, as PX4 enforces them:
- Actuator setpoints act only when armed, in OFFBOARD, not in failsafe, and addressed to us
  (target system 1, component 1 or 0).
- OFFBOARD is refused until setpoints have streamed at >= 2 Hz for >= 1 s.
- In OFFBOARD, no setpoint for longer than COM_OF_LOSS_T engages the failsafe (level and descend,
  PX4's AUTO.LAND), announced by STATUSTEXT; it holds until disarmed or OFFBOARD is asked for again.
- NaN, inf and out-of-range controls are rejected and counted (SYS_STATUS errors_count1), never applied.
- A setpoint older than one already accepted (a duplicated or reordered datagram) is ignored and counted.
- Body-rate setpoints beyond 2000 deg/s (what the gyro can measure) are rejected like NaN.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from sitl_iasmc.mavconst import (
    ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE,
    MAV_CMD_COMPONENT_ARM_DISARM,
    MAV_CMD_DO_SET_MODE,
    MAV_CMD_REQUEST_MESSAGE,
    MAV_CMD_SET_MESSAGE_INTERVAL,
    MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
    MAV_MODE_FLAG_SAFETY_ARMED,
    MAV_PROTOCOL_CAPABILITY_MAVLINK2,
    MAV_PROTOCOL_CAPABILITY_RESERVED2,
    MAV_RESULT_ACCEPTED,
    MAV_RESULT_DENIED,
    MAV_RESULT_TEMPORARILY_REJECTED,
    MAV_RESULT_UNSUPPORTED,
    MAV_SEVERITY_CRITICAL,
    MAV_SEVERITY_WARNING,
    MAV_STATE_ACTIVE,
    MAV_STATE_CRITICAL,
    MAV_STATE_STANDBY,
    MAVLINK_MSG_ID_AUTOPILOT_VERSION,
    MAVLINK_MSG_ID_HEARTBEAT,
    MAVLINK_MSG_ID_HIGHRES_IMU,
    PX4_AUTO_SUB_MODE_LAND,
    PX4_MAIN_MODE_AUTO,
    PX4_MAIN_MODE_MANUAL,
    PX4_MAIN_MODE_OFFBOARD,
    PX4_MAIN_MODES,
    VEHICLE_COMPID,
    VEHICLE_SYSID,
    px4_custom_mode,
)
from sitl_iasmc.messages import (
    ActuatorControlTarget,
    AutopilotVersion,
    CommandAck,
    CommandLong,
    SetAttitudeTarget,
    StatusText,
    addressed_to,
)
from sitl_iasmc.samples import GYRO_RANGE_RAD_S, ActuatorCommand, RateTarget, controls_valid, within
from vehicle.streams import StreamRates

STREAM_MIN_HZ = 2.0
STREAM_MIN_S = 1.0


@dataclass
class Counters:
    rejected_setpoints: int = 0  # NaN / inf / out of range
    ignored_setpoints: int = 0  # valid, but not armed + OFFBOARD, not addressed to us, or stale
    rejected_commands: int = 0  # COMMAND_LONG denied or unsupported
    not_for_us: int = 0  # COMMAND_LONG for another system or component: not answered
    retransmits: int = 0


@dataclass
class Autopilot:
    output: str = "motors"  # how SET_ACTUATOR_CONTROL_TARGET controls are read
    offboard_loss_timeout_s: float = 1.0  # COM_OF_LOSS_T
    armed: bool = False
    main_mode: int = PX4_MAIN_MODE_MANUAL
    sub_mode: int = 0
    failsafe: bool = False
    links: dict[str, StreamRates] = field(default_factory=dict)  # link name -> its stream rates
    counters: Counters = field(default_factory=Counters)
    _stream_start_s: float | None = None
    _last_setpoint_s: float | None = None
    _newest_setpoint_usec: int = -1

    # --- state ----------------------------------------------------------------------------------

    @property
    def offboard(self) -> bool:
        return self.main_mode == PX4_MAIN_MODE_OFFBOARD

    @property
    def flying_offboard(self) -> bool:
        return self.armed and self.offboard and not self.failsafe

    def base_mode(self) -> int:
        mode = MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if self.armed:
            mode |= MAV_MODE_FLAG_SAFETY_ARMED
        return mode

    def custom_mode(self) -> int:
        return px4_custom_mode(self.main_mode, self.sub_mode)

    def system_status(self) -> int:
        if self.failsafe:
            return MAV_STATE_CRITICAL
        return MAV_STATE_ACTIVE if self.armed else MAV_STATE_STANDBY

    def streaming(self, now_s: float) -> bool:
        """Setpoints have arrived at >= 2 Hz without a gap for >= 1 s."""
        if self._stream_start_s is None or self._last_setpoint_s is None:
            return False
        fresh = now_s - self._last_setpoint_s <= 1.0 / STREAM_MIN_HZ
        return fresh and self._last_setpoint_s - self._stream_start_s >= STREAM_MIN_S

    # --- inputs ---------------------------------------------------------------------------------

    def on_setpoint(
        self, msg: ActuatorControlTarget | SetAttitudeTarget, now_s: float, sample_usec: int | None = None
    ) -> ActuatorCommand | RateTarget | None:
        """SET_ACTUATOR_CONTROL_TARGET or SET_ATTITUDE_TARGET: what to apply now, or None (counted).

        sample_usec is the newest sample time sent: a setpoint echoing a time up to it orders the stream
        (an older one is stale); one claiming a later time echoes nothing we sent (a controller on its own
        clock, or a forgery) and orders nothing, so it cannot make the real stream look stale."""
        if not addressed_to(msg.target, VEHICLE_SYSID, VEHICLE_COMPID):
            self.counters.ignored_setpoints += 1
            return None
        if isinstance(msg, SetAttitudeTarget):
            cmd = RateTarget(msg.time_boot_ms * 1000, msg.body_rates_rad_s, msg.thrust)
            ok = (
                bool(msg.type_mask & ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE)
                and within(cmd.rates_rad_s, GYRO_RANGE_RAD_S)
                and within((cmd.thrust,), 1.0)
                and cmd.thrust >= 0.0
            )
        else:
            cmd = ActuatorCommand(msg.time_usec, msg.controls[:4], self.output)  # type: ignore[arg-type]
            ok = controls_valid(cmd)
        if not ok:
            self.counters.rejected_setpoints += 1
            return None
        echo = sample_usec is None or cmd.time_usec <= sample_usec
        if echo and cmd.time_usec < self._newest_setpoint_usec:  # a late copy or a reordered datagram: never applied
            self.counters.ignored_setpoints += 1
            return None
        if echo:
            self._newest_setpoint_usec = cmd.time_usec
        last = self._last_setpoint_s
        if last is None or now_s - last > 1.0 / STREAM_MIN_HZ:
            self._stream_start_s = now_s  # a new stream begins
        self._last_setpoint_s = now_s
        if not self.flying_offboard:
            self.counters.ignored_setpoints += 1
            return None
        return cmd

    def check_offboard_loss(self, now_s: float) -> list[StatusText]:
        """Engage the failsafe if OFFBOARD setpoints stopped for longer than COM_OF_LOSS_T."""
        if not self.flying_offboard or self._last_setpoint_s is None:
            return []
        if now_s - self._last_setpoint_s <= self.offboard_loss_timeout_s:
            return []
        self.failsafe = True
        self.main_mode, self.sub_mode = PX4_MAIN_MODE_AUTO, PX4_AUTO_SUB_MODE_LAND
        gap = now_s - self._last_setpoint_s
        return [StatusText(f"Failsafe: offboard lost {gap:.2f}s, level+descend", MAV_SEVERITY_CRITICAL)]

    def on_command_long(self, msg: CommandLong, now_s: float, link: str = "offboard") -> list:
        """COMMAND_LONG -> [CommandAck, (StatusText), (requested message)]; `link` names where it came
        from (SET_MESSAGE_INTERVAL changes that link's rates)."""
        if not addressed_to(msg.target, VEHICLE_SYSID, VEHICLE_COMPID):
            self.counters.not_for_us += 1
            return []  # for someone else: a real autopilot stays silent
        cmd = msg.command
        out: list = []
        if not within((msg.param1, msg.param2), 2**31):
            result = MAV_RESULT_DENIED  # NaN, inf or huge where a mode, a message id or an interval goes
        elif cmd == MAV_CMD_COMPONENT_ARM_DISARM:
            result = self._arm(msg.param1 >= 0.5, out)
        elif cmd == MAV_CMD_DO_SET_MODE:
            result = self._set_mode(int(msg.param1), int(msg.param2), now_s, out)
        elif cmd == MAV_CMD_SET_MESSAGE_INTERVAL:
            result = self._set_interval(link, int(msg.param1), msg.param2)
        elif cmd == MAV_CMD_REQUEST_MESSAGE:
            result = self._request(int(msg.param1), out)
        else:
            result = MAV_RESULT_UNSUPPORTED
        if result != MAV_RESULT_ACCEPTED:
            self.counters.rejected_commands += 1
        return [CommandAck(cmd, result, msg.source), *out]

    def _arm(self, arm: bool, out: list) -> int:
        if arm == self.armed:
            return MAV_RESULT_ACCEPTED
        self.armed = arm
        if not arm:
            self.failsafe = False
            self.main_mode, self.sub_mode = PX4_MAIN_MODE_MANUAL, 0
        out.append(StatusText("Armed" if arm else "Disarmed"))
        return MAV_RESULT_ACCEPTED

    def _set_mode(self, base_mode: int, main_mode: int, now_s: float, out: list) -> int:
        if not base_mode & MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            out.append(StatusText("Mode change refused: only PX4 custom modes", MAV_SEVERITY_WARNING))
            return MAV_RESULT_DENIED
        if main_mode == PX4_MAIN_MODE_OFFBOARD and not self.streaming(now_s):
            out.append(StatusText("OFFBOARD refused: no setpoint stream >= 2 Hz for 1 s", MAV_SEVERITY_WARNING))
            return MAV_RESULT_TEMPORARILY_REJECTED
        if main_mode not in PX4_MAIN_MODES:
            return MAV_RESULT_DENIED
        if self.main_mode != main_mode or self.failsafe:
            self.main_mode, self.sub_mode, self.failsafe = main_mode, 0, False
            out.append(StatusText(f"Mode {'OFFBOARD' if main_mode == PX4_MAIN_MODE_OFFBOARD else main_mode}"))
        return MAV_RESULT_ACCEPTED

    def _set_interval(self, link: str, msg_id: int, interval_us: float) -> int:
        if interval_us != interval_us or interval_us < -1:
            return MAV_RESULT_DENIED
        rates = self.links.get(link)
        if msg_id == MAVLINK_MSG_ID_HIGHRES_IMU and link == "offboard":
            return MAV_RESULT_ACCEPTED  # one IMU sample per control step: it is the controller's clock
        if rates is None or not rates.set(msg_id, int(interval_us)):
            return MAV_RESULT_UNSUPPORTED
        return MAV_RESULT_ACCEPTED

    def _request(self, msg_id: int, out: list) -> int:
        if msg_id == MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            out.append(autopilot_version())
            return MAV_RESULT_ACCEPTED
        if msg_id == MAVLINK_MSG_ID_HEARTBEAT:
            return MAV_RESULT_ACCEPTED  # the runner sends heartbeats anyway
        return MAV_RESULT_UNSUPPORTED


def autopilot_version() -> AutopilotVersion:
    # RESERVED2 is the bit the SET_ACTUATOR_TARGET capability had before MAVLink retired it.
    caps = MAV_PROTOCOL_CAPABILITY_MAVLINK2 | MAV_PROTOCOL_CAPABILITY_RESERVED2
    return AutopilotVersion(caps, flight_sw_version=0x01000000, uid=0x5349544C)  # uid: "SITL"
