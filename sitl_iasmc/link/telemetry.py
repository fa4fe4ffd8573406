"""Telemetry to the ground station: the DEBUG_FLOAT_ARRAY both processes send every control step, so
that a .tlog alone rebuilds the flight record (`sitl-iasmc report`), and the scenario line.

The layouts are the tables in sitl_iasmc/layout.py (one per side; record and wire come from them):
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
(tests/sitl_iasmc/test_layout.py holds this text and the tables equal.)
"""

from __future__ import annotations

import re

from sitl_iasmc import layout
from sitl_iasmc.link.mavlink import MAV

SCENARIO_PREFIX = "sitl-iasmc "


def message(side: layout.Layout, *sources):
    """The DEBUG_FLOAT_ARRAY of one side's layout, from the sources it reads."""
    time_usec, data = side.telemetry(*sources)
    return MAV.MAVLink_debug_float_array_message(time_usec, side.name.encode(), side.array_id, data)


def scenario_text(**fields) -> str:
    """A STATUSTEXT (50 chars) naming what flies: `sitl-iasmc scenario=paper-attitude seed=1 dt=0.005`."""
    return (SCENARIO_PREFIX + " ".join(f"{k}={v}" for k, v in fields.items()))[:50]


def parse_scenario_text(text: str) -> dict[str, str]:
    if not text.startswith(SCENARIO_PREFIX):
        return {}
    return dict(re.findall(r"(\w+)=(\S+)", text))
