"""The companion computer's side of the offboard protocol, pure: typed messages in and out, the time
passed in (`now` in seconds, `now_ns` where MAVLink wants nanoseconds), no sockets, no clock.

- `SampleGate`: which IMU samples the controller computes, answers from its cache (a lockstep resend,
  the pre-flight hold), ignores (older than the newest answered: a duplicate or a reordered datagram)
  or takes as a rebooted vehicle's (time back to t = 0, and staying there).
- `Handshake`: the autopilot's heartbeat, the stream requests (with `vehicle_state`, also our vehicle's
  per-step DEBUG_FLOAT_ARRAY, for the results at the end), OFFBOARD after >= 1.2 s of setpoints (PX4
  refuses it before 1 s), arming, commands resent until acknowledged with MAVLink's confirmation count.
- `TimeSyncClock`: TIMESYNC requests and their answers: round trip and clock offset.
"""

from __future__ import annotations

import logging

from sitl_iasmc.mavconst import (
    MAV_CMD_COMPONENT_ARM_DISARM,
    MAV_CMD_DO_SET_MODE,
    MAV_CMD_SET_MESSAGE_INTERVAL,
    MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
    MAV_RESULT_ACCEPTED,
    MAVLINK_MSG_ID_ATTITUDE,
    MAVLINK_MSG_ID_DEBUG_FLOAT_ARRAY,
    MAVLINK_MSG_ID_HIGHRES_IMU,
    PX4_MAIN_MODE_OFFBOARD,
    VEHICLE_COMPID,
    VEHICLE_SYSID,
)
from sitl_iasmc.messages import Address, CommandAck, CommandLong, Heartbeat, TimeSync
from sitl_iasmc.samples import AttitudeSample, ImuSample, attitude_valid, imu_valid, within

log = logging.getLogger("controller")

RESTART_CONFIRM_S = 0.25  # t = 0 samples for this long after later ones: a rebooted vehicle, not a late copy
SILENT_S = 2.0  # no sample for this long after some: say so (once)
STREAM_BEFORE_OFFBOARD_S = 1.2  # PX4 wants >= 1 s of setpoints before OFFBOARD
COMMAND_RETRY_S = 0.5
COMMAND_TRIES = 10
TIMESYNC_KEEP_NS = 5_000_000_000  # an unanswered request is forgotten after this long
TRUTH_RANGE_RAD = 3.1416
REJECTS_LOGGED = 5  # rejected samples: the first few in full, then only counted (SYS_STATUS)

NEW, REPEAT, STALE, REBOOT, INVALID = "new", "repeat", "stale", "reboot", "invalid"


