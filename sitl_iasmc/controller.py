"""The companion-computer process: link + EKF + controller, nothing else.

It listens where PX4 SITL sends offboard traffic (`udpin:0.0.0.0:14540`), heartbeats as an onboard
controller (compid 191), waits for the autopilot's heartbeat, asks for the IMU and attitude streams,
and answers every HIGHRES_IMU with a SET_ACTUATOR_CONTROL_TARGET echoing its `time_usec`. A repeated
sample (a lockstep resend) is answered with the same bytes, without touching the controller's state.
Once setpoints have streamed for longer than PX4 asks, it switches the autopilot to OFFBOARD and arms,
retrying on refusals. Time going backwards means the vehicle rebooted: estimator and gains reset.
"""

from __future__ import annotations

import dataclasses
import gc
import json
import logging
import signal
import time
from pathlib import Path

import numpy as np

from sitl_iasmc.control.pipeline import FlightController
from sitl_iasmc.frames import euler_to_quat
from sitl_iasmc.link import codec, ftp, telemetry
from sitl_iasmc.link.endpoint import Endpoint, Every, heartbeat, statustext
from sitl_iasmc.link.health import HealthPort
from sitl_iasmc.link.mavlink import (
    CONTROLLER_COMPID,
    MAV,
    PX4_MAIN_MODE_OFFBOARD,
    VEHICLE_COMPID,
    VEHICLE_SYSID,
    px4_main_mode,
)
from sitl_iasmc.link.params_server import ParamServer
from sitl_iasmc.params import Params
from sitl_iasmc.procutil import process_usage
from sitl_iasmc.record import CONTROLLER_COLUMNS, RowStore, columns, controller_row
from sitl_iasmc.samples import RateTarget, attitude_valid, imu_valid, within
from sitl_iasmc.tuning import controller_params

log = logging.getLogger("controller")

SIM_COMPLETE = "SIM COMPLETE"
SIM_STOPPED = "SIM STOPPED"
SILENT_S = 2.0  # no sample for this long after some: say so (once)
STREAM_BEFORE_OFFBOARD_S = 1.2  # PX4 wants >= 1 s of setpoints before OFFBOARD
COMMAND_RETRY_S = 0.5
COMMAND_TRIES = 10
SPIN_S = 0.002
RESTART_CONFIRM_S = 0.25  # t = 0 samples for this long after later ones: a rebooted vehicle, not a late copy


@dataclasses.dataclass
class ControllerOptions:
    connect_url: str = "udpin:0.0.0.0:14540"
    gcs_url: str | None = "udpout:127.0.0.1:14550"
    controller: str = "iasmc"
    output: str = "motors"
    out_dir: Path | None = None
    exit_on_complete: bool = True
    signing_key: bytes | None = None
    health_url: str | None = None  # answers probes' heartbeats (link/health.py)


