"""In-process simulation: the vehicle core and the controller core wired through the wire rounding.

The same objects the two processes run, in one loop, without sockets: each control step the vehicle
senses, the samples are rounded to float32 as MAVLink would carry them, the controller answers, the
command is rounded likewise, and the vehicle integrates one control period behind the actuator delay.
This is lockstep by construction, so a lockstep two-process run with the same seed matches it exactly.
"""

from __future__ import annotations

import math
import time

import numpy as np

from sitl_iasmc.control.pipeline import FlightController
from sitl_iasmc.divergence import lost
from sitl_iasmc.layout import CONTROLLER, VEHICLE
from sitl_iasmc.link import wire
from sitl_iasmc.params import Params
from sitl_iasmc.record import FlightRecord, RowStore, columns
from vehicle.model import VehicleModel


def simulate(params: Params, controller: str = "iasmc", seed: int | None = None) -> tuple[FlightRecord, float]:
    """Fly one scenario; returns the flight record and the wall time the loop took (s).

    A flight that diverges (sitl_iasmc/divergence.py) stops at that step: its record ends there and
    says so (`record.diverged`)."""
    sc = params.scenario
    seed = sc.seed if seed is None else seed
    vehicle = VehicleModel(params, seed)
    fc = FlightController(params, controller)
    steps = int(round(sc.duration_s / sc.control_dt_s))
    use_truth = sc.attitude_feedback == "truth"
    vehicle_rows, controller_rows = RowStore(VEHICLE.record_width), RowStore(CONTROLLER.record_width)  # 8 B a value
    diverged = False
    start = time.perf_counter()
    for _ in range(steps):
        imu, attitude, truth = vehicle.sense()
        try:
            imu = wire.imu(imu)
            attitude = wire.attitude(attitude) if attitude is not None else None
            truth_euler = wire.truth_euler(truth) if use_truth else None
            cmd = wire.command(fc.step(imu, attitude, truth_euler))
        except (ArithmeticError, ValueError, np.linalg.LinAlgError):  # numbers past float32 or a singular EKF
            diverged = True
            break
        bias_true = vehicle.gyro.total_bias  # the bias in the sample just taken
        vehicle.actuate(cmd)
        vehicle.advance()
        vehicle_rows.append(VEHICLE.record_row(truth, bias_true, vehicle.applied_wrench))
        controller_rows.append(CONTROLLER.record_row(fc.last_status))
        ekf = fc.estimator.euler + fc.estimator.bias
        if not all(math.isfinite(v) for v in vehicle.state) or lost(
            truth.rates_rad_s, ekf, fc.last_status.rate.torque_cmd_nm
        ):
            diverged = True
            break
    wall_s = time.perf_counter() - start
    if not vehicle_rows:  # lost at the first step: one row of what there was
        vehicle_rows.append(VEHICLE.record_row(truth, vehicle.gyro.total_bias, vehicle.applied_wrench))
        controller_rows.append(tuple(math.nan for _ in range(CONTROLLER.record_width)))
    record = FlightRecord.from_parts(
        columns(vehicle_rows, VEHICLE.record_columns),
        columns(controller_rows, CONTROLLER.record_columns),
        scenario=sc.name,
        controller=controller,
        seed=seed,
        mode="inprocess",
        control_dt_s=sc.control_dt_s,
        duration_s=steps * sc.control_dt_s,
    )
    record.diverged = diverged
    return record, wall_s


def flight_group(record: FlightRecord, steps: int, lost_control=None) -> dict:
    """metrics.json's `flight` group of an in-process flight; `lost_control`: the rule (params.lost_control)."""
    from sitl_iasmc import metrics

    diverged = bool(getattr(record, "diverged", False))
    flown = len(record.t_s)
    return {
        "completed": not diverged and flown == steps,
        "steps": flown,
        "failsafe_steps": 0,
        "diverged": diverged,
        **metrics.flight_keys(metrics.lost_control(record, lost_control, diverged)),
    }
