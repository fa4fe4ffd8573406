"""PX4's rules on the autopilot face, driven by calling its handlers with explicit times."""

from sitl_iasmc import mavconst as mc
from sitl_iasmc.mavconst import PX4_MAIN_MODE_OFFBOARD
from sitl_iasmc.messages import ActuatorControlTarget, AutopilotVersion, CommandLong, SetAttitudeTarget
from vehicle.autopilot import Autopilot
from vehicle.streams import StreamRates

NAN = float("nan")


def setpoint(controls=(0.3, 0.3, 0.3, 0.3), target=(1, 1)):
    return ActuatorControlTarget(0, tuple(controls) + (0.0,) * 4, 0, target)


def command(cmd, *params, target=(1, 1)):
    return CommandLong(cmd, params, target, source=(1, 191))


def offboard():
    return command(mc.MAV_CMD_DO_SET_MODE, mc.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, PX4_MAIN_MODE_OFFBOARD)


def stream(ap, t0, t1, hz=50.0):
    t = t0
    while t <= t1:
        ap.on_setpoint(setpoint(), t)
        t += 1.0 / hz


def flying(ap=None):
    ap = ap or Autopilot()
    stream(ap, 0.0, 1.2)
    assert ap.on_command_long(offboard(), 1.2)[0].result == mc.MAV_RESULT_ACCEPTED
    assert ap.on_command_long(command(mc.MAV_CMD_COMPONENT_ARM_DISARM, 1), 1.2)[0].result == mc.MAV_RESULT_ACCEPTED
    return ap


def test_offboard_needs_two_hertz_for_one_second():
    ap = Autopilot()
    stream(ap, 0.0, 0.8)
    assert ap.on_command_long(offboard(), 0.8)[0].result == mc.MAV_RESULT_TEMPORARILY_REJECTED
    ap = Autopilot()
    stream(ap, 0.0, 2.0, hz=1.5)  # too slow: every gap restarts the stream
    assert ap.on_command_long(offboard(), 2.0)[0].result == mc.MAV_RESULT_TEMPORARILY_REJECTED
    ap = Autopilot()
    stream(ap, 0.0, 1.25, hz=2.5)  # 0, 0.4, 0.8, 1.2 s: 2.5 Hz for 1.2 s
    assert ap.on_command_long(offboard(), 1.25)[0].result == mc.MAV_RESULT_ACCEPTED


def test_setpoints_act_only_when_armed_in_offboard_and_addressed_to_us():
    ap = Autopilot()
    assert ap.on_setpoint(setpoint(), 0.0) is None and ap.counters.ignored_setpoints == 1
    ap = flying()
    assert ap.on_setpoint(setpoint(), 1.25) is not None
    assert ap.on_setpoint(setpoint(target=(2, 1)), 1.26) is None
    assert ap.on_setpoint(setpoint(target=(1, 191)), 1.27) is None


def test_nan_inf_and_out_of_range_are_rejected_counted_and_never_returned():
    ap = flying()
    before = ap.counters.rejected_setpoints
    for bad in ((NAN, 0.3, 0.3, 0.3), (float("inf"), 0.3, 0.3, 0.3), (1.01, 0.3, 0.3, 0.3), (-0.01, 0.3, 0.3, 0.3)):
        assert ap.on_setpoint(setpoint(bad), 1.3) is None
    assert ap.counters.rejected_setpoints == before + 4
    nan_rate = SetAttitudeTarget(0, 128, (1, 0, 0, 0), (NAN, 0.0, 0.0), 0.5, (1, 1))
    assert ap.on_setpoint(nan_rate, 1.3) is None and ap.counters.rejected_setpoints == before + 5


def test_offboard_loss_engages_the_failsafe_once_after_com_of_loss_t():
    ap = flying(Autopilot(offboard_loss_timeout_s=1.0))
    ap.on_setpoint(setpoint(), 2.0)
    assert ap.check_offboard_loss(2.99) == []
    texts = ap.check_offboard_loss(3.01)
    assert ap.failsafe and "Failsafe" in texts[0].text and texts[0].severity == mc.MAV_SEVERITY_CRITICAL
    assert ap.check_offboard_loss(3.5) == []  # announced once
    assert ap.on_setpoint(setpoint(), 3.6) is None  # the controller no longer flies it
    assert ap.system_status() == mc.MAV_STATE_CRITICAL
    # disarming clears it; OFFBOARD can be asked for again after a fresh stream
    ap.on_command_long(command(mc.MAV_CMD_COMPONENT_ARM_DISARM, 0), 4.0)
    assert not ap.failsafe and not ap.armed


def test_commands_get_the_right_ack_and_others_are_ignored():
    ap = Autopilot(links={"offboard": StreamRates({mc.MAVLINK_MSG_ID_ATTITUDE: 20_000})})
    acks = ap.on_command_long(command(mc.MAV_CMD_REQUEST_MESSAGE, mc.MAVLINK_MSG_ID_AUTOPILOT_VERSION), 0.0)
    assert acks[0].result == mc.MAV_RESULT_ACCEPTED and isinstance(acks[1], AutopilotVersion)
    assert acks[0].target == (1, 191)  # the ACK goes back to who asked
    assert ap.on_command_long(command(31337), 0.0)[0].result == mc.MAV_RESULT_UNSUPPORTED
    assert (
        ap.on_command_long(command(mc.MAV_CMD_SET_MESSAGE_INTERVAL, mc.MAVLINK_MSG_ID_ATTITUDE, 40_000), 0.0)[0].result
        == mc.MAV_RESULT_ACCEPTED
    )
    assert ap.links["offboard"].interval_us[mc.MAVLINK_MSG_ID_ATTITUDE] == 40_000
    assert (
        ap.on_command_long(command(mc.MAV_CMD_SET_MESSAGE_INTERVAL, mc.MAVLINK_MSG_ID_ATTITUDE, NAN), 0.0)[0].result
        == mc.MAV_RESULT_DENIED
    )
    assert ap.on_command_long(command(mc.MAV_CMD_COMPONENT_ARM_DISARM, 1, target=(7, 1)), 0.0) == []  # not for us
    assert ap.counters.rejected_commands == 2


def test_stream_rates_follow_their_intervals():
    s = StreamRates({1: 20_000})
    sent = [t for t in range(0, 1_000_000, 5_000) if s.due(1, t)]
    assert len(sent) == 50
    s.set(1, -1)
    assert not any(s.due(1, t) for t in range(0, 1_000_000, 5_000))
    s.set(1, 0)
    assert s.interval_us[1] == 20_000 and not s.set(2, 1000)