class ControllerProcess:
    def __init__(self, params: Params, opts: ControllerOptions):
        self.params, self.opts = params, opts
        self.ep = Endpoint(
            opts.connect_url, VEHICLE_SYSID, CONTROLLER_COMPID, opts.signing_key, link_id=3, single_peer=True
        )
        self.gcs = (
            Endpoint(opts.gcs_url, VEHICLE_SYSID, CONTROLLER_COMPID, opts.signing_key, link_id=4)
            if opts.gcs_url
            else None
        )
        self.health = HealthPort(opts.health_url, VEHICLE_SYSID, CONTROLLER_COMPID) if opts.health_url else None
        # attitude-target: the autopilot runs its own rate loop on our body-rate setpoints
        self.fc = FlightController(
            params, opts.controller, "motors" if opts.output == "attitude-target" else opts.output
        )
        self.full_thrust_n = 4.0 * params.airframe.thrust_coeff_n_s2 * params.rotor.speed_max_rad_s**2
        self.use_truth = params.scenario.attitude_feedback == "truth"
        self.param_server = ParamServer(controller_params(self.fc), VEHICLE_SYSID, CONTROLLER_COMPID)
        self.target: tuple[int, int] | None = None
        self.recording = opts.out_dir is not None
        self.steps = 0
        self.rows = RowStore(sum(CONTROLLER_COLUMNS.values()))
        self.turnaround_us = RowStore(1)
        self.last_usec: int | None = None
        self.last_reply = None  # the Packet answering the latest sample
        self.repeats_answered = 0
        self.resets = 0
        self.bad_messages = 0  # handler exceptions
        self.rejected_samples = 0  # NaN / inf / out of range (samples.imu_valid, attitude_valid)
        self.stale_samples = 0  # older than the newest answered: a duplicate or reordered datagram
        self._restart_seen_at: float | None = None
        self._last_sample_at: float | None = None
        self._silent_since: float | None = None
        self.timesync_rtt_us: list[float] = []
        self._turnaround = 0.0
        self._last_reply_at: float | None = None
        self._gap_ewma_s = 1.0
        self.clock_offset_ns: int | None = None
        self._timesync_sent: set[int] = set()
        self.stop = False
        self.first_reply_at: float | None = None
        self.vehicle_mode = (False, 0)  # armed, PX4 main mode
        self.pending: dict[int, float] = {}  # command id -> last sent wall time
        self.unacked: list[list] = []  # [COMMAND_LONG, last sent, tries] awaiting their ACK
        self.streams_requested = False
        self._attitude = None
        self._truth = None
        self.heartbeat_every = Every(1.0)
        self.collect_every = Every(60.0)
        self.att_target_every = max(1, int(round(0.02 / params.scenario.control_dt_s)))  # 50 Hz

    # --- samples -----------------------------------------------------------------------------------

    def on_sample(self, msg, received_at: float) -> None:
        t = int(msg.time_usec)
        imu = codec.msg_to_imu(msg)
        if not imu_valid(imu):
            self._reject("HIGHRES_IMU", imu)
            return
        self._last_sample_at = now = time.monotonic()
        if self._silent_since is not None:
            log.info("samples again after %.1f s", now - self._silent_since)
            self._silent_since = None
        if self.last_usec is not None and t == self.last_usec:
            self.ep.write(self.last_reply)  # a resend: same answer, state untouched
            self.repeats_answered += 1
            return
        if self.last_usec is not None and t < self.last_usec:
            if not self._rebooted(t):
                self.stale_samples += 1  # a late duplicate or a reordered datagram: already answered
                return
            log.warning(
                "vehicle time went back (%d -> %d us): vehicle restarted, resetting EKF and gains", self.last_usec, t
            )
            self._reset_for_new_flight()
        self._restart_seen_at = None
        if self._last_reply_at is not None:
            self._gap_ewma_s = 0.9 * self._gap_ewma_s + 0.1 * (received_at - self._last_reply_at)
        att = self._attitude if self._attitude is not None and self._attitude.time_usec == (t // 1000) * 1000 else None
        truth = self._truth if self.use_truth else None
        cmd = self.fc.step(imu, att, truth)
        target = self.target or (VEHICLE_SYSID, VEHICLE_COMPID)
        if self.opts.output == "attitude-target":
            st = self.fc.last_status
            reply = codec.rate_target_to_msg(
                RateTarget(t, st.rate_sp, min(1.0, st.thrust_n / self.full_thrust_n)), *target
            )
        else:
            reply = codec.command_to_msg(cmd, *target)
        self.last_reply = self.ep.pack(reply)
        self.ep.write(self.last_reply)
        self._last_reply_at = time.perf_counter()
        self._turnaround = (self._last_reply_at - received_at) * 1e6
        self.last_usec = t
        self.steps += 1
        if self.recording:  # ~280 bytes a step, kept only when there is somewhere to write it
            self.rows.append(controller_row(imu, self.fc.last_status))
            self.turnaround_us.append((self._turnaround,))
        if self.first_reply_at is None:
            self.first_reply_at = time.monotonic()
        if self.gcs:
            self._telemetry()

    def _rebooted(self, t: int) -> bool:
        """A rebooted vehicle starts again from t = 0 and repeats that sample until armed (its pre-flight
        hold); a late copy of an old sample does not persist. So: t = 0 for RESTART_CONFIRM_S."""
        if t != 0:
            return False
        now = time.monotonic()
        if self._restart_seen_at is None:
            self._restart_seen_at = now
        return now - self._restart_seen_at >= RESTART_CONFIRM_S

    def _reject(self, kind: str, value) -> None:
        self.rejected_samples += 1
        if self.rejected_samples <= 5:  # the first few in full, then only counted (SYS_STATUS)
            log.warning(
                "rejected %s with a NaN, inf or out-of-range value (%d so far): %s", kind, self.rejected_samples, value
            )

    def _sys_status(self):
        """The controller's link health, to the ground station, like the vehicle's: errors_comm =
        undecodable, unsigned or foreign datagrams and unknown message ids; errors_count1..4 = rejected samples (NaN, inf, out
        of range), handler errors, stale samples (duplicates, reordered), repeated samples answered."""
        stats = self.ep.parser.stats
        c = [
            stats.bad_datagrams + stats.unknown_messages + self.ep.foreign_datagrams,
            self.rejected_samples,
            self.bad_messages,
            self.stale_samples,
            self.repeats_answered,
        ]
        return MAV.MAVLink_sys_status_message(0, 0, 0, 0, 0, -1, -1, 0, *(min(v, 65535) for v in c))

    def counters(self) -> dict[str, int]:
        stats = self.ep.parser.stats
        return {
            "bad_datagrams": stats.bad_datagrams,
            "foreign_datagrams": self.ep.foreign_datagrams,
            "unknown_messages": stats.unknown_messages,
            "not_for_us": self.param_server.not_for_us,
            "rejected_params": self.param_server.rejected_sets,
            "signing_rejected": stats.signing_rejected,
            "rejected_samples": self.rejected_samples,
            "handler_errors": self.bad_messages,
            "stale_samples": self.stale_samples,
            "repeated_samples": self.repeats_answered,
            "resets": self.resets,
        }

    def _announce_signing_rejects(self) -> None:
        """Once per source (codec.ParseStats.note_signing): a STATUSTEXT to the ground station, and the log."""
        for ep in (self.ep, self.gcs):
            for text in ep.parser.stats.take_announcements() if ep else ():
                log.warning("%s (on %s)", text, ep.url)
                if self.gcs:
                    self.gcs.send(statustext(text, MAV.MAV_SEVERITY_WARNING))

    def _reset_for_new_flight(self) -> None:
        """Fresh estimator, gains and handshake: streams, OFFBOARD and arming are asked for again."""
        self.fc.reset()
        self.rows.clear()
        self.turnaround_us.clear()
        self.steps = 0
        self.resets += 1
        self.first_reply_at = None
        self.vehicle_mode = (False, 0)
        self.streams_requested = False
        self.pending.clear()
        self.unacked.clear()
        self._attitude = self._truth = None

    def _telemetry(self) -> None:
        """Internals every step (a tlog then rebuilds the record), ATTITUDE_TARGET at 50 Hz."""
        st = self.fc.last_status
        msgs = [telemetry.controller_msg(st, self._turnaround)]
        if self.steps % self.att_target_every == 1 or self.att_target_every == 1:
            q = euler_to_quat(*st.setpoint.eta)
            msgs.append(
                MAV.MAVLink_attitude_target_message(
                    st.time_usec // 1000,
                    0,
                    list(q),
                    st.rate_sp[0],
                    st.rate_sp[1],
                    st.rate_sp[2],
                    st.thrust_n / self.full_thrust_n,
                )
            )
        if self.steps == 1:
            msgs.append(statustext(telemetry.scenario_text(controller=self.opts.controller, output=self.opts.output)))
        self.gcs.send(*msgs)

    # --- the handshake -----------------------------------------------------------------------------

    def _command(self, command: int, *params: float, retry: bool = False) -> None:
        """Send a COMMAND_LONG; with retry, resend it every COMMAND_RETRY_S until it is acknowledged."""
        p = list(params) + [0.0] * (7 - len(params))
        sysid, compid = self.target or (VEHICLE_SYSID, VEHICLE_COMPID)
        msg = MAV.MAVLink_command_long_message(sysid, compid, command, 0, *p)
        self.ep.send(msg)
        now = time.monotonic()
        self.pending[command] = now
        if retry:
            self.unacked.append([msg, now, 1])

    def _retry_unacked(self, now: float) -> None:
        for entry in list(self.unacked):
            msg, sent_at, tries = entry
            if now - sent_at < COMMAND_RETRY_S:
                continue
            if tries >= COMMAND_TRIES:
                log.warning("no COMMAND_ACK for command %d after %d tries: giving up", msg.command, tries)
                self.unacked.remove(entry)
                continue
            msg.confirmation = min(255, tries)  # MAVLink: confirmation counts the retries
            self.ep.send(msg)
            entry[1], entry[2] = now, tries + 1

    def _advance_handshake(self, now: float) -> None:
        if self.target is None:
            return
        armed, mode = self.vehicle_mode
        if not self.streams_requested:
            dt_us = int(round(self.params.scenario.control_dt_s * 1e6))
            att_us = int(round(1e6 / self.params.sensors.attitude_rate_hz))
            log.info("requesting streams: HIGHRES_IMU every %d us, ATTITUDE every %d us", dt_us, att_us)
            self._command(MAV.MAV_CMD_SET_MESSAGE_INTERVAL, MAV.MAVLINK_MSG_ID_HIGHRES_IMU, dt_us, retry=True)
            self._command(MAV.MAV_CMD_SET_MESSAGE_INTERVAL, MAV.MAVLINK_MSG_ID_ATTITUDE, att_us, retry=True)
            self.streams_requested = True
        if self.first_reply_at is None or now - self.first_reply_at < STREAM_BEFORE_OFFBOARD_S:
            return
        if mode != PX4_MAIN_MODE_OFFBOARD:
            if now - self.pending.get(MAV.MAV_CMD_DO_SET_MODE, 0.0) >= COMMAND_RETRY_S:
                log.info("asking for OFFBOARD")
                self._command(MAV.MAV_CMD_DO_SET_MODE, MAV.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, PX4_MAIN_MODE_OFFBOARD)
        elif not armed and now - self.pending.get(MAV.MAV_CMD_COMPONENT_ARM_DISARM, 0.0) >= COMMAND_RETRY_S:
            log.info("arming")
            self._command(MAV.MAV_CMD_COMPONENT_ARM_DISARM, 1.0)

    def _on_message(self, m, received_at: float) -> None:
        kind = m.get_type()
        if kind == "ATTITUDE":
            att = codec.msg_to_attitude(m)
            if attitude_valid(att):
                self._attitude = att
            else:
                self._reject("ATTITUDE", att)
        elif kind == "HIL_STATE_QUATERNION":
            truth = codec.msg_to_truth_euler(m)
            if within(truth, 3.1416):
                self._truth = truth
            else:
                self._reject("HIL_STATE_QUATERNION", truth)
        elif kind == "HIGHRES_IMU" and m.get_srcComponent() == VEHICLE_COMPID:
            self.on_sample(m, received_at)
        elif kind == "HEARTBEAT" and m.get_srcComponent() == VEHICLE_COMPID:
            if self.target is None:
                self.target = (m.get_srcSystem(), m.get_srcComponent())
                log.info("autopilot found: system %d component %d (autopilot type %d)", *self.target, m.autopilot)
            armed = bool(m.base_mode & MAV.MAV_MODE_FLAG_SAFETY_ARMED)
            self.vehicle_mode = (armed, px4_main_mode(m.custom_mode))
        elif kind == "TIMESYNC" and m.tc1 != 0 and m.ts1 in self._timesync_sent:
            now_ns = time.monotonic_ns()
            rtt_ns = now_ns - m.ts1
            self.timesync_rtt_us.append(rtt_ns / 1000.0)
            self.clock_offset_ns = m.tc1 - (m.ts1 + now_ns) // 2  # vehicle clock minus ours
            self._timesync_sent.discard(m.ts1)
        elif kind == "COMMAND_ACK":
            self._on_ack(m)
        elif kind.startswith("PARAM_"):
            self._on_param(m, self.ep)
        elif kind == "STATUSTEXT":
            text = m.text if isinstance(m.text, str) else m.text.decode(errors="replace")
            log.info("vehicle: %s", text)
            if text.startswith((SIM_COMPLETE, SIM_STOPPED)) and self.opts.exit_on_complete:
                self.stop = True

    def _on_param(self, m, ep) -> None:
        before = self.param_server.rejected_sets
        replies = self.param_server.handle(m)
        for r in replies:
            if r.get_type() == "STATUSTEXT":
                log.warning("%s", r.text)
        if m.get_type() == "PARAM_SET" and replies and self.param_server.rejected_sets == before:
            log.info("parameter %s = %g", replies[0].param_id, replies[0].param_value)
        for r in replies:  # one datagram each: a long list stays under any MTU
            ep.send(r)

    def _on_ack(self, m) -> None:
        for entry in self.unacked:  # the ACK names the command only: it settles the oldest one
            if entry[0].command == m.command:
                self.unacked.remove(entry)
                break
        names = {MAV.MAV_CMD_DO_SET_MODE: "OFFBOARD", MAV.MAV_CMD_COMPONENT_ARM_DISARM: "arm"}
        ok = m.result == MAV.MAV_RESULT_ACCEPTED
        if m.command == MAV.MAV_CMD_DO_SET_MODE and ok:
            self.vehicle_mode = (self.vehicle_mode[0], PX4_MAIN_MODE_OFFBOARD)
        if m.command == MAV.MAV_CMD_COMPONENT_ARM_DISARM and ok:
            self.vehicle_mode = (True, self.vehicle_mode[1])
        if m.command in names:
            log.info("%s %s", names[m.command], "accepted" if ok else f"refused (result {m.result}), will retry")

    # --- main loop ---------------------------------------------------------------------------------

    def run(self) -> int:
        signal.signal(signal.SIGTERM, lambda *_: setattr(self, "stop", True))
        log.info(
            "controller %s (%s output) listening on %s%s",
            self.opts.controller,
            self.opts.output,
            self.opts.connect_url,
            ", signing on" if self.opts.signing_key else "",
        )
        gc.freeze()  # no collector pauses in flight: see vehicle/runner.py
        gc.disable()
        try:
            while not self.stop:
                # spin only where samples follow our replies within 0.5 ms (lockstep): there the
                # ~100 us wake-up from select() is most of the step; at 200 Hz it would waste a core
                spin = SPIN_S if self._gap_ewma_s < 0.0005 else 0.0
                msgs = self.ep.receive(0.05, spin_s=spin)
                received_at = time.perf_counter()
                for m in msgs:
                    try:
                        self._on_message(m, received_at)
                    except Exception:  # noqa: BLE001 - input from the network never stops the controller
                        self.bad_messages += 1
                        if self.bad_messages <= 5:  # the first few in full, then only counted
                            log.exception("could not handle %s (%d so far)", m.get_type(), self.bad_messages)
                if self.gcs:  # the ground station's requests: parameters
                    for m in self.gcs.receive(0.0):
                        try:
                            if m.get_type().startswith("PARAM_"):
                                self._on_param(m, self.gcs)
                            elif m.get_type() == "FILE_TRANSFER_PROTOCOL":
                                nak = ftp.nak_for(m, VEHICLE_SYSID, CONTROLLER_COMPID)
                                if nak is not None:
                                    self.gcs.send(nak)
                        except Exception:  # noqa: BLE001 - input from the network never stops the controller
                            self.bad_messages += 1
                            log.exception("could not handle %s", m.get_type())
                now = time.monotonic()
                if self.collect_every.due(now):
                    gc.collect(1)  # once a minute; reference counting frees the rest
                if self.heartbeat_every.due(now):
                    if (
                        self._last_sample_at is not None
                        and self._silent_since is None
                        and now - self._last_sample_at > SILENT_S
                    ):
                        self._silent_since = self._last_sample_at
                        log.warning(
                            "no samples from the autopilot for %.0f s (it stopped, or the link is down): waiting",
                            SILENT_S,
                        )
                    beat = heartbeat(MAV.MAV_TYPE_ONBOARD_CONTROLLER, MAV.MAV_AUTOPILOT_INVALID)
                    self.ep.send(beat)
                    if self.gcs:
                        self.gcs.send(beat, self._sys_status())
                    self._announce_signing_rejects()
                    if self.target is not None:  # TIMESYNC: clock offset and round trip, once a second
                        ts1 = time.monotonic_ns()
                        self._timesync_sent = {t for t in self._timesync_sent if ts1 - t < 5_000_000_000} | {ts1}
                        self.ep.send(MAV.MAVLink_timesync_message(0, ts1))
                self._advance_handshake(now)
                self._retry_unacked(now)
                if self.health:
                    self.health.poll(lambda: heartbeat(MAV.MAV_TYPE_ONBOARD_CONTROLLER, MAV.MAV_AUTOPILOT_INVALID), now)
        except KeyboardInterrupt:
            log.info("interrupted")
        finally:
            self._announce_signing_rejects()
            log.info("link counters: %s", ", ".join(f"{k} {v}" for k, v in self.counters().items()))
            for ep in (self.ep, self.gcs):
                if ep is not None and ep.parser.stats.signing_rejects:
                    log.info("signing rejects on %s: %s", ep.url, ep.parser.stats.signing_summary())
            self._write()
        return 0

    def _write(self) -> None:
        out = self.opts.out_dir
        if out is None or not len(self.rows):
            return
        out.mkdir(parents=True, exist_ok=True)
        data = columns(self.rows, CONTROLLER_COLUMNS)
        data["turnaround_us"] = self.turnaround_us.table()[-len(self.rows) :, 0]
        data["timesync_rtt_us"] = np.asarray(self.timesync_rtt_us, dtype=float)
        usage = process_usage()
        data["process"] = np.array([usage["cpu_s"], usage["rss_mb"], usage["wall_s"]])
        data["counters"] = np.array(json.dumps(self.counters()))
        np.savez_compressed(out / "controller_record.npz", **data)
        log.info(
            "wrote %s (%d steps; %d repeated samples answered from cache: the pre-flight hold and lockstep resends)",
            out / "controller_record.npz",
            len(self.rows),
            self.repeats_answered,
        )
