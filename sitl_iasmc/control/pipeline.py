"""The companion controller: estimator -> outer PD -> rate loop -> allocation, on one IMU sample.

Data flows one way: IMU (+ attitude when due) -> estimator (and the gyro-only integrator, for
comparison) -> reference at the sample's time -> outer loop w_d, w_dot_d -> inner loop torques -> mixer
-> rotor thrust fractions (`motors`) or normalised torques + thrust (`torques`). The step itself is
control/loop.py's `control_step`, the one the fleet kernel compiles; this class holds its gains,
constants and state for one flight and turns its result into a command and a status. Pure: the process
around it (the in-process sim or the controller process) owns the clock and the sockets.

Thrust: the attitude study holds altitude by feed-forward only, U1 = m g / (cos phi cos theta) from the
estimated attitude; no altitude sensor is in the loop.
"""

from __future__ import annotations

from dataclasses import dataclass

from sitl_iasmc.allocation import Mixer
from sitl_iasmc.control import loop, registry
from sitl_iasmc.control.loop import MAX_GAP_S, tilt_compensated_thrust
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

__all__ = ["MAX_GAP_S", "FlightController", "make_rate_loop", "tilt_compensated_thrust"]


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
        self.estimator_spec = estimators.get(params.scenario.estimator)
        self.estimator = estimator_spec.make(self.estimator_spec, params)
        self.outer = AttitudePD(params.outer_loop)
        self.rate_loop = make_rate_loop(controller, params)
        self.mixer = Mixer.from_params(params.airframe, params.rotor)
        self.use_truth = params.scenario.attitude_feedback == "truth"
        self.nominal_dt = params.scenario.control_dt_s
        # `torques` controls are normalised by the configured limits, the autopilot's scale: the loop's
        # limit may be lowered below it, never raised above it (the controls would leave -1..1).
        self.output_torque_scale_nm = params.actuator.torque_limit_nm
        self._rows()
        self.reset()

    def _rows(self) -> None:
        """control_step's constants, from the gains and limits in effect."""
        self.row, self.int_row = loop.controller_row(self)

    # --- gains: the one way to change them (parameter protocol, --set, sweeps, tuners) ---------------

    @property
    def gain_sections(self) -> tuple[str, str]:
        return (self.outer.section, self.rate_loop.section)

    def gains(self, section: str):
        """The gains in effect for `outer_loop` or this controller's section."""
        return self._gain_owner(section).gains

    def set_gains(self, section: str, **changes):
        """Change some gains of `outer_loop` or of this controller's section; validated (ParamError)."""
        gains = self._gain_owner(section).set_gains(**changes)
        self._rows()
        return gains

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
        self._rows()

    # --- one step ----------------------------------------------------------------------------------

    def reset(self) -> None:
        """Fresh estimator and controller state (a new flight, or a vehicle that rebooted)."""
        self.estimator.reset()
        self.rate_loop.reset()
        self.state, self.int_state = loop.initial_state()
        self.last_status: ControlStatus | None = None

    @property
    def gyro_only(self) -> GyroIntegrator:
        """The gyro-only baseline as it stands (a copy)."""
        g = GyroIntegrator()
        g.euler = tuple(self.state[loop.CS_GYRO : loop.CS_GYRO + 3])  # type: ignore[assignment]
        g.initialised = self.int_state[loop.CI_GYRO_INIT] == 1
        return g

    def step(
        self,
        imu: ImuSample,
        attitude: AttitudeSample | None = None,
        truth_euler: Vec3 | None = None,
        thrust_n: float | None = None,
    ) -> ActuatorCommand:
        """One control step on an IMU sample (and the attitude measurement, if one came with it).

        `thrust_n` replaces the hover feed-forward (the vehicle's failsafe descends with it)."""
        rl = self.rate_loop
        c = self.row
        (euler, euler_est, bias, rate_meas, eta_d, eta_dot_d, eta_ddot_d, rate_sp, rate_sp_dot, torque, sliding,
         saturated, thrust, sq) = loop.control_step(
            c,
            self.int_row,
            self.state,
            self.int_state,
            rl.spec,
            rl.constants,
            rl.state,
            None,
            None,
            self.estimator,
            None,
            imu.time_usec,
            imu.gyro_rad_s,
            attitude is not None,
            attitude.euler_rad if attitude is not None else None,
            self.use_truth and truth_euler is not None,
            truth_euler,
            c[loop.C_HOVER_N] if thrust_n is None else thrust_n,
        )  # fmt: skip
        saturation = tuple(self.state[loop.CS_SAT : loop.CS_SAT + 3])
        rl.set_saturation(saturation)
        rl._status = RateStatus(sliding, rl._gain(), torque, saturated)
        self.last_status = ControlStatus(
            imu.time_usec,
            AttitudeSetpoint(eta_d, eta_dot_d, eta_ddot_d),
            euler,
            euler_est,
            tuple(self.state[loop.CS_GYRO : loop.CS_GYRO + 3]),  # type: ignore[arg-type]
            bias,
            rate_meas,
            imu.gyro_rad_s,
            rate_sp,
            rate_sp_dot,
            thrust,
            rl._status,
            saturation,  # type: ignore[arg-type]
        )
        return ActuatorCommand(imu.time_usec, self._output(thrust, torque, sq), self.output)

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
