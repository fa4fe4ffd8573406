"""The plain MAVLink numbers pure code uses are pymavlink's own."""

from sitl_iasmc import mavconst
from sitl_iasmc.link.mavlink import MAV, px4_custom_mode


def test_every_number_equals_pymavlinks():
    assert len(mavconst.PYMAVLINK_NAMES) > 50
    for name in mavconst.PYMAVLINK_NAMES:
        assert getattr(mavconst, name) == getattr(MAV, name), name


def test_identities_and_px4_modes():
    assert (mavconst.VEHICLE_SYSID, mavconst.VEHICLE_COMPID) == (1, MAV.MAV_COMP_ID_AUTOPILOT1)
    assert mavconst.CONTROLLER_COMPID == MAV.MAV_COMP_ID_ONBOARD_COMPUTER
    assert (mavconst.GCS_SYSID, mavconst.GCS_COMPID) == (255, MAV.MAV_COMP_ID_MISSIONPLANNER)
    mode = px4_custom_mode(mavconst.PX4_MAIN_MODE_AUTO, mavconst.PX4_AUTO_SUB_MODE_LAND)
    assert mode == 0x06040000  # PX4's AUTO.LAND
    assert mavconst.px4_main_mode(mode) == 4 and mavconst.px4_sub_mode(mode) == 6
    assert mavconst.PX4_MAIN_MODES[mavconst.PX4_MAIN_MODE_OFFBOARD] == "OFFBOARD"
