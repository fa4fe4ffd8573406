"""Telemetry to the ground station: the DEBUG_FLOAT_ARRAY layouts both processes send every control
step, so that a .tlog alone rebuilds the flight record (`sitl-iasmc report`), and the scenario line.

Controller: name "IASMC", array_id 1, data =
    [0:3] sliding surface s (rad/s)   [3:6] gains k          [6:9] torque command (N m)
    [9:12] rate setpoint w_d (rad/s)  [12:15] EKF attitude   [15:18] EKF gyro bias (rad/s)
    [18] turnaround (us)              [19:22] desired attitude (rad)
    [22:25] attitude fed back (rad)   [25:28] gyro-only attitude (rad)
    [28:31] gyro as received (rad/s)  [31:34] torque saturated flags (0/1)
Vehicle: name "VEHICLE", array_id 2, data =
    [0:3] applied torque (N m) over the step   [3] applied thrust (N)   [4:7] gyro bias + drift (rad/s)
    [7:10] true attitude (rad)                  [10:13] true body rates (rad/s)
time_usec is the control step's sample time in both. Angles are ZYX Euler (roll, pitch, yaw).
"""

from __future__ import annotations

import re

from sitl_iasmc.link.mavlink import MAV

CONTROLLER_NAME, CONTROLLER_ID = "IASMC", 1
VEHICLE_NAME, VEHICLE_ID = "VEHICLE", 2
SCENARIO_PREFIX = "sitl-iasmc "


def _pad(values: list[float]) -> list[float]:
    return values + [0.0] * (58 - len(values))


def controller_msg(st, turnaround_us: float):
    r = st.rate
    data = [
        *r.sliding,
        *r.gain,
        *r.torque_cmd_nm,
        *st.rate_sp,
        *st.euler_ekf,
        *st.bias_ekf,
        turnaround_us,
        *st.setpoint.eta,
        *st.euler_est,
        *st.euler_gyro_only,
        *st.gyro_raw,
        *(float(x) for x in r.saturated),
    ]
    return MAV.MAVLink_debug_float_array_message(st.time_usec, CONTROLLER_NAME.encode(), CONTROLLER_ID, _pad(data))


def vehicle_msg(truth, bias_true, applied_wrench):
    w = applied_wrench
    data = [w[1], w[2], w[3], w[0], *bias_true, *truth.euler_rad, *truth.rates_rad_s]
    return MAV.MAVLink_debug_float_array_message(truth.time_usec, VEHICLE_NAME.encode(), VEHICLE_ID, _pad(data))


def controller_row(msg) -> tuple[float, ...]:
    """The record.CONTROLLER_COLUMNS row a controller message carries."""
    d = msg.data
    return (
        msg.time_usec * 1e-6,
        *d[19:22],
        *d[22:25],
        *d[12:15],
        *d[25:28],
        *d[15:18],
        *d[9:12],
        *d[28:31],
        *d[6:9],
        *d[0:3],
        *d[3:6],
        *d[31:34],
    )


def vehicle_row(msg) -> tuple[float, ...]:
    """The record.VEHICLE_COLUMNS row a vehicle message carries."""
    d = msg.data
    return (msg.time_usec * 1e-6, *d[7:10], *d[4:7], *d[10:13], d[0], d[1], d[2], d[3])


def scenario_text(**fields) -> str:
    """A STATUSTEXT (50 chars) naming what flies: `sitl-iasmc scenario=paper-attitude seed=1 dt=0.005`."""
    return (SCENARIO_PREFIX + " ".join(f"{k}={v}" for k, v in fields.items()))[:50]


def parse_scenario_text(text: str) -> dict[str, str]:
    if not text.startswith(SCENARIO_PREFIX):
        return {}
    return dict(re.findall(r"(\w+)=(\S+)", text))
