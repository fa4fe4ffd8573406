"""Our vehicle as PX4's simulator, over PX4's simulator MAVLink API (`vehicle --physics-for px4`).

As PX4-Autopilot's src/modules/simulation/simulator_mavlink/SimulatorMavlink.cpp expects it:
- the simulator listens on TCP 4560 + instance and PX4 (`make px4_sitl none_iris`, or the px4 binary with
  PX4_SYS_AUTOSTART=10016) connects; PX4 sends one HEARTBEAT and asks for HIL_STATE_QUATERNION;
- HIL_SENSOR every 4 ms of simulated time (250 Hz, PX4's IMU_INTEG_RATE), `id` 0: its `time_usec` sets
  PX4's clock (lockstep), starting above 0 and strictly increasing; `fields_updated` has accel (0x7) and
  gyro (0x38) each time, the magnetometer (0x1C0) at 50 Hz, the barometer (0x1A00: pressure, pressure
  altitude and temperature together) at 50 Hz. FRD body frame, specific force (level at rest
  (0, 0, -g)), gauss, hPa;
- HIL_GPS at 10 Hz (lat/lon 1e-7 deg around PX4's default home, alt mm, eph/epv cm, velocities cm/s)
  and HIL_STATE_QUATERNION (ground truth only) with every HIL_SENSOR;
- until PX4's first HIL_ACTUATOR_CONTROLS the simulator sends on its own (PX4 holds its start-up until
  the first HIL_SENSOR); from then on one physics step per HIL_ACTUATOR_CONTROLS (lockstep);
- HIL_ACTUATOR_CONTROLS: `mode` bit 128 armed, `flags` bit 0 lockstep; controls[0..3] the motors 0..1 of
  the none_iris quad X: front right CCW, rear left CCW, front left CW, rear right CW (our airframe.frame x).
Until PX4 arms the vehicle stands still (its physics held, the sensors at rest); the flight (the scenario's
duration) starts when it arms, and ends at the duration, when PX4 disarms, or when it disconnects.
"""

from __future__ import annotations

import math
import socket
import time
from collections.abc import Callable
from dataclasses import dataclass

from sitl_iasmc import messages as m
from sitl_iasmc.frames import euler_to_quat, quat_to_matrix
from sitl_iasmc.link.stream import MavlinkStream
from sitl_iasmc.params import Params
from sitl_iasmc.reference import HarmonicReference
from sitl_iasmc.samples import ActuatorCommand
from sitl_iasmc.stacks import StackError, layout
from sitl_iasmc.stacks.record import StackRecorder
from vehicle.model import VehicleModel
from vehicle.sensors import body_from_world

PORT = 4560
SENSOR_DT_S = 0.004
ACCEL, GYRO, MAG, BARO = 0x7, 0x38, 0x1C0, 0x1A00
MAG_EVERY, BARO_EVERY, GPS_EVERY = 5, 5, 25  # sensor steps: 50 Hz, 50 Hz, 10 Hz
HOME = (47.397742, 8.545594, 488.0)  # PX4's default home: lat, lon (deg), alt AMSL (m)
EARTH_RADIUS_M = 6378137.0
SEA_LEVEL_HPA = 1013.25
LAYOUT: layout.Layout = ((1, 1, 1), (-1, -1, 1), (1, -1, -1), (-1, 1, -1))  # none_iris: FR, RL, FL, RR
LOCKSTEP_WAIT_S = 1.0  # a wait this long for HIL_ACTUATOR_CONTROLS is counted, and the sensors resent
NAME = "px4"


def pressure_hpa(altitude_m: float) -> float:
    return SEA_LEVEL_HPA * (1.0 - 2.25577e-5 * altitude_m) ** 5.25588


def sensor_message(step: int, imu_accel, imu_gyro, mag, altitude_m: float) -> m.HilSensor:
    """HIL_SENSOR of sensor step `step` (0, 1, ...): time (step + 1) x 4 ms; groups whole."""
    fields = ACCEL | GYRO
    if step % MAG_EVERY == 0:
        fields |= MAG
    if step % BARO_EVERY == 0:
        fields |= BARO
    return m.HilSensor(
        (step + 1) * int(SENSOR_DT_S * 1e6),
        tuple(imu_accel),
        tuple(imu_gyro),
        tuple(mag),
        pressure_hpa(altitude_m),
        altitude_m,
        15.0,
        fields,
        0,
    )  # type: ignore[arg-type]


