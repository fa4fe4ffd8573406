"""In-process simulation: the vehicle core and the controller core wired through the wire rounding.

The same objects the two processes run, in one loop, without sockets: each control step the vehicle
senses, the samples are rounded to float32 as MAVLink would carry them, the controller answers, the
command is rounded likewise, and the vehicle integrates one control period behind the actuator delay.
This is lockstep by construction, so a lockstep two-process run with the same seed matches it exactly.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from sitl_iasmc.control.pipeline import FlightController
from sitl_iasmc.divergence import lost
from sitl_iasmc.layout import CONTROLLER, VEHICLE
from sitl_iasmc.link import wire
from sitl_iasmc.metrics import RECORD_CHUNK_STEPS
from sitl_iasmc.params import Params
from sitl_iasmc.record import FlightRecord, RowStore, columns
from vehicle.model import VehicleModel


@dataclass
class Flown:
    """How a flight of `fly` went: its rows (the control steps flown), whether it diverged, the loop's wall time."""

    steps: int
    diverged: bool
    wall_s: float


def fly(
    params: Params,
    controller: str = "iasmc",
    seed: int | None = None,
    sink: Callable[[dict[str, np.ndarray]], None] = lambda _rows: None,
    chunk_steps: int = RECORD_CHUNK_STEPS,
) -> Flown:
    """Fly one scenario, handing its record to `sink` as it flies: columns of chunk_steps rows (the last
    chunk shorter), the record's own, from its first step. Memory stays that of one chunk however long the
    flight (a sink keeps what it wants: metrics, a file, the whole record).

    A flight that diverges (sitl_iasmc/divergence.py) stops at that step: its record ends there."""
    sc = params.scenario
    seed = sc.seed if seed is None else seed
    vehicle = VehicleModel(params, seed)
    fc = FlightController(params, controller)
    steps = int(round(sc.duration_s / sc.control_dt_s))
    use_truth = sc.attitude_feedback == "truth"
    vehicle_rows, controller_rows = RowStore(VEHICLE.record_width), RowStore(CONTROLLER.record_width)  # 8 B a value
    diverged, flown = False, 0

    def hand_over() -> None:
        nonlocal flown
        if vehicle_rows:
            sink(_joined(vehicle_rows, controller_rows))
            flown += len(vehicle_rows)
            vehicle_rows.clear()
            controller_rows.clear()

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
        if len(vehicle_rows) == chunk_steps:
            hand_over()
    wall_s = time.perf_counter() - start
    if not vehicle_rows and not flown:  # lost at the first step: one row of what there was
        vehicle_rows.append(VEHICLE.record_row(truth, vehicle.gyro.total_bias, vehicle.applied_wrench))
        controller_rows.append(tuple(math.nan for _ in range(CONTROLLER.record_width)))
    hand_over()
    return Flown(flown, diverged, wall_s)


def _joined(vehicle_rows: RowStore, controller_rows: RowStore) -> dict[str, np.ndarray]:
    """The record's columns of these rows (in-process, the controller answered every step the vehicle flew)."""
    return {**columns(controller_rows, CONTROLLER.record_columns), **columns(vehicle_rows, VEHICLE.record_columns)}


def simulate(params: Params, controller: str = "iasmc", seed: int | None = None) -> tuple[FlightRecord, float]:
    """Fly one scenario and keep its whole record: (the record, the wall time the loop took, s). A
    diverged flight's record ends at the step it was lost and says so (`record.diverged`)."""
    parts: list[dict[str, np.ndarray]] = []
    flown = fly(params, controller, seed, parts.append)
    record = FlightRecord.from_chunks(parts, *record_meta(params, controller, seed))
    record.diverged = flown.diverged
    return record, flown.wall_s


def record_meta(params: Params, controller: str, seed: int | None = None) -> tuple:
    """The FlightRecord fields (before `data`, in order) of an in-process flight of `fly`."""
    sc = params.scenario
    steps = int(round(sc.duration_s / sc.control_dt_s))
    return sc.name, controller, sc.seed if seed is None else seed, "inprocess", sc.control_dt_s, steps * sc.control_dt_s


def flight_group(record: FlightRecord, steps: int, lost_control=None) -> dict:
    """metrics.json's `flight` group of an in-process flight's record; `lost_control`: the rule (params.lost_control)."""
    from sitl_iasmc import metrics

    diverged = bool(getattr(record, "diverged", False))
    return flight_of(len(record.t_s), diverged, steps, metrics.lost_control(record, lost_control, diverged))


def flight_of(flown: int, diverged: bool, steps: int, lost: tuple) -> dict:
    """The `flight` group of an in-process flight of `steps` that flew `flown`; `lost`: FlightMetrics.lost_control's."""
    from sitl_iasmc import metrics

    return {
        "completed": not diverged and flown == steps,
        "steps": flown,
        "failsafe_steps": 0,
        "diverged": diverged,
        **metrics.flight_keys(lost),
    }
