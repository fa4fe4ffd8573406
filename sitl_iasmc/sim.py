"""In-process simulation: the vehicle core and the controller core wired through the wire rounding.

The same objects the two processes run, in one loop, without sockets: each control step the vehicle
senses, the samples are rounded to float32 as MAVLink would carry them, the controller answers, the
command is rounded likewise, and the vehicle integrates one control period behind the actuator delay.
This is lockstep by construction, so a lockstep two-process run with the same seed matches it exactly.
"""

from __future__ import annotations

import time

from sitl_iasmc.control.pipeline import FlightController
from sitl_iasmc.link import wire
from sitl_iasmc.params import Params
from sitl_iasmc.record import CONTROLLER_COLUMNS, VEHICLE_COLUMNS, FlightRecord, columns, controller_row, vehicle_row
from vehicle.model import VehicleModel


def simulate(params: Params, controller: str = "iasmc", seed: int | None = None) -> tuple[FlightRecord, float]:
    """Fly one scenario; returns the flight record and the wall time the loop took (s)."""
    sc = params.scenario
    seed = sc.seed if seed is None else seed
    vehicle = VehicleModel(params, seed)
    fc = FlightController(params, controller)
    steps = int(round(sc.duration_s / sc.control_dt_s))
    use_truth = sc.attitude_feedback == "truth"
    vehicle_rows, controller_rows = [], []
    start = time.perf_counter()
    for _ in range(steps):
        imu, attitude, truth = vehicle.sense()
        imu = wire.imu(imu)
        attitude = wire.attitude(attitude) if attitude is not None else None
        truth_euler = wire.truth_euler(truth) if use_truth else None
        cmd = wire.command(fc.step(imu, attitude, truth_euler))
        bias_true = vehicle.gyro.total_bias  # the bias in the sample just taken
        vehicle.actuate(cmd)
        vehicle.advance()
        vehicle_rows.append(vehicle_row(truth, bias_true, vehicle.applied_wrench))
        controller_rows.append(controller_row(imu, fc.last_status))
    wall_s = time.perf_counter() - start
    record = FlightRecord.from_parts(
        columns(vehicle_rows, VEHICLE_COLUMNS),
        columns(controller_rows, CONTROLLER_COLUMNS),
        scenario=sc.name,
        controller=controller,
        seed=seed,
        mode="inprocess",
        control_dt_s=sc.control_dt_s,
        duration_s=steps * sc.control_dt_s,
    )
    return record, wall_s