class SampleGate:
    def __init__(self, restart_confirm_s: float = RESTART_CONFIRM_S, silent_s: float = SILENT_S):
        self.restart_confirm_s, self.silent_s = restart_confirm_s, silent_s
        self.last_usec: int | None = None  # the newest sample answered
        self.repeats_answered = 0
        self.stale_samples = 0
        self.rejected_samples = 0  # NaN / inf / out of range (samples.imu_valid, attitude_valid)
        self._restart_seen_at: float | None = None
        self._last_sample_at: float | None = None
        self._silent_since: float | None = None

    def admit(self, imu: ImuSample, now: float) -> str:
        """NEW: compute it; REPEAT: answer with the cached reply; STALE: ignore; REBOOT: reset for a new
        flight, then compute it; INVALID: rejected (counted)."""
        if not imu_valid(imu):
            self.reject("HIGHRES_IMU", imu)
            return INVALID
        self._last_sample_at = now
        if self._silent_since is not None:
            log.info("samples again after %.1f s", now - self._silent_since)
            self._silent_since = None
        t, last = imu.time_usec, self.last_usec
        verdict = NEW
        if last is not None and t == last:
            self.repeats_answered += 1  # a resend: same answer, state untouched
            return REPEAT
        if last is not None and t < last:
            if not self._rebooted(t, now):
                self.stale_samples += 1  # a late duplicate or a reordered datagram: already answered
                return STALE
            log.warning("vehicle time went back (%d -> %d us): vehicle restarted, resetting EKF and gains", last, t)
            verdict = REBOOT
        self._restart_seen_at = None
        return verdict

    def answered(self, t_usec: int) -> None:
        self.last_usec = t_usec

    def _rebooted(self, t: int, now: float) -> bool:
        """A rebooted vehicle starts again from t = 0 and repeats that sample until armed (its pre-flight
        hold); a late copy of an old sample does not persist. So: t = 0 for restart_confirm_s."""
        if t != 0:
            return False
        if self._restart_seen_at is None:
            self._restart_seen_at = now
        return now - self._restart_seen_at >= self.restart_confirm_s

    def attitude(self, att: AttitudeSample) -> AttitudeSample | None:
        """The attitude measurement if valid (else counted)."""
        if attitude_valid(att):
            return att
        self.reject("ATTITUDE", att)
        return None

    def truth(self, euler) -> tuple[float, float, float] | None:
        """Ground-truth Euler angles (attitude_feedback = truth) if finite and in range (else counted)."""
        if within(euler, TRUTH_RANGE_RAD):
            return euler
        self.reject("HIL_STATE_QUATERNION", euler)
        return None

    def reject(self, kind: str, value) -> None:
        self.rejected_samples += 1
        if self.rejected_samples <= REJECTS_LOGGED:
            log.warning(
                "rejected %s with a NaN, inf or out-of-range value (%d so far): %s", kind, self.rejected_samples, value
            )

    def check_silence(self, now: float) -> None:
        """Say once when samples that were coming stop for silent_s."""
        if (
            self._last_sample_at is not None
            and self._silent_since is None
            and now - self._last_sample_at > self.silent_s
        ):
            self._silent_since = self._last_sample_at
            log.warning(
                "no samples from the autopilot for %.0f s (it stopped, or the link is down): waiting", self.silent_s
            )


