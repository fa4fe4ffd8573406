"""`sitl-iasmc stack betaflight`: Betaflight's own firmware flies our vehicle through the scenario.

1. The firmware (build.py) starts in a scratch folder on an eeprom.bin configured for the flight
   (config.py: ARM on AUX1, ANGLE always, the mixer of airframe.frame, linear sticks).
2. Once its serial port opens (its start-up is done) our vehicle streams state packets at the physics
   rate in real time, held still on a stand; the pilot's RC holds throttle low, then raises AUX1: the
   firmware arms (its motor outputs rise to idle).
3. The flight: the vehicle as in every flight of this scenario and seed (fresh VehicleModel, same noise,
   disturbance and plant), the pilot (stacks/pilot.py) flying the scenario's reference as angle-mode
   sticks, the firmware's motor outputs driving our rotors (physics.py).
4. If the firmware stops answering (it exited, or 0.5 s without a reply) the vehicle flies its own
   failsafe (level, descending: vehicle/onboard.py) to the end of the flight, and the run says so.
Metrics come from the plant's truth, as every flight's (metrics.truth_metrics, lost_control).
"""

from __future__ import annotations

import dataclasses
import shutil
import subprocess
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

from sitl_iasmc.params import Params
from sitl_iasmc.record import FlightRecord
from sitl_iasmc.reference import HarmonicReference
from sitl_iasmc.stacks import StackError, pilot
from sitl_iasmc.stacks.betaflight import build, config, physics, protocol
from sitl_iasmc.stacks.record import StackRecorder
from vehicle.model import VehicleModel
from vehicle.onboard import Onboard

PREFLIGHT_S = 0.5  # on the stand before AUX1 first goes high (RX settling)
# then AUX1 high for ARM_HOLD_S, low for SWITCH_LOW_S, again until it arms: its calibration (the CALIB flag)
# keeps arming off a while, and a switch raised meanwhile must go low again; short holds arm it soon after.
ARM_HOLD_S, SWITCH_LOW_S = 0.2, 0.1
# On the stand the firmware's answers are not flown (only its arming is looked for) and what holds arming is
# its own time, so the stand runs at real time (or the flight's --speed where faster): a `stack betaflight
# --duration 3` took 8.8-9.2 s instead of 13.9-14.1 s with the stand at the default half speed.
STAND_SPEED = 1.0
# So it arms 1.7-2.0 s after the first state packet (armed_after_s in metrics.json; 22 starts measured, at
# half speed it was 2.9-3.5 s). Now and then a start never arms (its BOOTGRACE flag stays up: a start-up
# race in the firmware: about 1 start in 10, none of these 22 but one in a CI run the same day) and only a
# new start helps, so waiting long is wasted: 4 s of its time after AUX1 first goes high, then start again.
ARM_TIMEOUT_S = 4.0
ARM_ATTEMPTS = 3  # firmware starts before giving up arming (its start-up races our first packets now and then)
LOST_AFTER_S = 0.5  # no motor packet for this long (wall clock): the firmware is lost
NAME = "betaflight"


@dataclasses.dataclass
class StackFlight:
    record: FlightRecord
    run: dict
    firmware_log: Path | None


def stack_params(params: Params) -> Params:
    """The scenario as Betaflight flies it: one state packet per physics step (control_dt = physics_dt)."""
    sc = params.scenario
    return params.replace(scenario=dataclasses.replace(sc, control_dt_s=sc.physics_dt_s))


def angle_limit(params: Params) -> int:
    r = params.reference
    amp = [abs(a) + abs(b) + abs(c) for a, b, c in zip(r.amplitude_deg, r.amplitude2_deg, r.amplitude3_deg)]
    return protocol.angle_limit_for(amp[:2])