def gps_message(time_usec: int, position_ned_m, velocity_ned_m_s) -> m.HilGps:
    """HIL_GPS of a NED position about HOME (a flat earth over a flight's few metres)."""
    n, e, d = position_ned_m
    lat = HOME[0] + math.degrees(n / EARTH_RADIUS_M)
    lon = HOME[1] + math.degrees(e / (EARTH_RADIUS_M * math.cos(math.radians(HOME[0]))))
    alt = HOME[2] - d
    v = tuple(int(round(c * 100)) for c in velocity_ned_m_s)
    return m.HilGps(time_usec, int(round(lat * 1e7)), int(round(lon * 1e7)), int(round(alt * 1000)), v)  # type: ignore[arg-type]


def rest_field(params: Params, euler) -> tuple[float, float, float]:
    """The magnetometer at rest: the Earth's field in the body frame."""
    return body_from_world(quat_to_matrix(euler_to_quat(*euler)), params.sensors.mag_field_ned_gauss)


@dataclass
class Px4Stats:
    sensor_messages: int = 0
    actuator_messages: int = 0
    waits: int = 0  # lockstep waits longer than LOCKSTEP_WAIT_S (each resends the last sensors)
    bad_controls: int = 0  # HIL_ACTUATOR_CONTROLS with a motor output not finite or outside 0..1
    other_messages: int = 0


