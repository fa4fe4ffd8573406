"""The vehicle core: plant + rotors + disturbance + sensors, stepped one control period at a time.

Pure: no sockets, no clocks. The in-process simulation and the vehicle process (its autopilot face)
drive the same object: `sense()` the samples for the current time, `actuate()` a command, `advance()`
one control period of physics at `physics_dt_s`.
"""

from __future__ import annotations

import math

from sitl_iasmc.allocation import Mixer, Vec4, apply4
from sitl_iasmc.frames import euler_to_quat, quat_to_euler, quat_to_matrix
from sitl_iasmc.laws import law
from sitl_iasmc.params import Params
from sitl_iasmc.samples import ActuatorCommand, AttitudeSample, ImuSample, TruthState, controls_valid
from sitl_iasmc.truth import plant_params
from vehicle.disturbance import DisturbanceTorque, disturbance_substep
from vehicle.noise import streams
from vehicle.plant import RigidBodyPlant, State, rk4_step
from vehicle.rotors import Rotors
from vehicle.sensors import Accelerometer, AttitudeSensor, Gyro, Magnetometer, specific_force_body


class VehicleModel:
    """One flight's vehicle. `params` are what its autopilot is configured with (the believed values);
    its physics (plant, rotors, disturbance, sensors) are those values with the flight's truth applied
    (`sitl_iasmc.truth.plant_params`: [truth] and [uncertainty], drawn with this seed)."""

    def __init__(self, params: Params, seed: int | None = None):
        self.params = params
        seed = params.scenario.seed if seed is None else seed
        self.plant_params = plant_params(params, seed)
        believed, params = params, self.plant_params
        sc, af = params.scenario, params.airframe
        rng = streams(seed)
        self.control_dt_us = int(round(sc.control_dt_s * 1e6))
        self.substeps = int(round(sc.control_dt_s / sc.physics_dt_s))
        self.physics_dt_s = sc.physics_dt_s
        self.physics_dt_us = self.control_dt_us // self.substeps
        self.time_usec = 0

        self.plant = RigidBodyPlant(af)
        self.mixer = Mixer.from_params(af, params.rotor)
        hover = self.mixer.speeds_sq((af.mass_kg * af.gravity_m_s2, 0.0, 0.0, 0.0))
        self.rotors = Rotors(self.mixer, params.actuator.delay_s, params.rotor.motor_time_constant_s, hover)
        # the autopilot's own mixer (the `torques` output, the onboard rate loop) is configured with the
        # believed geometry; the rotors' physics above use the true one
        self.autopilot_mixer = (
            Mixer.from_params(believed.airframe, believed.rotor) if believed is not params else self.mixer
        )
        self.torque_limit_nm = believed.actuator.torque_limit_nm
        self.disturbance = DisturbanceTorque(params.disturbance, sc.physics_dt_s, rng["disturbance"])
        self.gyro = Gyro(params.sensors, sc.control_dt_s, rng["gyro_noise"], rng["gyro_bias_walk"])
        self.accel = Accelerometer(params.sensors, rng["accel_noise"])
        self.mag = Magnetometer(params.sensors, rng["mag_noise"])
        self.attitude_sensor = AttitudeSensor(params.sensors, rng["attitude_noise"])

        self.state: State = initial_state(params)
        self.applied_wrench: Vec4 = self.mixer.wrench(self.mixer.clip(hover))  # mean over last period
        self.rejected_commands = 0

    # --- outputs -----------------------------------------------------------------------------------

    def truth(self) -> TruthState:
        x = self.state
        quat = (x[6], x[7], x[8], x[9])
        return TruthState(self.time_usec, x[0:3], x[3:6], quat, quat_to_euler(quat), x[10:13])  # type: ignore[arg-type]

    def sense(self) -> tuple[ImuSample, AttitudeSample | None, TruthState]:
        """The samples for the current time: IMU always, attitude when its rate says so, and truth."""
        truth = self.truth()
        rot = quat_to_matrix(truth.quaternion)
        af = self.plant_params.airframe
        force = specific_force_body(
            rot, self.applied_wrench[0], af.mass_kg, af.linear_drag_n_s_m, truth.velocity_ned_m_s
        )
        imu = ImuSample(
            self.time_usec, self.gyro.sample(truth.rates_rad_s), self.accel.sample(force), self.mag.sample(rot)
        )
        attitude = None
        if self.attitude_sensor.due(self.time_usec):
            attitude = AttitudeSample(self.time_usec, self.attitude_sensor.sample(self.time_usec, truth.euler_rad))
        return imu, attitude, truth

    # --- inputs ------------------------------------------------------------------------------------

    def command_to_speeds_sq(self, cmd: ActuatorCommand) -> Vec4 | None:
        """Rotor speeds squared for a command, or None if the command is not finite or out of range."""
        if not controls_valid(cmd):
            return None
        c = cmd.controls
        if cmd.output == "motors":
            return self.mixer.from_fractions(c)
        lim = self.torque_limit_nm  # `torques`: normalised by the configured limits; the autopilot mixes
        mixer = self.autopilot_mixer
        return mixer.allocate((c[3] * mixer.full_thrust_n, c[0] * lim[0], c[1] * lim[1], c[2] * lim[2]))

    def actuate(self, cmd: ActuatorCommand, time_usec: int | None = None) -> bool:
        """Queue a command given at time_usec (default: now) behind the actuator delay; a rejected
        one is counted and never applied."""
        speeds_sq = self.command_to_speeds_sq(cmd)
        if speeds_sq is None:
            self.rejected_commands += 1
            return False
        self.rotors.command(self.time_usec if time_usec is None else time_usec, speeds_sq)
        return True

    # --- time --------------------------------------------------------------------------------------

    def advance(self) -> None:
        """Integrate one control period: `substeps` RK4 steps with rotor speeds and disturbance held."""
        dt, dt_us = self.physics_dt_s, self.physics_dt_us
        rotors, mixer, dist = self.rotors, self.mixer, self.disturbance
        (jx, jy, jz), m, c, g = self.plant.inertia, self.plant.mass_kg, self.plant.drag, self.plant.gravity
        dist.on_control_step()
        forward, gm, a, b, sigma = mixer.forward, dist.gauss_markov, dist._a, dist._b, dist.sigma
        x = self.state
        t = self.time_usec
        s1 = s2 = s3 = s4 = 0.0
        for _ in range(self.substeps):
            sq = rotors.speeds_sq(t, dt)
            x, dist.value, u = physics_substep(
                x, sq, dist.value, dist.physics_draw(), gm, a, b, sigma, forward, dt, jx, jy, jz, m, c, g
            )
            s1 += u[0]
            s2 += u[1]
            s3 += u[2]
            s4 += u[3]
            t += dt_us
        n = self.substeps
        self.applied_wrench = (s1 / n, s2 / n, s3 / n, s4 / n)
        self.state = x
        self.time_usec = t


@law
def physics_substep(x, sq, dist, n, gauss_markov, a, b, sigma, forward, dt, jx, jy, jz, mass, drag, g):
    """One physics step of the body (the fleet kernel's too): the rotors' wrench from their speeds
    squared `sq`, the disturbance torque over the step (`n`: its process's draw), RK4.
    Returns (x, the disturbance for the next step, the rotors' wrench)."""
    u1, u2, u3, u4 = apply4(forward, sq)
    d, dist = disturbance_substep(dist, n, gauss_markov, a, b, sigma)
    x = rk4_step(x, dt, u1, u2 + d[0], u3 + d[1], u4 + d[2], jx, jy, jz, mass, drag, g)
    return x, dist, (u1, u2, u3, u4)


def initial_state(params: Params) -> State:
    """The plant's state at t = 0: [initial] position, at rest, the initial attitude and body rates."""
    ini = params.initial
    quat = euler_to_quat(*(math.radians(a) for a in ini.attitude_deg))
    rates = tuple(math.radians(r) for r in ini.rates_deg_s)
    return (*ini.position_ned_m, 0.0, 0.0, 0.0, *quat, *rates)
