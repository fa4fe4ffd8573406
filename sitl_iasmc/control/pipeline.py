"""The companion controller's core: estimator -> outer PD -> rate loop -> allocation, on one IMU sample.

Data flows one way: IMU (+ attitude when due) -> EKF (and the gyro-only integrator, for comparison)
-> reference at the sample's time -> outer loop w_d, w_dot_d -> inner loop torques -> mixer -> rotor
thrust fractions (`motors`) or normalised torques + thrust (`torques`). Pure: the process around it
(the in-process sim or the controller process) owns the clock and the sockets.

Thrust: the attitude study holds altitude by feed-forward only, U1 = m g / (cos phi cos theta) from the
estimated attitude; no altitude sensor is in the loop.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sitl_iasmc.allocation import Mixer
from sitl_iasmc.control.iasmc import IASMC
from sitl_iasmc.control.outer import AttitudePD
from sitl_iasmc.control.pid import RatePID
from sitl_iasmc.control.rate import RateStatus
from sitl_iasmc.control.smc import ClassicalSMC
from sitl_iasmc.estimation.ekf import AttitudeEKF
from sitl_iasmc.estimation.gyro_only import GyroIntegrator
from sitl_iasmc.frames import Vec3
from sitl_iasmc.params import Params
from sitl_iasmc.reference import AttitudeSetpoint, HarmonicReference
from sitl_iasmc.samples import ActuatorCommand, AttitudeSample, ImuSample

CONTROLLERS = ("iasmc", "smc", "pid")


def make_rate_loop(name: str, params: Params):
    inertia, limit = params.airframe.inertia_kg_m2, params.actuator.torque_limit_nm
    if name == "iasmc":
        return IASMC(params.iasmc, inertia, limit)
    if name == "smc":
        return ClassicalSMC(params.iasmc, inertia, limit)
    if name == "pid":
        return RatePID(params.pid, inertia, limit)
    raise ValueError(f"unknown controller {name!r} (known: {', '.join(CONTROLLERS)})")


@dataclass(frozen=True, slots=True)
class ControlStatus:
    """Everything one step computed, for the flight record and telemetry."""

    time_usec: int
    setpoint: AttitudeSetpoint
    euler_est: Vec3  # what the controller fed back (EKF, or truth)
    euler_ekf: Vec3
    euler_gyro_only: Vec3
    bias_ekf: Vec3
    rate_meas: Vec3  # bias-corrected gyro used by the loops
    gyro_raw: Vec3  # the gyro sample as received
    rate_sp: Vec3
    rate_sp_dot: Vec3
    thrust_n: float
    rate: RateStatus


MAX_GAP_S = 0.1


class FlightController:
    def __init__(self, params: Params, controller: str = "iasmc", output: str = "motors"):
        if output not in ("motors", "torques"):
            raise ValueError(f"unknown output {output!r} (known: motors, torques)")
        self.params = params
        self.name = controller
        self.output = output
        self.reference = HarmonicReference(params.reference)
        self.ekf = AttitudeEKF(params.ekf, params.sensors)
        self.gyro_only = GyroIntegrator()
        self.outer = AttitudePD(params.outer_loop, params.iasmc.rate_sp_dot)
        self.rate_loop = make_rate_loop(controller, params)
        self.mixer = Mixer.from_params(params.airframe, params.rotor)
        self.use_truth = params.scenario.attitude_feedback == "truth"
        self.nominal_dt = params.scenario.control_dt_s
        self.reset()

    def reset(self) -> None:
        """Fresh estimator and controller state (a new flight, or a vehicle that rebooted)."""
        self.ekf.reset()
        self.gyro_only = GyroIntegrator()
        self.outer.reset()
        self.rate_loop.reset()
        self._last_usec: int | None = None
        self.last_status: ControlStatus | None = None

    def step(
        self,
        imu: ImuSample,
        attitude: AttitudeSample | None = None,
        truth_euler: Vec3 | None = None,
        thrust_n: float | None = None,
    ) -> ActuatorCommand:
        """One control step on an IMU sample (and the attitude measurement, if one came with it).

        `thrust_n` replaces the hover feed-forward (the vehicle's failsafe descends with it)."""
        dt = self.nominal_dt if self._last_usec is None else (imu.time_usec - self._last_usec) * 1e-6
        dt = min(dt, MAX_GAP_S)  # samples lost for longer are a gap, not one long step to integrate across
        first = self._last_usec is None
        self._last_usec = imu.time_usec
        gyro = imu.gyro_rad_s
        if not first:
            self.ekf.predict(gyro, dt)
            self.gyro_only.predict(gyro, dt)
        if attitude is not None:
            self.ekf.update(attitude.euler_rad)
            if not self.gyro_only.initialised:
                self.gyro_only.reset(attitude.euler_rad)

        bias = self.ekf.bias
        rate_meas = (gyro[0] - bias[0], gyro[1] - bias[1], gyro[2] - bias[2])
        euler = truth_euler if (self.use_truth and truth_euler is not None) else self.ekf.euler
        sp = self.reference.at(imu.time_usec * 1e-6)
        rate_sp, rate_sp_dot = self.outer.update(euler, rate_meas, sp, dt)
        torque = self.rate_loop.update(rate_meas, rate_sp, rate_sp_dot, dt)

        af = self.params.airframe
        tilt = math.cos(euler[0]) * math.cos(euler[1])
        hover = af.mass_kg * af.gravity_m_s2 if thrust_n is None else thrust_n
        thrust = hover / max(tilt, 0.5)
        controls = self._output(thrust, torque)
        self.last_status = ControlStatus(
            imu.time_usec,
            sp,
            euler,
            self.ekf.euler,
            self.gyro_only.euler,
            bias,
            rate_meas,
            gyro,
            rate_sp,
            rate_sp_dot,
            thrust,
            self.rate_loop.status(),
        )
        return ActuatorCommand(imu.time_usec, controls, self.output)

    def _output(self, thrust: float, torque: Vec3) -> tuple[float, float, float, float]:
        if self.output == "motors":
            return self.mixer.to_fractions(self.mixer.allocate((thrust, *torque)))
        lim = self.params.actuator.torque_limit_nm
        full = 4.0 * self.params.airframe.thrust_coeff_n_s2 * self.mixer.speed_sq_max
        return (torque[0] / lim[0], torque[1] / lim[1], torque[2] / lim[2], min(1.0, thrust / full))
