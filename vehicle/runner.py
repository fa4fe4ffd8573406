"""The vehicle process: the vehicle core behind the autopilot face, on real UDP sockets.

A loop that reads, calls pure objects and sends: the schedule (vehicle/schedule.py: the pre-flight
hold, lockstep, real time) decides when to advance, send and wait; the autopilot (vehicle/autopilot.py)
applies PX4's rules to what arrives; the onboard controllers (vehicle/onboard.py) fly SET_ATTITUDE_TARGET
and the failsafe; the parameter server (sitl_iasmc/param_server.py) answers PARAM_*. This module owns
the sockets and the clocks: the autopilot's rules (streaming, COM_OF_LOSS_T) run on the wall clock in
both modes.

Until a controller is heard it says it is waiting, and reminds every 5 s. The scenario line (STATUSTEXT
`sitl-iasmc scenario=...`) goes out when the flight starts and again to each ground station that
heartbeats later. A controller may ask (SET_MESSAGE_INTERVAL, offboard link) for the per-step
DEBUG_FLOAT_ARRAY VEHICLE the ground station gets: it then rides in each sample's datagram, and the
last one is sent again before the end, so the controller can print the flight's results.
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
from sitl_iasmc import metrics
from sitl_iasmc.cadence import Budget, Every
from sitl_iasmc.layout import VEHICLE
from sitl_iasmc.link import ftp, ports, telemetry
from sitl_iasmc.link.endpoint import Endpoint
from sitl_iasmc.link.health import HealthPort
from sitl_iasmc.mavconst import (
    MAV_AUTOPILOT_PX4,
    MAV_SYS_STATUS_SENSOR_3D_ACCEL,
    MAV_SYS_STATUS_SENSOR_3D_GYRO,
    MAV_SYS_STATUS_SENSOR_3D_MAG,
    MAV_TYPE_GCS,
    MAV_TYPE_QUADROTOR,
    MAVLINK_MSG_ID_ATTITUDE,
    MAVLINK_MSG_ID_ATTITUDE_QUATERNION,
    MAVLINK_MSG_ID_DEBUG_FLOAT_ARRAY,
    MAVLINK_MSG_ID_HIGHRES_IMU,
    MAVLINK_MSG_ID_HIL_STATE_QUATERNION,
    MAVLINK_MSG_ID_LOCAL_POSITION_NED,
    VEHICLE_COMPID,
    VEHICLE_SYSID,
)
from sitl_iasmc.param_server import ParamServer
from sitl_iasmc.params import Params
from sitl_iasmc.procutil import process_usage
from sitl_iasmc.record import RowStore, columns
from sitl_iasmc.reference import HarmonicReference
from sitl_iasmc.runtime import (
    FlightGc,
    GroundStations,
    HandlerErrors,
    PeerWait,
    end_text,
    log_link_summary,
    signing_announcements,
)
from sitl_iasmc.truth import group as truth_group
from vehicle.autopilot import Autopilot
from vehicle.model import VehicleModel
from vehicle.onboard import Onboard
from vehicle.parameters import vehicle_params
from vehicle.schedule import Schedule
from vehicle.streams import OFF, StreamRates

log = logging.getLogger("vehicle")

SENSORS = MAV_SYS_STATUS_SENSOR_3D_GYRO | MAV_SYS_STATUS_SENSOR_3D_ACCEL | MAV_SYS_STATUS_SENSOR_3D_MAG
BATTERY_MV = 12600
REFUSALS_TOLD_PER_S = 5


@dataclasses.dataclass
class VehicleOptions:
    offboard_url: str = ports.VEHICLE_OFFBOARD_URL
    gcs_url: str | None = ports.VEHICLE_GCS_URL
    lockstep: bool = True
    output: str = "motors"
    out_dir: Path | None = None
    duration_s: float | None = None  # None: the scenario's; 0: until stopped
    offboard_loss_timeout_s: float = 1.0
    signing_key: bytes | None = None
    health_url: str | None = None  # answers probes' heartbeats (link/health.py)


class VehicleProcess:
    def __init__(self, params: Params, opts: VehicleOptions):
        self.params, self.opts = params, opts
        self.model = VehicleModel(params)
        dt_us = int(round(params.scenario.control_dt_s * 1e6))
        att_us = int(round(1e6 / params.sensors.attitude_rate_hz))
        # the vehicle's state each step (DEBUG_FLOAT_ARRAY VEHICLE) only if the controller asks for it
        self.offboard_streams = StreamRates({MAVLINK_MSG_ID_ATTITUDE: att_us, MAVLINK_MSG_ID_DEBUG_FLOAT_ARRAY: OFF})
        self.gcs_streams = StreamRates(
            {
                # ground truth at every control step in lockstep (a tlog then holds the whole flight), else 50 Hz
                MAVLINK_MSG_ID_HIL_STATE_QUATERNION: dt_us if opts.lockstep else max(dt_us, 20_000),
                MAVLINK_MSG_ID_ATTITUDE: max(dt_us, 20_000),
                MAVLINK_MSG_ID_ATTITUDE_QUATERNION: max(dt_us, 20_000),
                MAVLINK_MSG_ID_LOCAL_POSITION_NED: max(dt_us, 33_333),
                MAVLINK_MSG_ID_HIGHRES_IMU: OFF,
                MAVLINK_MSG_ID_DEBUG_FLOAT_ARRAY: dt_us,  # the record's vehicle side, for `report`
            }
        )
        self.autopilot = Autopilot(
            output=opts.output,
            offboard_loss_timeout_s=opts.offboard_loss_timeout_s,
            links={"offboard": self.offboard_streams, "gcs": self.gcs_streams},
        )
        key = opts.signing_key
        self.offboard = Endpoint(opts.offboard_url, VEHICLE_SYSID, VEHICLE_COMPID, key, link_id=1)
        self.gcs = Endpoint(opts.gcs_url, VEHICLE_SYSID, VEHICLE_COMPID, key, link_id=2) if opts.gcs_url else None
        self.health = HealthPort(opts.health_url, VEHICLE_SYSID, VEHICLE_COMPID) if opts.health_url else None
        self.reference = HarmonicReference(params.reference)
        self.param_server = ParamServer(vehicle_params(self.autopilot, self.gcs_streams), VEHICLE_SYSID, VEHICLE_COMPID)
        self.onboard = Onboard(params, self.model.autopilot_mixer)
        sc = params.scenario
        self.duration_s = sc.duration_s if opts.duration_s is None else opts.duration_s
        self.dt_s = sc.control_dt_s
        self.steps_total = int(round(self.duration_s / self.dt_s)) if self.duration_s > 0 else None
        self.send_truth = sc.attitude_feedback == "truth"
        self.recording = opts.out_dir is not None
        self.steps = 0
        self.rows = RowStore(VEHICLE.record_width)
        self.eta_d = RowStore(3)
        self.stop = False
        self.heartbeat_every = Every(1.0)
        self.status_every = Every(0.5)
        self.flight_gc = FlightGc()
        self.flight_wall_s = 0.0
        self.errors = HandlerErrors(log)
        self.refusals = Budget(REFUSALS_TOLD_PER_S, 1.0)  # command refusal STATUSTEXTs (and log lines) a second
        self.boot_ns = time.monotonic_ns()
        self._last_state = None
        self.failsafe_steps = 0
        self._attitude = None
        self._state_msg = None  # the latest DEBUG_FLOAT_ARRAY VEHICLE sent to the controller
        self._scenario_text: msg.StatusText | None = None  # once the flight has started
        self.waiting = PeerWait(log, "controller", f"on {opts.offboard_url}")
        self.stations = GroundStations()
        self.schedule = Schedule(
            self, time.monotonic, self.dt_s, self.model.rotors.delay_us >= self.model.control_dt_us
        )
        self._sample = self._sense()

    # --- the schedule's port (vehicle/schedule.py) ----------------------------------------------------

    @property
    def time_usec(self) -> int:
        return self.model.time_usec

    @property
    def failsafe(self) -> bool:
        return self.autopilot.failsafe

    @property
    def flying_offboard(self) -> bool:
        return self.autopilot.flying_offboard

    def completed(self) -> bool:
        """The scenario flown to its end (not stopped early, nor flown until stopped)."""
        return self.steps_total is not None and self.steps >= self.steps_total

    def done(self) -> bool:
        return self.stop or self.completed()

    def current(self):
        return self.model.time_usec, self._gyro, self._sample

    def write(self, sample) -> None:
        self.offboard.write(sample)

    def receive(self, timeout_s: float, spin_s: float = 0.0):
        msgs = self.offboard.receive_typed(timeout_s, spin_s)
        return self._handle(msgs, time.monotonic())

    def retransmitted(self) -> None:
        self.autopilot.counters.retransmits += 1

    def sleep(self, seconds: float) -> None:
        time.sleep(seconds)

    def apply(self, cmd, at_usec: int, gyro) -> None:
        """Queue cmd as given at at_usec (None: the rotors hold the last one; a RateTarget: held and
        flown by the onboard rate loop)."""
        for c in self.onboard.commands(cmd, gyro, at_usec):
            self.model.actuate(c, at_usec)

    def advance(self) -> None:
        """One control period of physics, its record row, and the next sample."""
        m = self.model
        m.advance()
        self.steps += 1
        if self.recording:  # ~160 bytes a step, kept only when there is somewhere to write it
            self.rows.append(VEHICLE.record_row(self._truth, self._bias_true, m.applied_wrench))
            self.eta_d.append(self.reference.at(self._truth.time_usec * 1e-6).eta)
        t_usec = self._truth.time_usec
        to_gcs = self.gcs is not None and self.gcs_streams.due(MAVLINK_MSG_ID_DEBUG_FLOAT_ARRAY, t_usec)
        to_offboard = self.offboard_streams.due(MAVLINK_MSG_ID_DEBUG_FLOAT_ARRAY, t_usec)
        state = None
        if to_gcs or to_offboard:
            state = telemetry.message(VEHICLE, self._truth, self._bias_true, m.applied_wrench)
            if to_gcs:
                self.gcs.send(state)
        if to_offboard:
            self._state_msg = state
        self._sample = self._sense(state if to_offboard else None)
        if self.gcs:
            self._gcs_telemetry()

    def failsafe_step(self) -> None:
        self.failsafe_steps += 1
        self.apply(self.onboard.failsafe_command(self._truth), self.model.time_usec, self._gyro)
        self.advance()

    def service(self, now: float) -> None:
        ap = self.autopilot
        state = (ap.armed, ap.main_mode, ap.sub_mode, ap.failsafe)
        # 1 Hz on the wall clock, and at once on a change of mode, arming or failsafe: a lockstep
        # flight may last less than a wall-clock second
        if self.heartbeat_every.due(now) or state != self._last_state:
            self._last_state = state
            self.broadcast(self._heartbeat())
        self.flight_gc.poll(now)
        if self.status_every.due(now):
            self.broadcast(self._sys_status())
        for text in self.autopilot.check_offboard_loss(now):
            log.warning("%s", text.text)
            self.broadcast(text)
        if self.gcs:  # commands from the ground station (arming, modes, stream rates) too
            self._handle(self.gcs.receive_typed(0.0), now, "gcs")
        if self.health:
            self.health.poll(self._heartbeat, now)
        self.waiting.poll(now)
        for text in signing_announcements(log, (self.offboard, self.gcs)):  # signing rejects, once per source
            self.broadcast(text)

    # --- messages ----------------------------------------------------------------------------------

    def _sense(self, state=None):
        """The next sample's datagram (with `state`, the step just flown's DEBUG_FLOAT_ARRAY VEHICLE, if
        the controller asked for it)."""
        imu, attitude, truth = self.model.sense()
        self._gyro = imu.gyro_rad_s
        self._bias_true = self.model.gyro.total_bias
        self._truth = truth
        self._imu = imu
        out = []
        if attitude is not None:
            self._attitude = attitude
            if self.offboard_streams.due(MAVLINK_MSG_ID_ATTITUDE, attitude.time_usec):
                out.append(msg.Attitude(attitude, truth.rates_rad_s))
        out.append(msg.HighresImu(imu))
        if self.send_truth:
            out.append(msg.HilStateQuaternion.of(truth))
        if state is not None:
            out.append(state)
        return self.offboard.pack(*out)

    def _heartbeat(self) -> msg.Heartbeat:
        ap = self.autopilot
        return msg.Heartbeat(
            MAV_TYPE_QUADROTOR, MAV_AUTOPILOT_PX4, ap.base_mode(), ap.custom_mode(), ap.system_status()
        )

    def _sys_status(self) -> msg.SysStatus:
        """Link health: errors_comm = undecodable, unsigned or foreign datagrams (from an address other
        than the peer's) and frames of unknown message ids; errors_count1..4 = rejected setpoints,
        rejected commands, lockstep retransmits, ignored setpoints (valid, but not armed in OFFBOARD, or
        older than one already applied)."""
        k = self.counters()
        return msg.SysStatus(
            SENSORS,
            SENSORS,
            SENSORS,
            BATTERY_MV,
            errors_comm=k["bad_datagrams"] + k["unknown_messages"] + k["foreign_datagrams"],
            errors_count=(k["rejected_setpoints"], k["rejected_commands"], k["retransmits"], k["ignored_setpoints"]),
        )

    def counters(self) -> dict[str, int]:
        c, eps = self.autopilot.counters, [ep for ep in (self.offboard, self.gcs) if ep]
        return {
            "bad_datagrams": sum(ep.parser.stats.bad_datagrams for ep in eps),
            "foreign_datagrams": sum(ep.foreign_datagrams for ep in eps),
            "unknown_messages": sum(ep.parser.stats.unknown_messages for ep in eps),
            "signing_rejected": sum(ep.parser.stats.signing_rejected for ep in eps),
            "rejected_setpoints": c.rejected_setpoints,
            "rejected_commands": c.rejected_commands,
            "ignored_setpoints": c.ignored_setpoints,
            "retransmits": c.retransmits,
            "handler_errors": self.errors.count,
            "not_for_us": c.not_for_us + self.param_server.not_for_us,
            "rejected_params": self.param_server.rejected_sets,
        }

    def broadcast(self, *items) -> None:
        self.offboard.send(*items)
        if self.gcs:
            self.gcs.send(*items)

    def _gcs_telemetry(self) -> None:
        """The ground station's streams due at the current sample's time, in one datagram."""
        t, s = self._truth, self.gcs_streams
        now = t.time_usec
        out = []
        if s.due(MAVLINK_MSG_ID_HIL_STATE_QUATERNION, now):
            out.append(msg.HilStateQuaternion.of(t))
        if self._attitude is not None and s.due(MAVLINK_MSG_ID_ATTITUDE, now):
            out.append(msg.Attitude(self._attitude, t.rates_rad_s))
        if s.due(MAVLINK_MSG_ID_ATTITUDE_QUATERNION, now):
            out.append(msg.AttitudeQuaternion.of(t))
        if s.due(MAVLINK_MSG_ID_LOCAL_POSITION_NED, now):
            out.append(msg.LocalPositionNed.of(t))
        if s.due(MAVLINK_MSG_ID_HIGHRES_IMU, now):
            out.append(msg.HighresImu(self._imu))
        if out:
            self.gcs.send(*out)

    def _handle(self, msgs, now: float, link: str = "offboard"):
        """Dispatch received messages; returns the newest accepted setpoint (or None)."""
        accepted = None
        if msgs and link == "offboard" and not self.waiting.done:
            src = msgs[0].source
            self.waiting.found(f"controller found: system {src[0]} component {src[1]}")
        for m in msgs:
            try:
                got = self._dispatch(m, now, link)
            except Exception:  # noqa: BLE001 - input from the network never stops the vehicle
                self.autopilot.counters.rejected_commands += 1
                self.errors.note(m.kind, now)
                continue
            if got is not None:
                accepted = got
        return accepted

    def _dispatch(self, m, now: float, link: str = "offboard"):
        """One message; returns an accepted setpoint, if it was one."""
        if isinstance(m, msg.ActuatorControlTarget | msg.SetAttitudeTarget):
            return self.autopilot.on_setpoint(m, now, self.model.time_usec)
        reply_to = self.gcs if link == "gcs" and self.gcs else self.offboard
        if isinstance(m, msg.ParamRequestList | msg.ParamRequestRead | msg.ParamSet):
            for r in self.param_server.handle(m, now):
                if isinstance(r, msg.StatusText):
                    log.warning("%s", r.text)
                reply_to.send(r)
        elif isinstance(m, msg.FileTransfer):
            nak = ftp.nak_for(m, VEHICLE_SYSID, VEHICLE_COMPID)
            if nak is not None:
                reply_to.send(nak)
        elif isinstance(m, msg.Heartbeat) and link == "gcs" and m.mav_type == MAV_TYPE_GCS:
            self._on_ground_station(m, now)
        elif isinstance(m, msg.TimeSync) and m.tc1_ns == 0:  # a request: answer with our clock (ns since boot)
            self.broadcast(msg.TimeSync(time.monotonic_ns() - self.boot_ns, m.ts1_ns))
        elif isinstance(m, msg.CommandLong):
            replies = self.autopilot.on_command_long(m, now, link)
            texts = [r for r in replies[1:] if isinstance(r, msg.StatusText)]
            if texts and not self.refusals.allow(now):  # a flood of commands: answered, not all told
                replies = [r for r in replies if r not in texts]
                texts = []
            for r in texts:
                log.info("%s", r.text)
            if replies:  # the ACK to its sender's link; STATUSTEXT to everyone
                reply_to.send(replies[0])
                if replies[1:]:
                    self.broadcast(*replies[1:])
        return None

    def _on_ground_station(self, hb: msg.Heartbeat, now: float) -> None:
        """A ground station that appears once the flight has started learns what flies (runtime.GroundStations)."""
        if self.stations.heard(hb.source, now) and self._scenario_text is not None:
            log.info("ground station %d:%d heard: telling it what flies", *hb.source)
            self.gcs.send(self._scenario_text)

    # --- the flight --------------------------------------------------------------------------------

    def run(self) -> int:
        signal.signal(signal.SIGTERM, self._on_signal)
        mode = "lockstep" if self.opts.lockstep else "realtime"
        self.broadcast(self._heartbeat())  # (binds the udpout sockets: their local ports are known from here)
        log.info(
            "vehicle up (%s): offboard %s (from %s), gcs %s, %s%s",
            mode,
            self.opts.offboard_url,
            self.offboard.local_address,
            self.opts.gcs_url or "none",
            f"{self.duration_s:g} s" if self.steps_total else "until stopped",
            ", signing on" if self.opts.signing_key else "",
        )
        self.flight_gc.start()
        start = None
        try:
            self.schedule.preflight()
            if not self.stop:
                log.info("armed in OFFBOARD: flight starts")
                sc = self.params.scenario
                text = telemetry.scenario_text(scenario=sc.name, seed=sc.seed, dt=sc.control_dt_s, T=self.duration_s)
                self._scenario_text = msg.StatusText(text)
                self.broadcast(self._scenario_text)
                start = time.monotonic()
                if self.opts.lockstep:
                    self.schedule.lockstep()
                else:
                    self.schedule.realtime()
        except KeyboardInterrupt:
            log.info("interrupted")
        finally:
            if start is not None:
                self.flight_wall_s = time.monotonic() - start
            done = self.completed()
            fs = f", {self.failsafe_steps * self.dt_s:.2f} s of it in failsafe" if self.failsafe_steps else ""
            log.info(
                "%s: %d steps (%.2f s simulated)%s",
                "flight complete" if done else "flight stopped",
                self.steps,
                self.steps * self.dt_s,
                fs,
            )
            if self._state_msg is not None:  # the last step's state may not have gone out with a sample
                self.offboard.send(self._state_msg)
            self.broadcast(self._heartbeat(), msg.StatusText(end_text(done, self.steps * self.dt_s)))
            log_link_summary(log, self.counters(), (self.offboard, self.gcs))
            self._write()
        return 0

    def _on_signal(self, *_):
        self.stop = True

    # --- outputs -----------------------------------------------------------------------------------

    def _write(self) -> None:
        out = self.opts.out_dir
        if out is None or not len(self.rows):
            return
        out.mkdir(parents=True, exist_ok=True)
        data = columns(self.rows, VEHICLE.record_columns)
        data["eta_d"] = self.eta_d.table()
        np.savez_compressed(out / "vehicle_record.npz", **data)
        log.info("wrote %s (%d steps)", out / "vehicle_record.npz", len(self.rows))
        c = self.autopilot.counters
        link = {
            "retransmits": c.retransmits,
            "rejected_messages": c.rejected_setpoints + c.rejected_commands + self.offboard.parser.stats.bad_datagrams,
            "ignored_setpoints": c.ignored_setpoints,
            "deadline_misses": self.schedule.deadline_misses if not self.opts.lockstep else 0,
            "deadline_miss_steps": self.schedule.miss_steps,
            "vehicle": self.counters(),
        }
        mode = "lockstep" if self.opts.lockstep else "realtime"
        run = metrics.truth_metrics(data, self.params, mode, self.flight_wall_s, link)
        run["process"] = process_usage()
        if (drawn := truth_group(self.params, self.params.scenario.seed)) is not None:
            run["truth"] = drawn  # the vehicle's own values: the controller never sees them
        run["flight"] = {"completed": self.completed(), "steps": self.steps, "failsafe_steps": self.failsafe_steps}
        (out / "metrics.json").write_text(json.dumps(metrics.document([run]), indent=2) + "\n")
        log.info("wrote %s", out / "metrics.json")
