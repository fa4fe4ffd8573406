"""pymavlink, imported once, MAVLink 2 only, dialect `common` (DESIGN.md section 7).

MAVLINK20 must be set before pymavlink is first imported; importing pymavlink through this module
guarantees it. Everything MAVLink-specific in the project imports from here.
"""

from __future__ import annotations

import os

os.environ["MAVLINK20"] = "1"
os.environ.setdefault("MAVLINK_DIALECT", "common")

from pymavlink import mavutil  # noqa: E402
from pymavlink.dialects.v20 import common as mavlink2  # noqa: E402

MAV = mavlink2

# Identities (DESIGN.md section 7).
VEHICLE_SYSID, VEHICLE_COMPID = 1, mavlink2.MAV_COMP_ID_AUTOPILOT1
CONTROLLER_COMPID = mavlink2.MAV_COMP_ID_ONBOARD_COMPUTER  # 191
GCS_SYSID, GCS_COMPID = 255, mavlink2.MAV_COMP_ID_MISSIONPLANNER

# PX4 custom modes: custom_mode = main_mode << 16 (sub mode in the top byte, 0 here).
PX4_MAIN_MODE_MANUAL = 1
PX4_MAIN_MODE_POSCTL = 3
PX4_MAIN_MODE_AUTO = 4
PX4_MAIN_MODE_OFFBOARD = 6


def px4_custom_mode(main_mode: int, sub_mode: int = 0) -> int:
    return (main_mode << 16) | (sub_mode << 24)


def px4_main_mode(custom_mode: int) -> int:
    return (custom_mode >> 16) & 0xFF


__all__ = ["MAV", "mavutil", "mavlink2", "px4_custom_mode", "px4_main_mode"]
