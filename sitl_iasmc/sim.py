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
from sitl_iasmc.record import FlightRecord
from vehicle.model import VehicleModel


def simulate(params: Params, controller: str = "iasmc", seed: int | None = None) -> tuple[FlightRecord, float]:
    """Fly one scenario; returns the flight record and the wall time the loop took (s)."""
    sc = params.scenario
    seed = sc.seed if seed is None else seed
    vehicle = VehicleModel(params, seed)
    fc = FlightController(params, controller)
    steps = int(round(sc.duration_s / sc.control_dt_s))
    use_truth = sc.attitude_feedback == "truth"
    rows = []
    append = rows.append
    start = time.perf_counter()
    for _ in range(steps):
        imu, attitude, truth = vehicle.sense()
        imu = wire.imu(imu)
        attitude = wire.attitude(attitude) if attitude is not None else None
        truth_euler = wire.f32x3(truth.euler_rad) if use_truth else None
        cmd = wire.command(fc.step(imu, attitude, truth_euler))
        bias_true = vehicle.gyro.total_bias  # the bias in the sample just taken
        vehicle.actuate(cmd)
        vehicle.advance()
        st = fc.last_status
        w = vehicle.applied_wrench
        rs = st.rate
        append((
            imu.time_usec * 1e-6, *st.setpoint.eta, *truth.euler_rad, *st.euler_est, *st.euler_ekf,
            *st.euler_gyro_only, *st.bias_ekf, *bias_true, *st.rate_sp, *truth.rates_rad_s,
            *imu.gyro_rad_s, *rs.torque_cmd_nm, w[1], w[2], w[3], w[0], *rs.sliding, *rs.gain,
            *rs.saturated,
        ))  # fmt: skip
    wall_s = time.perf_counter() - start
    record = FlightRecord.from_rows(
        rows,
        scenario=sc.name,
        controller=controller,
        seed=seed,
        mode="inprocess",
        control_dt_s=sc.control_dt_s,
        duration_s=steps * sc.control_dt_s,
        torque_limit_nm=params.actuator.torque_limit_nm,
    )
    return record, wall_s