class Px4Simulator:
    """One PX4 connection: the pre-arm stand, then the flight, then the results."""

    def __init__(
        self, params: Params, seed: int, instance: int = 0, say: Callable[[str], None] = print, bind: str = "127.0.0.1"
    ):
        sc = params.scenario
        if abs(sc.control_dt_s - SENSOR_DT_S) > 1e-12:
            raise StackError(
                f"PX4's simulator steps are {SENSOR_DT_S * 1e3:g} ms: scenario.control_dt_s must be {SENSOR_DT_S}"
            )
        self.params, self.seed, self.say = params, seed, say
        self.order = layout.rotor_order(params.airframe.frame, LAYOUT, "PX4's none_iris (quad X)")
        self.port, self.bind = PORT + instance, bind
        self.vehicle = VehicleModel(params, seed)
        self.reference = HarmonicReference(params.reference)
        self.recorder = StackRecorder(params, seed, SENSOR_DT_S, NAME)
        self.steps_total = int(round(sc.duration_s / SENSOR_DT_S))
        self.stats = Px4Stats()
        self.step = 0
        self.armed_at: int | None = None
        self.ended = ""
        self.wall_s = 0.0
        self._link = MavlinkStream(1, 1)  # a simulator's identity: PX4 checks none
        self._rest_euler = self.vehicle.truth().euler_rad
        self._rest_mag = rest_field(params, self._rest_euler)

    # --- the connection ---------------------------------------------------------------------------

    def serve(self, stop: Callable[[], bool] = lambda: False) -> None:
        with socket.create_server((self.bind, self.port)) as server:
            server.settimeout(0.5)
            self.say(f"waiting for PX4 on TCP {self.bind}:{self.port} (PX4_SYS_AUTOSTART=10016, simulator_mavlink)")
            while not stop():
                try:
                    conn, peer = server.accept()
                except TimeoutError:
                    continue
                self.say(f"PX4 connected from {peer[0]}:{peer[1]}")
                with conn:
                    conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
                    self._run(conn, stop)
                return

    def _send(self, conn: socket.socket, *items) -> None:
        conn.sendall(self._link.pack(*items))

    def _receive(self, conn: socket.socket, timeout_s: float) -> list | None:
        """Messages PX4 sent (typed); None when it closed the connection."""
        conn.settimeout(timeout_s)
        try:
            data = conn.recv(65536)
        except TimeoutError:
            return []
        except OSError:
            return None
        if not data:
            return None
        return self._link.feed(data)

    # --- the loop ---------------------------------------------------------------------------------

    def _run(self, conn: socket.socket, stop: Callable[[], bool]) -> None:
        start = time.monotonic()
        controls = None
        while controls is None and not stop():  # PX4 starts up on our sensors alone, in real time
            self._send(conn, *self._sensors())
            self.step += 1
            wake = start + self.step * SENSOR_DT_S
            while controls is None and (left := wake - time.monotonic()) > 0:
                msgs = self._receive(conn, left)
                if msgs is None:
                    self.ended = "PX4 closed the connection"
                    return
                controls = self._controls(msgs)
        flight_start = time.monotonic()
        while not stop() and controls is not None:
            self._apply(controls)
            if self.armed_at is not None and len(self.recorder) >= self.steps_total:
                self.ended = "the scenario's duration"
            if self.ended:
                break
            batch = self._sensors()
            self._send(conn, *batch)
            self.step += 1
            controls = None
            waited = time.monotonic()
            while controls is None:
                msgs = self._receive(conn, LOCKSTEP_WAIT_S)
                if msgs is None:
                    self.ended = "PX4 closed the connection"
                    break
                controls = self._controls(msgs)
                if controls is None and time.monotonic() - waited > LOCKSTEP_WAIT_S:
                    # its answer is lost (a garbled frame took it with it): the same sensors again, which
                    # PX4 takes as a repeat of its clock's time and answers
                    self.stats.waits += 1
                    self._send(conn, *batch)
                    waited = time.monotonic()
                    if stop():
                        break
        self.wall_s = time.monotonic() - flight_start
        self.ended = self.ended or "stopped"

    def _controls(self, msgs) -> m.HilActuatorControls | None:
        latest = None
        for x in msgs:
            if isinstance(x, m.HilActuatorControls):
                self.stats.actuator_messages += 1
                latest = x
            else:
                self.stats.other_messages += 1
        return latest

    def _apply(self, c: m.HilActuatorControls) -> None:
        """One physics step under PX4's outputs (held on the stand until it arms)."""
        v = self.vehicle
        if self.armed_at is None:
            if not c.armed:
                return
            self.armed_at = self.step
            self.say(f"PX4 armed at its t = {self.step * SENSOR_DT_S:.3f} s: the flight starts")
        elif not c.armed:
            self.ended = "PX4 disarmed"
        motors = c.controls[:4] if c.armed else (0.0, 0.0, 0.0, 0.0)
        if not all(u == u and 0.0 <= u <= 1.0 for u in motors):
            self.stats.bad_controls += 1
            motors = tuple(min(1.0, max(0.0, u)) if u == u else 0.0 for u in motors)
        truth = self._truth
        v.actuate(ActuatorCommand(v.time_usec, layout.thrust_fractions(motors, self.order), "motors"))
        self.recorder.add(
            truth, self._bias, v.applied_wrench, self.reference.at(v.time_usec * 1e-6).eta, self._gyro, motors
        )
        v.advance()

    def _sensors(self) -> list:
        """HIL_SENSOR (+ HIL_GPS, HIL_STATE_QUATERNION) of the vehicle now, or at rest on its stand."""
        t_us = (self.step + 1) * int(SENSOR_DT_S * 1e6)
        if self.armed_at is None:
            g = self.params.airframe.gravity_m_s2
            truth = self.vehicle.truth()
            self._truth, self._bias, self._gyro = truth, self.vehicle.gyro.total_bias, (0.0, 0.0, 0.0)
            alt = HOME[2] - truth.position_ned_m[2]
            out = [sensor_message(self.step, (0.0, 0.0, -g), (0.0, 0.0, 0.0), self._rest_mag, alt)]
        else:
            imu, _, truth = self.vehicle.sense()
            self._truth, self._bias, self._gyro = truth, self.vehicle.gyro.total_bias, imu.gyro_rad_s
            alt = HOME[2] - truth.position_ned_m[2]
            out = [sensor_message(self.step, imu.accel_m_s2, imu.gyro_rad_s, imu.mag_gauss, alt)]
        if self.step % GPS_EVERY == 0:
            out.append(gps_message(t_us, truth.position_ned_m, truth.velocity_ned_m_s))
        out.append(
            m.HilStateQuaternion(
                t_us, truth.quaternion, truth.rates_rad_s, truth.position_ned_m, truth.velocity_ned_m_s
            )
        )
        self.stats.sensor_messages += 1
        return out

    def results(self):
        flight = {
            "completed": len(self.recorder) >= self.steps_total,
            "failsafe_steps": 0,
        }
        link = {"lockstep_waits": self.stats.waits, "bad_controls": self.stats.bad_controls}
        rec, run = self.recorder.results("lockstep", self.wall_s, link, flight)
        run["stack"] = {
            "firmware": "PX4 (its simulator MAVLink API)",
            "interface": f"TCP {self.port}, HIL_SENSOR {1 / SENSOR_DT_S:g} Hz lockstep, HIL_GPS 10 Hz",
            "armed_at_px4_s": None if self.armed_at is None else self.armed_at * SENSOR_DT_S,
            "ended_by": self.ended,
            "messages": {**vars(self.stats), "bad_frames": self._link.bad},
        }
        return rec, run
