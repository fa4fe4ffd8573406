"""The vehicle's own controllers, pure: what reaches the rotors besides the companion's motor commands.

- A SET_ATTITUDE_TARGET (`RateTarget`: body rates + collective thrust) is held and tracked by a
  PX4-style rate PID on the gyro sample it answers, every control period, until an actuator command
  replaces it (PX4 >= 1.14's and ArduPilot's only low-level offboard path).
- In failsafe the vehicle flies itself: level attitude, descending at 1 m/s (PX4's AUTO.LAND, roughly),
  with a PID on truth.
"""

from __future__ import annotations

import dataclasses

from sitl_iasmc.allocation import Mixer
from sitl_iasmc.control.pipeline import FlightController, make_rate_loop
from sitl_iasmc.link import wire
from sitl_iasmc.params import Params
from sitl_iasmc.samples import ActuatorCommand, ImuSample, RateTarget, TruthState

DESCENT_RATE_M_S = 1.0


class Onboard:
    def __init__(self, params: Params, mixer: Mixer):
        self.params, self.mixer = params, mixer
        self.dt_s = params.scenario.control_dt_s
        self.rate_loop = make_rate_loop("pid", params)  # the autopilot's own rate loop: PX4's PID
        self.failsafe_fc = _failsafe_controller(params)
        self.rate_target: RateTarget | None = None

    def commands(self, cmd, gyro, at_usec: int) -> list[ActuatorCommand]:
        """What to actuate, in order, for cmd given at at_usec (None: the rotors hold the last one): an
        actuator command as the wire delivered it, or the rate loop's answer to the held RateTarget."""
        out = []
        if isinstance(cmd, RateTarget):
            self.rate_target = cmd
        elif cmd is not None:
            self.rate_target = None
            out.append(wire.command(cmd))
        if self.rate_target is not None:
            out.append(self._rate_loop(self.rate_target, gyro, at_usec))
        return out

    def _rate_loop(self, rt: RateTarget, gyro, at_usec: int) -> ActuatorCommand:
        torque = self.rate_loop.update(gyro, rt.rates_rad_s, (0.0, 0.0, 0.0), self.dt_s)
        alloc = self.mixer.allocation((rt.thrust * self.mixer.full_thrust_n, *torque))  # thrust: 0..1 of full
        self.rate_loop.set_saturation(alloc.saturation)  # as PX4's allocator tells its rate controller
        return ActuatorCommand(at_usec, self.mixer.to_fractions(alloc.speeds_sq))

    def failsafe_command(self, truth: TruthState) -> ActuatorCommand:
        """Level, descending at DESCENT_RATE_M_S: thrust from the vertical speed error, attitude on truth."""
        af = self.params.airframe
        vz = truth.velocity_ned_m_s[2]
        thrust = af.mass_kg * (af.gravity_m_s2 - 2.0 * (DESCENT_RATE_M_S - vz))
        imu = ImuSample(truth.time_usec, truth.rates_rad_s, (0.0, 0.0, -9.81), (0.0, 0.0, 0.0))
        return self.failsafe_fc.step(imu, None, truth.euler_rad, thrust_n=thrust)


def _failsafe_controller(params: Params) -> FlightController:
    level = dataclasses.replace(params.reference, kind="sinusoid", amplitude_deg=(0.0, 0.0, 0.0))
    sc = dataclasses.replace(params.scenario, attitude_feedback="truth")
    return FlightController(params.replace(reference=level, scenario=sc), "pid")