def fly(
    params: Params,
    seed: int,
    work: Path | None = None,
    say: Callable[[str], None] = print,
    sync: bool = False,
    speed: float = 1.0,
) -> StackFlight:
    """One flight of the scenario by Betaflight's firmware; `work`: where its log is kept (else a scratch
    folder); `sync`: the firmware built with SIMULATOR_GYROPID_SYNC (its PID step once per state packet);
    `speed`: simulated seconds per wall-clock second (the firmware's clock runs at the rate of our
    timestamps, so below 1 it gets more wall time per step, not less simulated time)."""
    params = stack_params(params)
    frame = params.airframe.frame
    patches = ("gyropid-sync",) if sync else ()
    exe = build.firmware(patches, say=say)
    lines = protocol.config_lines(frame, angle_limit(params))
    eeprom = config.eeprom(exe, lines)
    _refuse_if_running()
    link = physics.BetaflightLink()
    scratch = Path(tempfile.mkdtemp(prefix="sitl-iasmc-betaflight-"))
    log_path = (work or scratch) / "firmware.log"
    log = open(log_path, "wb")  # noqa: SIM115 - held for the firmware's life
    proc = None
    try:
        for attempt in range(1, ARM_ATTEMPTS + 1):
            shutil.copyfile(eeprom, scratch / "eeprom.bin")
            proc = subprocess.Popen([str(exe), "127.0.0.1"], cwd=scratch, stdout=log, stderr=subprocess.STDOUT)
            config.connect(proc=proc).close()  # its serial port is up: sensors and RX are initialised
            flight = _Flight(params, seed, link, proc, angle_limit(params), speed)
            try:
                flight.preflight()
                break
            except NotArmed as exc:
                _stop(proc)
                if attempt == ARM_ATTEMPTS:
                    raise StackError(f"{exc} ({ARM_ATTEMPTS} starts of the firmware)") from None
                say(f"{exc}; starting the firmware again ({attempt + 1} of {ARM_ATTEMPTS})")
        flight.attempts = attempt
        say("armed in angle mode: the flight starts")
        flight.fly()
        rec, run = flight.results(lines, patches)
        return StackFlight(rec, run, log_path if work else None)
    finally:
        if proc is not None:
            _stop(proc)
        log.close()
        link.close()
        shutil.rmtree(scratch, ignore_errors=True)


def _stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


class NotArmed(StackError):
    """The firmware would not arm (its arming disable flags say why)."""


def _refuse_if_running() -> None:
    try:
        config.connect(timeout_s=0.0).close()
    except config.ConfigError:
        return
    raise StackError(
        f"a Betaflight SITL already answers on TCP {protocol.CLI_PORT}: stop it first (two firmwares would share "
        "UDP 9003 and 9004 and steal each other's packets)"
    )


