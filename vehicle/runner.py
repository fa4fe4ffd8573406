"""The vehicle process: the vehicle core behind the autopilot face, on real UDP sockets.

Lockstep (default): the vehicle sends the samples for time t and advances one control period only
when the SET_ACTUATOR_CONTROL_TARGET echoing t arrives; a sample that gets no answer is resent (the
same bytes). Before the flight (not yet armed in OFFBOARD) the clock is held at t = 0 and the first
sample is repeated at 50 Hz, so the controller can stream setpoints, switch to OFFBOARD and arm by the
PX4 rules; the flight then starts from t = 0 exactly as `sitl-iasmc sim` does.

Real time: the same hold before the flight, then physics advances one control period per control period
of wall clock, with the latest accepted command held.

The autopilot's rules (streaming, COM_OF_LOSS_T) run on the wall clock in both modes. In failsafe the
vehicle flies itself: level attitude, descending at 1 m/s, with its own rate loop (PID) on truth.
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

from sitl_iasmc import metrics
from sitl_iasmc.control.pid import RatePID
from sitl_iasmc.control.pipeline import FlightController
from sitl_iasmc.link import codec, ftp, telemetry, wire
from sitl_iasmc.link.endpoint import Budget, Endpoint, Every, heartbeat, statustext
from sitl_iasmc.link.health import HealthPort
from sitl_iasmc.link.mavlink import MAV, VEHICLE_COMPID, VEHICLE_SYSID
from sitl_iasmc.link.params_server import ParamServer
from sitl_iasmc.params import Params
from sitl_iasmc.procutil import process_usage
from sitl_iasmc.record import VEHICLE_COLUMNS, RowStore, columns, vehicle_row
from sitl_iasmc.reference import HarmonicReference
from sitl_iasmc.samples import ActuatorCommand, RateTarget
from sitl_iasmc.tuning import vehicle_params
from vehicle.autopilot import Autopilot
from vehicle.model import VehicleModel
from vehicle.streams import OFF, StreamRates

log = logging.getLogger("vehicle")

SIM_COMPLETE = "SIM COMPLETE"
SIM_STOPPED = "SIM STOPPED"  # stopped (Ctrl-C, SIGTERM) before the scenario's end
PREFLIGHT_REPEAT_S = 0.02
LOCKSTEP_RESEND_S = 0.02  # the first resend timeout; then 3 x the round trip (EWMA) + 1 ms, within the bounds
LOCKSTEP_RESEND_BOUNDS_S = (0.005, 0.2)  # at least a control period: a slow answer is not a lost one
DESCENT_RATE_M_S = 1.0
SPIN_S = 0.002  # poll this long before blocking while the answer is due (see Endpoint.receive)


@dataclasses.dataclass
class VehicleOptions:
    offboard_url: str = "udpout:127.0.0.1:14540"
    gcs_url: str | None = "udpout:127.0.0.1:14550"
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
        self.offboard_streams = StreamRates({MAV.MAVLINK_MSG_ID_ATTITUDE: att_us})
        self.gcs_streams = StreamRates(
            {
                # ground truth at every control step in lockstep (a tlog then holds the whole flight), else 50 Hz
                MAV.MAVLINK_MSG_ID_HIL_STATE_QUATERNION: dt_us if opts.lockstep else max(dt_us, 20_000),
                MAV.MAVLINK_MSG_ID_ATTITUDE: max(dt_us, 20_000),
                MAV.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: max(dt_us, 20_000),
                MAV.MAVLINK_MSG_ID_LOCAL_POSITION_NED: max(dt_us, 33_333),
                MAV.MAVLINK_MSG_ID_HIGHRES_IMU: OFF,
                MAV.MAVLINK_MSG_ID_DEBUG_FLOAT_ARRAY: dt_us,  # the record's vehicle side, for `report`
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
        self.param_server = ParamServer(
            vehicle_params(
                self.autopilot,
                self.gcs_streams,
                {
                    "SR_HIL_HZ": MAV.MAVLINK_MSG_ID_HIL_STATE_QUATERNION,
                    "SR_ATT_HZ": MAV.MAVLINK_MSG_ID_ATTITUDE,
                    "SR_POS_HZ": MAV.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
                },
            ),
            VEHICLE_SYSID,
            VEHICLE_COMPID,
        )
        self.failsafe_fc = _failsafe_controller(params)
        sc = params.scenario
        self.duration_s = sc.duration_s if opts.duration_s is None else opts.duration_s
        self.dt_s = sc.control_dt_s
        self.steps_total = int(round(self.duration_s / self.dt_s)) if self.duration_s > 0 else None
        self.send_truth = sc.attitude_feedback == "truth"
        self.recording = opts.out_dir is not None
        self.steps = 0
        self.rows = RowStore(sum(VEHICLE_COLUMNS.values()))
        self.eta_d = RowStore(3)
        self.stop = False
        self.heartbeat_every = Every(1.0)
        self.status_every = Every(0.5)
        self.collect_every = Every(60.0)
        self.flight_wall_s = 0.0
        self.handler_errors = 0
        self.refusals = Budget(5, 1.0)  # command refusal STATUSTEXTs (and log lines) a second, at most
        self.boot_ns = time.monotonic_ns()
        self._last_state = None
        self.deadline_misses = 0
        self.failsafe_steps = 0
        self._pending = None
        self._attitude = None
        self.miss_steps: list[int] = []
        self.rate_target: RateTarget | None = None
        self.rate_loop = RatePID(params.pid, params.airframe.inertia_kg_m2, params.actuator.torque_limit_nm)
        self._sample = self._sense()

    # --- messages ----------------------------------------------------------------------------------

    def _sense(self):
        imu, attitude, truth = self.model.sense()
        self._gyro = imu.gyro_rad_s
        self._bias_true = self.model.gyro.total_bias
        self._truth = truth
        self._imu = imu
        msgs = []
        if attitude is not None:
            self._attitude = attitude
            if self.offboard_streams.due(MAV.MAVLINK_MSG_ID_ATTITUDE, attitude.time_usec):
                msgs.append(codec.attitude_to_msg(attitude, truth.rates_rad_s))
        msgs.append(codec.imu_to_msg(imu))
        if self.send_truth:
            msgs.append(codec.truth_to_msg(truth))
        return self.offboard.pack(*msgs)

    def _heartbeat(self):
        ap = self.autopilot
        return heartbeat(
            MAV.MAV_TYPE_QUADROTOR, MAV.MAV_AUTOPILOT_PX4, ap.base_mode(), ap.custom_mode(), ap.system_status()
        )

    def _sys_status(self):
        """Link health: errors_comm = undecodable, unsigned or foreign datagrams (from an address other
        than the peer's) and frames of unknown message ids; errors_count1..4 = rejected setpoints, rejected commands, lockstep retransmits,
        ignored setpoints (valid, but not armed in OFFBOARD, or older than one already applied)."""
        c = self.autopilot.counters
        sensors = (
            MAV.MAV_SYS_STATUS_SENSOR_3D_GYRO | MAV.MAV_SYS_STATUS_SENSOR_3D_ACCEL | MAV.MAV_SYS_STATUS_SENSOR_3D_MAG
        )
        k = self.counters()
        drops = k["bad_datagrams"] + k["unknown_messages"] + k["foreign_datagrams"]
        return MAV.MAVLink_sys_status_message(
            sensors,
            sensors,
            sensors,
            0,
            12600,
            -1,
            -1,
            0,
            min(drops, 65535),
            min(c.rejected_setpoints, 65535),
            min(c.rejected_commands, 65535),
            min(c.retransmits, 65535),
            min(c.ignored_setpoints, 65535),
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
            "handler_errors": self.handler_errors,
            "not_for_us": c.not_for_us + self.param_server.not_for_us,
            "rejected_params": self.param_server.rejected_sets,
        }

    def broadcast(self, *msgs) -> None:
        self.offboard.send(*msgs)
        if self.gcs:
            self.gcs.send(*msgs)

    def _gcs_telemetry(self) -> None:
        """The ground station's streams due at the current sample's time, in one datagram."""
        t, s = self._truth, self.gcs_streams
        now = t.time_usec
        msgs = []
        if s.due(MAV.MAVLINK_MSG_ID_HIL_STATE_QUATERNION, now):
            msgs.append(codec.truth_to_msg(t))
        if self._attitude is not None and s.due(MAV.MAVLINK_MSG_ID_ATTITUDE, now):
            msgs.append(codec.attitude_to_msg(self._attitude, t.rates_rad_s))
        if s.due(MAV.MAVLINK_MSG_ID_ATTITUDE_QUATERNION, now):
            msgs.append(codec.attitude_quaternion_to_msg(t))
        if s.due(MAV.MAVLINK_MSG_ID_LOCAL_POSITION_NED, now):
            msgs.append(codec.local_position_to_msg(t))
        if s.due(MAV.MAVLINK_MSG_ID_HIGHRES_IMU, now):
            msgs.append(codec.imu_to_msg(self._imu))
        if msgs:
            self.gcs.send(*msgs)

    def _service(self, now: float) -> None:
        ap = self.autopilot
        state = (ap.armed, ap.main_mode, ap.sub_mode, ap.failsafe)
        # 1 Hz on the wall clock, and at once on a change of mode, arming or failsafe: a lockstep
        # flight may last less than a wall-clock second
        if self.heartbeat_every.due(now) or state != self._last_state:
            self._last_state = state
            self.broadcast(self._heartbeat())
        if self.collect_every.due(now):
            gc.collect(1)  # once a minute; reference counting frees the rest
        if self.status_every.due(now):
            self.broadcast(self._sys_status())
        for text in self.autopilot.check_offboard_loss(now):
            log.warning("%s", text.text)
            self.broadcast(text)
        if self.gcs:  # commands from the ground station (arming, modes, stream rates) too
            self._handle(self.gcs.receive(0.0), now, "gcs")
        if self.health:
            self.health.poll(self._heartbeat, now)
        for ep in (self.offboard, self.gcs):
            for text in ep.parser.stats.take_announcements() if ep else ():  # signing rejects, once per source
                log.warning("%s (on %s)", text, ep.url)
                self.broadcast(statustext(text, MAV.MAV_SEVERITY_WARNING))

    def _handle(self, msgs, now: float, link: str = "offboard"):
        """Dispatch received messages; returns the newest accepted setpoint (or None)."""
        accepted = None
        for m in msgs:
            try:
                got = self._dispatch(m, now, link)
            except Exception:  # noqa: BLE001 - input from the network never stops the vehicle
                self.autopilot.counters.rejected_commands += 1
                self.handler_errors += 1
                if self.handler_errors <= 5:  # the first few in full, then only counted
                    log.exception("could not handle %s (%d so far)", m.get_type(), self.handler_errors)
                continue
            if got is not None:
                accepted = got
        return accepted

    def _dispatch(self, m, now: float, link: str = "offboard"):
        """One message; returns an accepted setpoint, if it was one."""
        kind = m.get_type()
        if kind in ("SET_ACTUATOR_CONTROL_TARGET", "SET_ATTITUDE_TARGET"):
            return self.autopilot.on_setpoint(m, now, self.model.time_usec)
        if kind.startswith("PARAM_"):
            ep = self.gcs if link == "gcs" and self.gcs else self.offboard
            for r in self.param_server.handle(m):
                if r.get_type() == "STATUSTEXT":
                    log.warning("%s", r.text)
                ep.send(r)
            return None
        if kind == "FILE_TRANSFER_PROTOCOL":
            nak = ftp.nak_for(m, VEHICLE_SYSID, VEHICLE_COMPID)
            if nak is not None:
                (self.gcs if link == "gcs" and self.gcs else self.offboard).send(nak)
            return None
        if kind == "TIMESYNC" and m.tc1 == 0:  # a request: answer with our clock (ns since boot)
            self.broadcast(MAV.MAVLink_timesync_message(time.monotonic_ns() - self.boot_ns, m.ts1))
            return None
        if kind == "COMMAND_LONG":
            replies = self.autopilot.on_command_long(m, now, link)
            texts = [r for r in replies[1:] if r.get_type() == "STATUSTEXT"]
            if texts and not self.refusals.allow():  # a flood of commands: answered, not all told
                replies = [r for r in replies if r not in texts]
                texts = []
            for r in texts:
                log.info("%s", r.text)
            if replies:  # the ACK to its sender's link; STATUSTEXT to everyone
                (self.gcs if link == "gcs" and self.gcs else self.offboard).send(replies[0])
                if replies[1:]:
                    self.broadcast(*replies[1:])
        return None

    # --- the loops ---------------------------------------------------------------------------------

    def _completed(self) -> bool:
        """The scenario flown to its end (not stopped early, nor flown until stopped)."""
        return self.steps_total is not None and self.steps >= self.steps_total

    def _done(self) -> bool:
        return self.stop or self._completed()

    def _apply(self, cmd, at_usec: int, gyro) -> None:
        """Queue cmd as given at at_usec (None: the rotors hold the last one).

        A RateTarget (SET_ATTITUDE_TARGET) is held and tracked by the vehicle's own rate loop, a PX4-style
        PID on the gyro sample it answers, every control period until an actuator command replaces it."""
        m = self.model
        if isinstance(cmd, RateTarget):
            self.rate_target = cmd
        elif cmd is not None:
            self.rate_target = None
            m.actuate(wire.command(cmd), at_usec)
        if self.rate_target is not None:
            m.actuate(self._own_rate_loop(self.rate_target, gyro, at_usec), at_usec)

    def _advance(self) -> None:
        """One control period of physics, its record row, and the next sample."""
        m = self.model
        m.advance()
        self.steps += 1
        if self.recording:  # ~160 bytes a step, kept only when there is somewhere to write it
            self.rows.append(vehicle_row(self._truth, self._bias_true, m.applied_wrench))
            self.eta_d.append(self.reference.at(self._truth.time_usec * 1e-6).eta)
        if self.gcs and self.gcs_streams.due(MAV.MAVLINK_MSG_ID_DEBUG_FLOAT_ARRAY, self._truth.time_usec):
            self.gcs.send(telemetry.vehicle_msg(self._truth, self._bias_true, m.applied_wrench))
        self._sample = self._sense()
        if self.gcs:
            self._gcs_telemetry()

    def _step(self, cmd) -> None:
        """Apply cmd now and advance one control period."""
        self._apply(cmd, self.model.time_usec, self._gyro)
        self._advance()

    def _own_rate_loop(self, rt: RateTarget, gyro, at_usec: int) -> ActuatorCommand:
        torque = self.rate_loop.update(gyro, rt.rates_rad_s, (0.0, 0.0, 0.0), self.dt_s)
        mixer = self.model.mixer
        thrust = rt.thrust * 4.0 * self.params.airframe.thrust_coeff_n_s2 * mixer.speed_sq_max
        return ActuatorCommand(at_usec, mixer.to_fractions(mixer.allocate((thrust, *torque))))

    def _failsafe_step(self) -> None:
        """The vehicle's own controller: level, descending (PX4 AUTO.LAND, roughly)."""
        self.failsafe_steps += 1
        t = self._truth
        af = self.params.airframe
        vz = t.velocity_ned_m_s[2]
        thrust = af.mass_kg * (af.gravity_m_s2 - 2.0 * (DESCENT_RATE_M_S - vz))
        cmd = self.failsafe_fc.step(_imu_from_truth(t), None, t.euler_rad, thrust_n=thrust)
        self._step(cmd)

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
        # No collector pauses in flight: start-up objects frozen, automatic collection off, the young
        # generations collected once a minute (_service). Passes over the growing flight record stalled
        # the 1 kHz loop by about a millisecond each time.
        gc.freeze()
        gc.disable()
        start = None
        try:
            self._preflight()
            start = time.monotonic()
            if self.opts.lockstep:
                self._lockstep()
            else:
                self._realtime()
        except KeyboardInterrupt:
            log.info("interrupted")
        finally:
            if start is not None:
                self.flight_wall_s = time.monotonic() - start
            done = self._completed()
            end = SIM_COMPLETE if done else f"{SIM_STOPPED} at {self.steps * self.dt_s:.2f}s"
            fs = f", {self.failsafe_steps * self.dt_s:.2f} s of it in failsafe" if self.failsafe_steps else ""
            log.info(
                "%s: %d steps (%.2f s simulated)%s",
                "flight complete" if done else "flight stopped",
                self.steps,
                self.steps * self.dt_s,
                fs,
            )
            self.broadcast(self._heartbeat(), statustext(end))
            log.info("link counters: %s", ", ".join(f"{k} {v}" for k, v in self.counters().items()))
            for ep in (self.offboard, self.gcs):
                if ep is not None and ep.parser.stats.signing_rejects:
                    log.info("signing rejects on %s: %s", ep.url, ep.parser.stats.signing_summary())
            self._write()
        return 0

    def _on_signal(self, *_):
        self.stop = True

    def _preflight(self) -> None:
        """Hold t = 0, repeat the first sample, until armed in OFFBOARD."""
        last_sent = 0.0
        while not self.stop and not self.autopilot.flying_offboard:
            now = time.monotonic()
            if now - last_sent >= PREFLIGHT_REPEAT_S:
                self.offboard.write(self._sample)
                last_sent = now
            self._service(now)
            got = self._handle(self.offboard.receive(PREFLIGHT_REPEAT_S / 2), time.monotonic())
            self._pending = got if got is not None else self._pending
        if self.stop:
            return
        log.info("armed in OFFBOARD: flight starts")
        sc = self.params.scenario
        self.broadcast(
            statustext(telemetry.scenario_text(scenario=sc.name, seed=sc.seed, dt=sc.control_dt_s, T=self.duration_s))
        )

    def _lockstep(self) -> None:
        """Sample t out; its answer in; then sample t + dt out. A sample with no answer is resent.

        While the controller computes the answer to t, the vehicle already integrates [t, t + dt]: a
        command given at t acts only after the actuator delay, so when delay >= dt it cannot touch that
        period, and the result is bit for bit the serial one. With a shorter delay it waits, serially."""
        m = self.model
        speculate = m.rotors.delay_us >= m.control_dt_us
        t_usec, gyro, sample = m.time_usec, self._gyro, self._sample
        cmd = self._pending if (self._pending is not None and self._pending.time_usec == t_usec) else None
        if cmd is None:
            self.offboard.write(sample)
        sent_at = time.monotonic()
        ahead = False
        resent = False
        rtt_s = LOCKSTEP_RESEND_S / 3  # EWMA of answered-first-time round trips
        resend_s = LOCKSTEP_RESEND_S
        lo, hi = LOCKSTEP_RESEND_BOUNDS_S
        while not self._done() or ahead:
            if speculate and not ahead and cmd is None and not self.autopilot.failsafe:
                self._advance()
                ahead = True
            if cmd is not None:
                self._apply(cmd, t_usec, gyro)
                if not ahead:
                    self._advance()
                ahead, cmd = False, None
                t_usec, gyro, sample = m.time_usec, self._gyro, self._sample
                if self._done():
                    break
                self.offboard.write(sample)
                sent_at = time.monotonic()
                resent = False
                continue
            if self.autopilot.failsafe:
                # fly it at the wall-clock pace, still streaming samples: a restarted controller answers
                # them, and once its setpoints have streamed long enough it may ask for OFFBOARD again
                ahead = False
                self._failsafe_step()
                t_usec, gyro, sample = m.time_usec, self._gyro, self._sample
                self.offboard.write(sample)
                sent_at = time.monotonic()
                time.sleep(self.dt_s)
                self._handle(self.offboard.receive(0.0), time.monotonic())
                self._service(time.monotonic())
                continue
            msgs = self.offboard.receive(max(0.0, sent_at + resend_s - time.monotonic()), spin_s=SPIN_S)
            now = time.monotonic()
            got = self._handle(msgs, now)
            if got is not None and got.time_usec == t_usec:
                cmd = got
                if not resent:  # a lossy link's resend waits track the link's own round trip
                    rtt_s = 0.9 * rtt_s + 0.1 * (now - sent_at)
                    resend_s = min(hi, max(lo, 3.0 * rtt_s + 0.001))
            elif now - sent_at >= resend_s:
                self.offboard.write(sample)
                self.autopilot.counters.retransmits += 1
                sent_at, resent = now, True
            self._service(now)

    def _realtime(self) -> None:
        """A deadline miss: the answer to a sample had not arrived when the next step was due."""
        latest = self._pending
        if latest is None or latest.time_usec != self.model.time_usec:
            self.offboard.write(self._sample)  # the hold's answers were not yet accepted: ask again
        start = time.monotonic()
        k = 0
        while not self._done():
            k += 1
            deadline = start + k * self.dt_s
            awaited = self.model.time_usec
            answered = latest is not None and latest.time_usec == awaited  # e.g. answered during the hold
            while True:
                now = time.monotonic()
                got = self._handle(self.offboard.receive(max(0.0, deadline - now)), now)
                if got is not None:
                    latest = got
                    answered = answered or got.time_usec == awaited
                if time.monotonic() >= deadline:
                    break
            if not answered and self.autopilot.flying_offboard:
                self.deadline_misses += 1
                self.miss_steps.append(k)
            self._service(time.monotonic())
            if self.autopilot.failsafe:
                self._failsafe_step()
            else:
                self._step(latest)
                latest = None  # held by the rotors until a new one arrives
            self.offboard.write(self._sample)

    # --- outputs -----------------------------------------------------------------------------------

    def _write(self) -> None:
        out = self.opts.out_dir
        if out is None or not len(self.rows):
            return
        out.mkdir(parents=True, exist_ok=True)
        data = columns(self.rows, VEHICLE_COLUMNS)
        data["eta_d"] = self.eta_d.table()
        np.savez_compressed(out / "vehicle_record.npz", **data)
        log.info("wrote %s (%d steps)", out / "vehicle_record.npz", len(self.rows))
        c = self.autopilot.counters
        link = {
            "retransmits": c.retransmits,
            "rejected_messages": c.rejected_setpoints + c.rejected_commands + self.offboard.parser.stats.bad_datagrams,
            "ignored_setpoints": c.ignored_setpoints,
            "deadline_misses": self.deadline_misses if not self.opts.lockstep else 0,
            "deadline_miss_steps": self.miss_steps[:50],
            "vehicle": self.counters(),
        }
        mode = "lockstep" if self.opts.lockstep else "realtime"
        run = metrics.truth_metrics(data, self.params, mode, self.flight_wall_s, link)
        run["process"] = process_usage()
        run["flight"] = {"completed": self._completed(), "steps": self.steps, "failsafe_steps": self.failsafe_steps}
        (out / "metrics.json").write_text(json.dumps(metrics.document([run]), indent=2) + "\n")
        log.info("wrote %s", out / "metrics.json")


def _failsafe_controller(params: Params) -> FlightController:
    level = dataclasses.replace(params.reference, kind="sinusoid", amplitude_deg=(0.0, 0.0, 0.0))
    sc = dataclasses.replace(params.scenario, attitude_feedback="truth")
    return FlightController(params.replace(reference=level, scenario=sc), "pid")


def _imu_from_truth(t):
    from sitl_iasmc.samples import ImuSample

    return ImuSample(t.time_usec, t.rates_rad_s, (0.0, 0.0, -9.81), (0.0, 0.0, 0.0))
