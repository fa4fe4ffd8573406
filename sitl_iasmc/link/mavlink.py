"""pymavlink, imported once, MAVLink 2 only, dialect `common`.

MAVLINK20 must be set before pymavlink is first imported; importing pymavlink through this module
guarantees it. Everything MAVLink-specific in the project imports from here. The plain numbers (enums,
PX4 modes, identities) live in `sitl_iasmc/mavconst.py`, which pure code may import; they are re-exported
here for link code and tests.
"""

from __future__ import annotations

import os

os.environ["MAVLINK20"] = "1"
os.environ.setdefault("MAVLINK_DIALECT", "common")

from pymavlink import mavutil  # noqa: E402
from pymavlink.dialects.v20 import common as mavlink2  # noqa: E402

from sitl_iasmc.mavconst import (  # noqa: E402
    CONTROLLER_COMPID,
    GCS_COMPID,
    GCS_SYSID,
    PX4_MAIN_MODE_AUTO,
    PX4_MAIN_MODE_MANUAL,
    PX4_MAIN_MODE_OFFBOARD,
    VEHICLE_COMPID,
    VEHICLE_SYSID,
    px4_custom_mode,
    px4_main_mode,
)

MAV = mavlink2

__all__ = [
    "CONTROLLER_COMPID",
    "GCS_COMPID",
    "GCS_SYSID",
    "MAV",
    "PX4_MAIN_MODE_AUTO",
    "PX4_MAIN_MODE_MANUAL",
    "PX4_MAIN_MODE_OFFBOARD",
    "VEHICLE_COMPID",
    "VEHICLE_SYSID",
    "mavlink2",
    "mavutil",
    "px4_custom_mode",
    "px4_main_mode",
]