class _Flight:
    def __init__(
        self, params: Params, seed: int, link: physics.BetaflightLink, proc: subprocess.Popen, limit: int, speed: float
    ):
        self.params, self.seed, self.link, self.proc = params, seed, link, proc
        self.dt = params.scenario.physics_dt_s
        self.speed = speed
        self.wall_dt = self.dt / speed  # wall-clock seconds per step: the firmware's clock follows our timestamps
        self.sticks = protocol.Sticks(limit)
        self.reference = HarmonicReference(params.reference)
        self.vehicle = VehicleModel(params, seed)
        self.side = physics.VehicleForBetaflight(self.vehicle, params.airframe.frame)
        self.af = params.airframe
        self.t_fc = 0.0  # the firmware's time: our timestamps, one step per packet
        self.wall0 = 0.0
        self.n = 0
        self.recorder = StackRecorder(params, seed, self.dt, NAME)
        self.steps_total = int(round(params.scenario.duration_s / self.dt))
        self.lost_at_s: float | None = None
        self.lost_why = ""
        self.failsafe_steps = 0
        self.wall_s = 0.0
        self.interrupted = False
        self.attempts = 1
        self.armed_after_s: float | None = None  # the firmware's time on the stand until it armed
        self.pilot = True  # we fly the sticks (`stack betaflight`); False: the user's RC does

    # --- the clock --------------------------------------------------------------------------------

    def _send(self, packet: bytes, channels) -> None:
        """State and RC at this packet's wall-clock time. A late step is counted and goes at once, and the
        schedule moves with it: catching up would send a burst, and Betaflight's SITL sets its clock's rate
        from the spacing of the last two state packets (sitl.c: simRate = their time step / their wall gap),
        so a burst's end runs its clock tens of times fast; measured at real time on 2 cores: 30-70 s of its
        time in a 3 s flight, and its RX failsafe disarmed it in flight (4 of 4)."""
        due = self.wall0 + self.n * self.wall_dt
        now = time.monotonic()
        if now < due:
            time.sleep(due - now)
            now = time.monotonic()  # (a sleep that overran is late too: the next must not follow at once)
        if now > due + 0.5 * self.wall_dt:
            self.link.stats.deadline_misses += 1
            self.wall0 += now - due
        if channels is not None:  # (None: the user's own RC flies it)
            self.link.rc(self.t_fc, channels)
        self.link.send_state(packet)
        self.t_fc += self.dt
        self.n += 1

    def _pace(self, speed: float) -> None:
        """The steps from this one on at `speed` (simulated seconds per wall-clock second), this one now."""
        self.wall_dt = self.dt / speed
        self.wall0 = time.monotonic() - self.n * self.wall_dt

    def _armed(self, reply) -> bool:
        """Whether this answer on the stand says it armed (every motor output at idle or above); noted."""
        if reply is None or min(reply) < protocol.IDLE - 1e-3:
            return False
        self.armed_after_s = round(self.t_fc, 3)
        return True

    def _reply(self):
        """The firmware's answer to the last state packet, until the next one is due."""
        return self.link.await_reply(self.wall0 + self.n * self.wall_dt)

    def _step(self, packet: bytes, channels):
        self._send(packet, channels)
        return self._reply()

    # --- phases -----------------------------------------------------------------------------------

    def preflight(self) -> None:
        """On the stand: state packets at rest, throttle low, AUX1 low, then high until the firmware arms."""
        euler0 = self.vehicle.truth().euler_rad
        g = self.af.gravity_m_s2
        self._pace(max(self.speed, STAND_SPEED))
        disarmed = self.sticks.channels(0.0, 0.0, 0.0, 0.0, armed=False)
        arming = self.sticks.channels(0.0, 0.0, 0.0, 0.0, armed=True)
        while self.t_fc < PREFLIGHT_S:
            self._alive()
            self._step(physics.rest_packet(self.t_fc, euler0, g), disarmed)
        # AUX1 high; if a flag (calibration, RX settling) was up at that moment the firmware wants the
        # switch low again (ARMING_DISABLED_ARM_SWITCH): low, high again, until it arms
        until = self.t_fc + ARM_TIMEOUT_S
        while self.t_fc < until:
            for channels, hold_s in ((arming, ARM_HOLD_S), (disarmed, SWITCH_LOW_S)):
                end = self.t_fc + hold_s
                while self.t_fc < end:
                    self._alive()
                    reply = self._step(physics.rest_packet(self.t_fc, euler0, g), channels)
                    if channels is arming and self._armed(reply):
                        return
        raise NotArmed(
            f"Betaflight did not arm within {ARM_TIMEOUT_S:g} s of AUX1 high (its motor outputs stayed 0); "
            f"its arming disable flags: {config.arming_flags()}"
        )

    def fly(self) -> None:
        applied, answer = None, None  # the outputs driving the rotors; the answer to the last state
        self.link.stats = physics.LinkStats()  # the flight's, not the stand's (or an earlier start's)
        self._pace(self.speed)
        last_reply_wall = time.monotonic()
        start = time.monotonic()
        try:
            for k in range(self.steps_total):
                if self.lost_at_s is not None:
                    self._failsafe_step()
                    continue
                packet, imu, truth, bias_true = self.side.sense(self.t_fc)
                sp = self.reference.at(truth.time_usec * 1e-6)
                roll, pitch, yaw_rate, thrust = pilot.angle_mode_targets(
                    sp, self.side.attitude, truth.velocity_ned_m_s[2], self.af.mass_kg, self.af.gravity_m_s2
                )
                u = physics.fraction_of_speed(thrust, self.af.thrust_coeff_n_s2, self.params.rotor.speed_max_rad_s)
                channels = self.sticks.channels(roll, pitch, yaw_rate, protocol.throttle_for(u), armed=True)
                if not self.pilot:
                    channels = None
                answer = self.link.late() or answer  # (a late answer is newer than the one before it)
                if answer is not None:  # the answer to the last state drives the rotors from now
                    applied, answer = answer, None
                    self.side.actuate(applied)
                self._send(packet, channels)
                self.vehicle.advance()
                self._record(truth, bias_true, sp.eta, imu.gyro_rad_s, applied)
                answer = self._reply()
                now = time.monotonic()
                if answer is not None:
                    last_reply_wall = now
                elif self._exited() or now - last_reply_wall > LOST_AFTER_S:
                    self._lose(k + 1)
        except KeyboardInterrupt:
            self.interrupted = True
        self.wall_s = time.monotonic() - start

    def _lose(self, k: int) -> None:
        code = self.proc.poll() if self.proc is not None else None
        self.lost_at_s = k * self.dt
        self.lost_why = f"exited (code {code})" if code is not None else f"no motor packet for {LOST_AFTER_S:g} s"
        self.onboard = Onboard(self.params, self.vehicle.autopilot_mixer)

    def _failsafe_step(self) -> None:
        imu, _, truth = self.vehicle.sense()
        bias_true = self.vehicle.gyro.total_bias
        self.vehicle.actuate(self.onboard.failsafe_command(truth))
        self.failsafe_steps += 1
        self.vehicle.advance()
        self._record(truth, bias_true, self.reference.at(truth.time_usec * 1e-6).eta, imu.gyro_rad_s, None)

    def _record(self, truth, bias_true, eta_d, gyro, outputs) -> None:
        self.recorder.add(truth, bias_true, self.vehicle.applied_wrench, eta_d, gyro, outputs)

    def _exited(self) -> bool:
        return self.proc is not None and self.proc.poll() is not None

    def _alive(self) -> None:
        if self._exited():
            raise StackError(f"the Betaflight firmware exited during start-up (code {self.proc.returncode})")

    # --- results ----------------------------------------------------------------------------------

    def results(self, lines: list[str], patches: tuple[str, ...]) -> tuple[FlightRecord, dict]:
        s = self.link.stats.summary()
        link = {k: s[k] for k in ("missed_replies", "bad_packets", "deadline_misses")}
        flown = len(self.recorder)
        completed = flown == self.steps_total and self.lost_at_s is None and not self.interrupted
        flight = {"completed": completed, "failsafe_steps": self.failsafe_steps}
        rec, run = self.recorder.results("realtime", self.wall_s, link, flight)
        info = build.info(patches)
        run["stack"] = {
            "firmware": f"Betaflight {build.FIRMWARE_VERSION} SITL",
            "version": build.FIRMWARE_VERSION,
            "package": info.get("package"),
            "patches": info.get("patches", []),
            "sha256": info.get("sha256"),
            "config": lines,
            "lockstep": False,  # (with gyropid-sync: one PID step per state packet, on the wall clock still)
            "state_rate_hz": round(1.0 / self.dt),
            "pilot": {
                "k_yaw_per_s": pilot.K_YAW,
                "k_vz_per_s": pilot.K_VZ,
                "angle_limit_deg": self.sticks.angle_limit_deg,
            },
            "link": s,
            "firmware_starts": self.attempts,
            "armed_after_s": self.armed_after_s,
            "lost_at_s": self.lost_at_s,
            "lost_why": self.lost_why or None,
            "interrupted": self.interrupted,
            "speed": self.wall_dt and self.dt / self.wall_dt,
            "realtime_factor": round(flown * self.dt / self.wall_s, 3) if self.wall_s > 0 else None,
        }
        return rec, run


