"""A flight step by step, as each process holds it: what the record rows and telemetry are made of."""

from sitl_iasmc.control.pipeline import FlightController
from sitl_iasmc.link import wire
from sitl_iasmc.params import load_params
from vehicle.model import VehicleModel


def flight_steps(controller="iasmc", steps=400, seed=1, overrides=()):
    """Per control step of the in-process loop (sim.py's): the controller's (status, turnaround_us)
    and the vehicle's (truth, bias_true, applied wrench)."""
    p = load_params("paper-attitude", overrides=list(overrides), seed=seed)
    vehicle, fc = VehicleModel(p, seed), FlightController(p, controller)
    for k in range(steps):
        imu, att, truth = vehicle.sense()
        cmd = wire.command(fc.step(wire.imu(imu), wire.attitude(att) if att else None))
        bias = vehicle.gyro.total_bias
        vehicle.actuate(cmd)
        vehicle.advance()
        yield (fc.last_status, 100.0 + k), (truth, bias, vehicle.applied_wrench)
