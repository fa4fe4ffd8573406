"""The companion-computer process: link + EKF + controller, nothing else.

It listens where PX4 SITL sends offboard traffic (`udpin:0.0.0.0:14540`), heartbeats as an onboard
controller (compid 191), waits for the autopilot's heartbeat, asks for the IMU and attitude streams,
and answers every HIGHRES_IMU with a SET_ACTUATOR_CONTROL_TARGET echoing its `time_usec`. A repeated
sample (a lockstep resend) is answered with the same bytes, without touching the controller's state.
Once setpoints have streamed for longer than PX4 asks, it switches the autopilot to OFFBOARD and arms,
retrying on refusals. Time going backwards means the vehicle rebooted: estimator and gains reset.

Until the autopilot's heartbeat it says it is waiting, and reminds every 5 s. The scenario line
(STATUSTEXT `sitl-iasmc controller=...`, for `report`) goes to the ground station at the first step and
again whenever a new ground station heartbeats, not on a cadence. With `summary`, it also asks our
vehicle for its state each step (DEBUG_FLOAT_ARRAY VEHICLE) and, when the flight ends, prints the
results table `run` prints, from both sides' rows (the vehicle's crossed the wire as float32).

The rules are pure and live elsewhere (sitl_iasmc/companion.py: sample gate, handshake, TIMESYNC;
sitl_iasmc/param_server.py); this module reads the sockets, calls them, and sends what they return.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import signal
import time
from pathlib import Path

import numpy as np

from sitl_iasmc import messages as msg
from sitl_iasmc.cadence import Every
from sitl_iasmc.companion import INVALID, REBOOT, REPEAT, STALE, Handshake, SampleGate, TimeSyncClock
from sitl_iasmc.control.pipeline import FlightController
from sitl_iasmc.frames import euler_to_quat, quat_to_euler
from sitl_iasmc.layout import CONTROLLER, VEHICLE
from sitl_iasmc.link import ftp, ports, telemetry
from sitl_iasmc.link.endpoint import Endpoint
from sitl_iasmc.link.health import HealthPort
from sitl_iasmc.mavconst import (
    ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE,
    CONTROLLER_COMPID,
    MAV_AUTOPILOT_INVALID,
    MAV_TYPE_GCS,
    MAV_TYPE_ONBOARD_CONTROLLER,
    VEHICLE_COMPID,
    VEHICLE_SYSID,
)
from sitl_iasmc.param_server import ParamServer
from sitl_iasmc.params import Params
from sitl_iasmc.procutil import process_usage
from sitl_iasmc.record import RowStore, columns
from sitl_iasmc.runtime import (
    FlightGc,
    GroundStations,
    HandlerErrors,
    PeerWait,
    SpinPolicy,
    is_end_text,
    log_link_summary,
    signing_announcements,
)
from sitl_iasmc.tuning import controller_params

log = logging.getLogger("controller")

HEARTBEAT = msg.Heartbeat(MAV_TYPE_ONBOARD_CONTROLLER, MAV_AUTOPILOT_INVALID)
LEVEL = (1.0, 0.0, 0.0, 0.0)


@dataclasses.dataclass
class ControllerOptions:
    connect_url: str = ports.CONTROLLER_CONNECT_URL
    gcs_url: str | None = ports.VEHICLE_GCS_URL
    controller: str = "iasmc"
    output: str = "motors"
    out_dir: Path | None = None
    exit_on_complete: bool = True
    signing_key: bytes | None = None
    health_url: str | None = None  # answers probes' heartbeats (link/health.py)
    # ask the vehicle for its state each step and print the results at the end (the CLI's default; `run`
    # merges the two records itself and turns it off)
    summary: bool = False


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
        self.full_thrust_n = self.fc.mixer.full_thrust_n
        self.use_truth = params.scenario.attitude_feedback == "truth"
        self.param_server = ParamServer(controller_params(self.fc), VEHICLE_SYSID, CONTROLLER_COMPID)
        self.gate = SampleGate()
        self.handshake = Handshake(params.scenario.control_dt_s, params.sensors.attitude_rate_hz, opts.summary)
        self.waiting = PeerWait(log, "vehicle", f"on {opts.connect_url}")
        self.stations = GroundStations()
        self.timesync = TimeSyncClock()
        self.spin = SpinPolicy()
        self.errors = HandlerErrors(log)
        self.flight_gc = FlightGc()
        self.recording = opts.out_dir is not None or opts.summary
        self.vehicle_rows: dict[int, tuple] = {}  # time_usec -> the vehicle's record row (summary)
        self._first_reply_at: float | None = None
        self.steps = 0
        self.rows = RowStore(CONTROLLER.record_width)
        self.turnaround_us = RowStore(1)
        self.last_reply = None  # the Packet answering the latest sample
        self.resets = 0
        self._turnaround = 0.0
        self._last_reply_at: float | None = None
        self.stop = False
        self._attitude = None
        self._truth = None
        self.heartbeat_every = Every(1.0)
        self.att_target_every = max(1, int(round(0.02 / params.scenario.control_dt_s)))  # 50 Hz
        self._handlers = {
            msg.Attitude: self._on_attitude,
            msg.HilStateQuaternion: self._on_truth,
            msg.HighresImu: self._on_imu,
            msg.Heartbeat: lambda m, _: self.handshake.on_heartbeat(m),
            msg.TimeSync: lambda m, _: self.timesync.on_message(m, time.monotonic_ns()),
            msg.CommandAck: lambda m, _: self.handshake.on_ack(m),
            msg.ParamRequestList: lambda m, _: self._on_param(m, self.ep),
            msg.ParamRequestRead: lambda m, _: self._on_param(m, self.ep),
            msg.ParamSet: lambda m, _: self._on_param(m, self.ep),
            msg.StatusText: self._on_statustext,
            msg.DebugFloatArray: self._on_vehicle_state,
        }

    # --- samples -----------------------------------------------------------------------------------

    def _on_imu(self, m: msg.HighresImu, received_at: float) -> None:
        if m.source[1] == VEHICLE_COMPID:
            self.on_sample(m, received_at)

    def on_sample(self, m: msg.HighresImu, received_at: float) -> None:
        imu = m.sample
        verdict = self.gate.admit(imu, time.monotonic())
        if verdict in (INVALID, STALE):
            return
        if verdict == REPEAT:
            self.ep.write(self.last_reply)
            return
        if verdict == REBOOT:
            self._reset_for_new_flight()
        t = imu.time_usec
        if self._last_reply_at is not None:
            self.spin.note_gap(received_at - self._last_reply_at)
        att = self._attitude if self._attitude is not None and self._attitude.time_usec == (t // 1000) * 1000 else None
        truth = self._truth if self.use_truth else None
        cmd = self.fc.step(imu, att, truth)
        target = self.handshake.autopilot
        if self.opts.output == "attitude-target":
            st = self.fc.last_status
            thrust = min(1.0, st.thrust_n / self.full_thrust_n)
            reply = msg.SetAttitudeTarget(
                t // 1000, ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE, LEVEL, st.rate_sp, thrust, target
            )
        else:
            reply = msg.ActuatorControlTarget(cmd.time_usec, cmd.controls, 0, target)
        self.last_reply = self.ep.pack(reply)
        self.ep.write(self.last_reply)
        self._last_reply_at = time.perf_counter()
        if self._first_reply_at is None and t > 0:  # the flight's first step after the pre-flight hold
            self._first_reply_at = self._last_reply_at
        self._turnaround = (self._last_reply_at - received_at) * 1e6
        self.gate.answered(t)
        self.steps += 1
        if self.recording:  # ~280 bytes a step, kept only when there is somewhere to write it
            self.rows.append(CONTROLLER.record_row(self.fc.last_status))
            self.turnaround_us.append((self._turnaround,))
        self.handshake.replied(time.monotonic())
        if self.gcs:
            self._telemetry()

    def _on_attitude(self, m: msg.Attitude, _received_at: float) -> None:
        att = self.gate.attitude(m.sample)
        if att is not None:
            self._attitude = att

    def _on_truth(self, m: msg.HilStateQuaternion, _received_at: float) -> None:
        euler = self.gate.truth(quat_to_euler(m.quaternion))
        if euler is not None:
            self._truth = euler

    def _on_vehicle_state(self, m: msg.DebugFloatArray, _received_at: float) -> None:
        """Our vehicle's record row of one step (asked for with `summary`): kept for the results."""
        if (
            self.opts.summary
            and m.source[1] == VEHICLE_COMPID
            and m.array_id == VEHICLE.array_id
            and m.name == VEHICLE.name
        ):
            self.vehicle_rows[m.time_usec] = VEHICLE.row_from_telemetry(m.time_usec, m.data)

    def _on_statustext(self, m: msg.StatusText, _received_at: float) -> None:
        log.info("vehicle: %s", m.text)
        if is_end_text(m.text) and self.opts.exit_on_complete:
            self.stop = True

    def _sys_status(self) -> msg.SysStatus:
        """The controller's link health, to the ground station, like the vehicle's: errors_comm =
        undecodable, unsigned or foreign datagrams and unknown message ids; errors_count1..4 = rejected
        samples (NaN, inf, out of range), handler errors, stale samples (duplicates, reordered), repeated
        samples answered."""
        k = self.counters()
        return msg.SysStatus(
            errors_comm=k["bad_datagrams"] + k["unknown_messages"] + k["foreign_datagrams"],
            errors_count=(k["rejected_samples"], k["handler_errors"], k["stale_samples"], k["repeated_samples"]),
        )

    def counters(self) -> dict[str, int]:
        stats = self.ep.parser.stats
        return {
            "bad_datagrams": stats.bad_datagrams,
            "foreign_datagrams": self.ep.foreign_datagrams,
            "unknown_messages": stats.unknown_messages,
            "not_for_us": self.param_server.not_for_us,
            "rejected_params": self.param_server.rejected_sets,
            "signing_rejected": stats.signing_rejected,
            "rejected_samples": self.gate.rejected_samples,
            "handler_errors": self.errors.count,
            "stale_samples": self.gate.stale_samples,
            "repeated_samples": self.gate.repeats_answered,
            "resets": self.resets,
        }

    def _announce_signing_rejects(self) -> None:
        texts = signing_announcements(log, (self.ep, self.gcs))
        if texts and self.gcs:
            for text in texts:
                self.gcs.send(text)

    def _reset_for_new_flight(self) -> None:
        """Fresh estimator, gains and handshake: streams, OFFBOARD and arming are asked for again."""
        self.fc.reset()
        self.rows.clear()
        self.turnaround_us.clear()
        self.vehicle_rows.clear()
        self._first_reply_at = None
        self.steps = 0
        self.resets += 1
        self.handshake.reset()
        self._attitude = self._truth = None

    def _telemetry(self) -> None:
        """Internals every step (a tlog then rebuilds the record), ATTITUDE_TARGET at 50 Hz."""
        st = self.fc.last_status
        out = [telemetry.message(CONTROLLER, st, self._turnaround)]
        if self.steps % self.att_target_every == 1 or self.att_target_every == 1:
            q = euler_to_quat(*st.setpoint.eta)
            out.append(msg.AttitudeTarget(st.time_usec // 1000, q, st.rate_sp, st.thrust_n / self.full_thrust_n))
        if self.steps == 1:
            out.append(self._scenario_text())
        self.gcs.send(*out)

    def _scenario_text(self) -> msg.StatusText:
        """What flies, for `report` and the dashboard: at the first step, and again to each ground station
        that appears later (`_on_gcs_message`): a ground station started late still learns it, and nobody
        sees it once a second."""
        return msg.StatusText(telemetry.scenario_text(controller=self.opts.controller, output=self.opts.output))

    # --- parameters and the ground station ----------------------------------------------------------

    def _on_param(self, m, ep: Endpoint) -> None:
        applied = self.param_server.applied_sets
        replies = self.param_server.handle(m, time.monotonic())
        for r in replies:
            if isinstance(r, msg.StatusText):
                log.warning("%s", r.text)
        if self.param_server.applied_sets != applied:
            log.info("parameter %s = %g", replies[0].name, replies[0].value)
        for r in replies:  # one datagram each: a long list stays under any MTU
            ep.send(r)

    def _on_gcs_message(self, m) -> None:
        """The ground station's requests: parameters; MAVFTP is refused at once. A new ground station's
        heartbeat (runtime.GroundStations) is told what flies, once the flight has begun (before, the
        first step tells everyone)."""
        if isinstance(m, msg.Heartbeat):
            if m.mav_type == MAV_TYPE_GCS and self.stations.heard(m.source, time.monotonic()) and self.steps:
                log.info("ground station %d:%d heard: telling it what flies", *m.source)
                self.gcs.send(self._scenario_text())
        elif isinstance(m, msg.ParamRequestList | msg.ParamRequestRead | msg.ParamSet):
            self._on_param(m, self.gcs)
        elif isinstance(m, msg.FileTransfer):
            nak = ftp.nak_for(m, VEHICLE_SYSID, CONTROLLER_COMPID)
            if nak is not None:
                self.gcs.send(nak)

    def _on_message(self, m, received_at: float) -> None:
        handler = self._handlers.get(type(m))
        if handler is not None:
            handler(m, received_at)

    # --- main loop ---------------------------------------------------------------------------------

    def _dispatch(self, msgs, on, *args) -> None:
        for m in msgs:
            try:
                on(m, *args)
            except Exception:  # noqa: BLE001 - input from the network never stops the controller
                self.errors.note(m.kind, time.monotonic())

    def _once_a_second(self, now: float) -> None:
        self.gate.check_silence(now)
        self.ep.send(HEARTBEAT)
        if self.gcs:
            self.gcs.send(HEARTBEAT, self._sys_status())
        self._announce_signing_rejects()
        if self.handshake.target is not None:  # TIMESYNC: clock offset and round trip, once a second
            self.ep.send(self.timesync.request(time.monotonic_ns()))

    def run(self) -> int:
        signal.signal(signal.SIGTERM, lambda *_: setattr(self, "stop", True))
        log.info(
            "controller %s (%s output) listening on %s%s",
            self.opts.controller,
            self.opts.output,
            self.opts.connect_url,
            ", signing on" if self.opts.signing_key else "",
        )
        self.flight_gc.start()
        try:
            while not self.stop:
                msgs = self.ep.receive_typed(0.05, spin_s=self.spin.spin_s())
                self._dispatch(msgs, self._on_message, time.perf_counter())
                if self.gcs:
                    self._dispatch(self.gcs.receive_typed(0.0), self._on_gcs_message)
                now = time.monotonic()
                self.flight_gc.poll(now)
                if self.heartbeat_every.due(now):
                    self._once_a_second(now)
                for cmd in self.handshake.due(now):
                    self.ep.send(cmd)
                if not self.waiting.done:  # (the handshake logs "autopilot found")
                    if self.handshake.target is None:
                        self.waiting.poll(now)
                    else:
                        self.waiting.found()
                if self.health:
                    self.health.poll(lambda: HEARTBEAT, now)
        except KeyboardInterrupt:
            log.info("interrupted")
        finally:
            self._announce_signing_rejects()
            log_link_summary(log, self.counters(), (self.ep, self.gcs))
            self._write()
            if self.opts.summary:
                self._print_results()
        return 0

    def _write(self) -> None:
        out = self.opts.out_dir
        if out is None or not len(self.rows):
            return
        out.mkdir(parents=True, exist_ok=True)
        data = columns(self.rows, CONTROLLER.record_columns)
        data["turnaround_us"] = self.turnaround_us.table()[-len(self.rows) :, 0]
        data["timesync_rtt_us"] = np.asarray(self.timesync.rtt_us, dtype=float)
        usage = process_usage()
        data["process"] = np.array([usage["cpu_s"], usage["rss_mb"], usage["wall_s"]])
        data["counters"] = np.array(json.dumps(self.counters()))
        np.savez_compressed(out / "controller_record.npz", **data)
        log.info(
            "wrote %s (%d steps; %d repeated samples answered from cache: the pre-flight hold and lockstep resends)",
            out / "controller_record.npz",
            len(self.rows),
            self.gate.repeats_answered,
        )

    def _print_results(self) -> None:
        """The results table `run` prints, from this side's rows and the vehicle's (DEBUG_FLOAT_ARRAY
        VEHICLE, float32 on the wire) at the steps both have; or one line saying why there is none."""
        import sys

        if not len(self.rows):
            print("results: none (no control step was flown)", file=sys.stderr)
            return
        if not self.vehicle_rows:
            print(
                "results: none (the autopilot sent no DEBUG_FLOAT_ARRAY VEHICLE: only this project's vehicle"
                " does; `sitl-iasmc report` of a ground station's tlog has them)",
                file=sys.stderr,
            )
            return
        from sitl_iasmc.cli.common import console
        from sitl_iasmc.orchestra import print_results, two_sided_record

        ctl = columns(self.rows, CONTROLLER.record_columns)
        ctl["turnaround_us"] = self.turnaround_us.table()[-len(self.rows) :, 0]
        wall_s = (self._last_reply_at or 0.0) - (self._first_reply_at or 0.0)
        rec, run = two_sided_record(self.vehicle_rows, ctl, self.params, self.opts.controller, self.opts.output, wall_s)
        if rec is None:
            print("results: none (the vehicle's rows and ours share no control step)", file=sys.stderr)
            return
        print_results(console(), run, self.params, self.opts.output, "the vehicle's side crossed the wire as float32")