class BetaflightPhysics:
    """`vehicle --physics-for betaflight`: our vehicle as the simulator of a Betaflight SITL the user
    started and configured (its ports are fixed in its source: one at a time), flown by the user's own
    RC on UDP 9004. The vehicle stands still until the firmware's motor outputs reach idle (armed), then
    flies the scenario's duration; a firmware silent for 0.5 s leaves it in its failsafe."""

    def __init__(
        self,
        params: Params,
        seed: int,
        instance: int = 0,
        say: Callable[[str], None] = print,
        bind: str = "127.0.0.1",  # noqa: ARG002 - its ports are the firmware's, on loopback
    ):
        if instance != 0:
            raise StackError("Betaflight's SITL has fixed ports (UDP 9002-9004): --instance 0 only")
        self.params = stack_params(params)
        self.say = say
        self.link = physics.BetaflightLink()
        self.flight = _Flight(self.params, seed, self.link, None, angle_limit(self.params), 1.0)
        self.flight.pilot = False
        self.ended = ""

    @property
    def recorder(self):
        return self.flight.recorder

    def serve(self, stop: Callable[[], bool] = lambda: False) -> None:  # noqa: ARG002 - Ctrl-C ends it
        f = self.flight
        euler0, g = f.vehicle.truth().euler_rad, f.af.gravity_m_s2
        self.say(f"Betaflight physics: state to UDP {protocol.STATE_PORT}, motors from {protocol.MOTOR_PORT}; arm it")
        f._pace(max(f.speed, STAND_SPEED))
        try:
            while True:  # on the stand until it arms
                reply = f._step(physics.rest_packet(f.t_fc, euler0, g), None)
                if f._armed(reply):
                    break
            self.say("Betaflight armed: the flight starts")
            f.fly()
        finally:
            self.link.close()
        self.ended = "Betaflight went silent" if f.lost_at_s is not None else "the scenario's duration"

    def results(self):
        rec, run = self.flight.results([], ())
        run["stack"]["ended_by"] = self.ended
        run["stack"]["config"] = None  # the user's own
        return rec, run