class Handshake:
    """From the autopilot's first heartbeat to flying OFFBOARD, armed, by PX4's rules."""

    def __init__(self, control_dt_s: float, attitude_rate_hz: float, vehicle_state: bool = False):
        self.imu_interval_us = int(round(control_dt_s * 1e6))
        self.attitude_interval_us = int(round(1e6 / attitude_rate_hz))
        self.vehicle_state = vehicle_state  # ask for the vehicle's DEBUG_FLOAT_ARRAY every control step
        self.target: Address | None = None  # the autopilot, from its heartbeat
        self.reset()

    def reset(self) -> None:
        """A new flight (a rebooted vehicle): streams, OFFBOARD and arming are asked for again."""
        self.vehicle_armed, self.vehicle_main_mode = False, 0
        self.streams_requested = False
        self.first_reply_at: float | None = None
        self.pending: dict[int, float] = {}  # command id -> when last sent
        self.unacked: list[list] = []  # [CommandLong, when last sent, tries] awaiting their ACK

    @property
    def autopilot(self) -> Address:
        return self.target or (VEHICLE_SYSID, VEHICLE_COMPID)

    def on_heartbeat(self, hb: Heartbeat) -> None:
        if hb.source[1] != VEHICLE_COMPID:
            return
        if self.target is None:
            self.target = hb.source
            log.info("autopilot found: system %d component %d (autopilot type %d)", *self.target, hb.autopilot)
        self.vehicle_armed, self.vehicle_main_mode = hb.armed, hb.px4_main_mode

    def replied(self, now: float) -> None:
        """A sample answered: the setpoint stream PX4 wants before OFFBOARD has begun."""
        if self.first_reply_at is None:
            self.first_reply_at = now

    def due(self, now: float) -> list[CommandLong]:
        """The commands to send now: the next step of the handshake, and resends of unacknowledged ones."""
        out = self._advance(now)
        for entry in list(self.unacked):
            cmd, sent_at, tries = entry
            if now - sent_at < COMMAND_RETRY_S:
                continue
            if tries >= COMMAND_TRIES:
                log.warning("no COMMAND_ACK for command %d after %d tries: giving up", cmd.command, tries)
                self.unacked.remove(entry)
                continue
            cmd = CommandLong(cmd.command, cmd.params, cmd.target, min(255, tries))  # confirmation counts retries
            entry[:] = [cmd, now, tries + 1]
            out.append(cmd)
        return out

    def _command(self, now: float, command: int, *params: float, retry: bool = False) -> CommandLong:
        cmd = CommandLong(command, params, self.autopilot)
        self.pending[command] = now
        if retry:
            self.unacked.append([cmd, now, 1])
        return cmd

    def _advance(self, now: float) -> list[CommandLong]:
        if self.target is None:
            return []
        out = []
        if not self.streams_requested:
            dt_us, att_us = self.imu_interval_us, self.attitude_interval_us
            log.info("requesting streams: HIGHRES_IMU every %d us, ATTITUDE every %d us", dt_us, att_us)
            out.append(self._command(now, MAV_CMD_SET_MESSAGE_INTERVAL, MAVLINK_MSG_ID_HIGHRES_IMU, dt_us, retry=True))
            out.append(self._command(now, MAV_CMD_SET_MESSAGE_INTERVAL, MAVLINK_MSG_ID_ATTITUDE, att_us, retry=True))
            if self.vehicle_state:  # our vehicle's truth each step; an autopilot without it refuses, nothing else
                log.info(
                    "requesting the vehicle's state (DEBUG_FLOAT_ARRAY VEHICLE) every %d us, for the results", dt_us
                )
                out.append(
                    self._command(
                        now, MAV_CMD_SET_MESSAGE_INTERVAL, MAVLINK_MSG_ID_DEBUG_FLOAT_ARRAY, dt_us, retry=True
                    )
                )
            self.streams_requested = True
        if self.first_reply_at is None or now - self.first_reply_at < STREAM_BEFORE_OFFBOARD_S:
            return out
        if self.vehicle_main_mode != PX4_MAIN_MODE_OFFBOARD:
            if now - self.pending.get(MAV_CMD_DO_SET_MODE, float("-inf")) >= COMMAND_RETRY_S:
                log.info("asking for OFFBOARD")
                out.append(
                    self._command(now, MAV_CMD_DO_SET_MODE, MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, PX4_MAIN_MODE_OFFBOARD)
                )
        elif (
            not self.vehicle_armed
            and now - self.pending.get(MAV_CMD_COMPONENT_ARM_DISARM, float("-inf")) >= COMMAND_RETRY_S
        ):
            log.info("arming")
            out.append(self._command(now, MAV_CMD_COMPONENT_ARM_DISARM, 1.0))
        return out

    def on_ack(self, ack: CommandAck) -> None:
        for entry in self.unacked:  # the ACK names the command only: it settles the oldest one
            if entry[0].command == ack.command:
                self.unacked.remove(entry)
                break
        ok = ack.result == MAV_RESULT_ACCEPTED
        if ack.command == MAV_CMD_DO_SET_MODE and ok:
            self.vehicle_main_mode = PX4_MAIN_MODE_OFFBOARD
        if ack.command == MAV_CMD_COMPONENT_ARM_DISARM and ok:
            self.vehicle_armed = True
        name = {MAV_CMD_DO_SET_MODE: "OFFBOARD", MAV_CMD_COMPONENT_ARM_DISARM: "arm"}.get(ack.command)
        if name:
            log.info("%s %s", name, "accepted" if ok else f"refused (result {ack.result}), will retry")


class TimeSyncClock:
    """TIMESYNC: we stamp a request with our clock (ts1), the autopilot answers with its own (tc1)."""

    def __init__(self):
        self.rtt_us: list[float] = []
        self.offset_ns: int | None = None  # the autopilot's clock minus ours
        self._sent: set[int] = set()

    def request(self, now_ns: int) -> TimeSync:
        self._sent = {t for t in self._sent if now_ns - t < TIMESYNC_KEEP_NS} | {now_ns}
        return TimeSync(0, now_ns)

    def on_message(self, ts: TimeSync, now_ns: int) -> bool:
        """True if ts answered one of our requests (round trip and offset noted)."""
        if ts.tc1_ns == 0 or ts.ts1_ns not in self._sent:
            return False
        self.rtt_us.append((now_ns - ts.ts1_ns) / 1000.0)
        self.offset_ns = ts.tc1_ns - (ts.ts1_ns + now_ns) // 2
        self._sent.discard(ts.ts1_ns)
        return True
