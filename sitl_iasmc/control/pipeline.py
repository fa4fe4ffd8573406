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
from sitl_iasmc.control import registry
from sitl_iasmc.control.outer import AttitudePD
from sitl_iasmc.control.rate import RateStatus
from sitl_iasmc.control.spec import RateLoop
from sitl_iasmc.estimation import registry as estimators
from sitl_iasmc.estimation import spec as estimator_spec
from sitl_iasmc.estimation.gyro_only import GyroIntegrator
from sitl_iasmc.frames import Vec3
from sitl_iasmc.laws import law
from sitl_iasmc.params import ParamError, Params
from sitl_iasmc.reference import AttitudeSetpoint, HarmonicReference
from sitl_iasmc.samples import ActuatorCommand, AttitudeSample, ImuSample

__all__ = ["FlightController", "make_rate_loop"]


def make_rate_loop(name: str, params: Params) -> RateLoop:
    """The inner loop `name` (sitl_iasmc/control/registry.py) with its own section's gains."""
    spec = registry.get(name)
    return RateLoop(spec, getattr(params, spec.section), params.airframe.inertia_kg_m2, params.actuator.torque_limit_nm)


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
    allocation_saturation: Vec3 = (0.0, 0.0, 0.0)  # which torque axes the mixer had to cut (+1 / -1)


@law
def tilt_compensated_thrust(hover_n: float, phi: float, theta: float) -> float:
    """U1 = m g / (cos phi cos theta), the tilt factor kept above 0.5."""
    tilt = math.cos(phi) * math.cos(theta)
    return hover_n / max(tilt, 0.5)


MAX_GAP_S = 0.1


class FlightController:
    def __init__(self, params: Params, controller: str = "iasmc", output: str = "motors"):
        if output not in ("motors", "torques"):
            raise ValueError(f"unknown output {output!r} (known: motors, torques)")
        self.params = params
        self.name = registry.canonical(controller)
        self.output = output
        self.reference = HarmonicReference(params.reference)
        # the estimator fed back (scenario.estimator: the EKF unless told); the gyro-only integrator runs
        # beside it for comparison (the paper's baseline)
        self.estimator = estimator_spec.make(estimators.get(params.scenario.estimator), params)
        self.gyro_only = GyroIntegrator()
        self.outer = AttitudePD(params.outer_loop)
        self.rate_loop = make_rate_loop(controller, params)
        self.mixer = Mixer.from_params(params.airframe, params.rotor)
        self.use_truth = params.scenario.attitude_feedback == "truth"
        self.nominal_dt = params.scenario.control_dt_s
        # `torques` controls are normalised by the configured limits, the autopilot's scale: the loop's
        # limit may be lowered below it, never raised above it (the controls would leave -1..1).
        self.output_torque_scale_nm = params.actuator.torque_limit_nm
        self.reset()

    # --- gains: the one way to change them (parameter protocol, --set, sweeps, tuners) ---------------

    @property
    def gain_sections(self) -> tuple[str, str]:
        return (self.outer.section, self.rate_loop.section)

    def gains(self, section: str):
        """The gains in effect for `outer_loop` or this controller's section."""
        return self._gain_owner(section).gains

    def set_gains(self, section: str, **changes):
        """Change some gains of `outer_loop` or of this controller's section; validated (ParamError)."""
        return self._gain_owner(section).set_gains(**changes)

    def _gain_owner(self, section: str):
        if section == self.outer.section:
            return self.outer
        if section == self.rate_loop.section:
            return self.rate_loop
        raise ParamError(
            f"[{section}] holds no gains of the {self.name} controller (its sections: {', '.join(self.gain_sections)})"
        )

    @property
    def torque_limit_nm(self) -> Vec3:
        return self.rate_loop.limit

    def set_torque_limit(self, limit_nm: Vec3) -> None:
        """The rate loop's torque limits; with `torques` output at most the configured output scale."""
        if self.output == "torques":
            for axis, v, top in zip(("roll", "pitch", "yaw"), limit_nm, self.output_torque_scale_nm):
                if v > top:
                    raise ParamError(
                        f"{axis} torque limit {v:g} N m is above actuator.torque_limit_nm ({top:g}), the scale of "
                        "the `torques` output: raise actuator.torque_limit_nm at start instead"
                    )
        self.rate_loop.set_torque_limit(limit_nm)

    # --- one step ----------------------------------------------------------------------------------

    def reset(self) -> None:
        """Fresh estimator and controller state (a new flight, or a vehicle that rebooted)."""
        self.estimator.reset()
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
            self.estimator.predict(gyro, dt)
            self.gyro_only.predict(gyro, dt)
        if attitude is not None:
            self.estimator.update(attitude.euler_rad)
            if not self.gyro_only.initialised:
                self.gyro_only.reset(attitude.euler_rad)

        bias = self.estimator.bias
        rate_meas = (gyro[0] - bias[0], gyro[1] - bias[1], gyro[2] - bias[2])
        euler = truth_euler if (self.use_truth and truth_euler is not None) else self.estimator.euler
        sp = self.reference.at(imu.time_usec * 1e-6)
        rate_sp, rate_sp_dot = self.outer.update(euler, rate_meas, sp, dt)
        torque = self.rate_loop.update(rate_meas, rate_sp, rate_sp_dot, dt)

        af = self.params.airframe
        hover = af.mass_kg * af.gravity_m_s2 if thrust_n is None else thrust_n
        thrust = tilt_compensated_thrust(hover, euler[0], euler[1])
        # The allocator serves this command and says which axes it had to cut: the rate loop hears it
        # at its next update, as PX4's rate controller hears its allocator.
        alloc = self.mixer.allocation((thrust, *torque))
        self.rate_loop.set_saturation(alloc.saturation)
        controls = self._output(thrust, torque, alloc.speeds_sq)
        self.last_status = ControlStatus(
            imu.time_usec,
            sp,
            euler,
            self.estimator.euler,
            self.gyro_only.euler,
            bias,
            rate_meas,
            gyro,
            rate_sp,
            rate_sp_dot,
            thrust,
            self.rate_loop.status(),
            alloc.saturation,
        )
        return ActuatorCommand(imu.time_usec, controls, self.output)

    def _output(self, thrust: float, torque: Vec3, speeds_sq) -> tuple[float, float, float, float]:
        if self.output == "motors":
            return self.mixer.to_fractions(speeds_sq)
        return torque_controls(torque, thrust, self.output_torque_scale_nm, self.mixer.full_thrust_n)


@law
def torque_controls(
    torque: Vec3, thrust_n: float, scale_nm: Vec3, full_thrust_n: float
) -> tuple[float, float, float, float]:
    """The `torques` output: roll, pitch, yaw normalised by the configured limits, collective 0..1."""
    return (
        torque[0] / scale_nm[0],
        torque[1] / scale_nm[1],
        torque[2] / scale_nm[2],
        min(1.0, thrust_n / full_thrust_n),
    )
