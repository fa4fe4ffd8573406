"""The controller's side of the offboard protocol, driven with explicit times: no sockets, no clock."""

import pytest

from sitl_iasmc import mavconst as mc
from sitl_iasmc.companion import (
    COMMAND_RETRY_S,
    COMMAND_TRIES,
    INVALID,
    NEW,
    REBOOT,
    REPEAT,
    RESTART_CONFIRM_S,
    STALE,
    STREAM_BEFORE_OFFBOARD_S,
    Handshake,
    SampleGate,
    TimeSyncClock,
)
from sitl_iasmc.messages import CommandAck, Heartbeat, TimeSync
from sitl_iasmc.samples import AttitudeSample, ImuSample


def imu(t_usec, gyro=(0.0, 0.0, 0.0)):
    return ImuSample(t_usec, gyro, (0.0, 0.0, -9.81), (0.2, 0.0, 0.4))


def gate_at(t_usec):
    g = SampleGate()
    assert g.admit(imu(t_usec), 0.0) == NEW
    g.answered(t_usec)
    return g


def test_a_repeated_sample_is_answered_from_the_cache_and_an_older_one_ignored():
    g = gate_at(10_000)
    assert g.admit(imu(10_000), 0.1) == REPEAT and g.repeats_answered == 1
    assert g.admit(imu(5_000), 0.1) == STALE and g.stale_samples == 1
    assert g.admit(imu(15_000), 0.1) == NEW


def test_nan_inf_and_out_of_range_samples_are_rejected_and_counted():
    g = SampleGate()
    for bad in ((float("nan"), 0, 0), (float("inf"), 0, 0), (40.0, 0, 0)):
        assert g.admit(imu(5000, bad), 0.0) == INVALID
    assert g.admit(imu(-5, (0, 0, 0)), 0.0) == INVALID
    assert g.rejected_samples == 4 and g.last_usec is None
    assert g.attitude(AttitudeSample(0, (0.0, 2.0, 0.0))) is None  # pitch beyond 90 deg
    assert g.truth((float("nan"), 0.0, 0.0)) is None and g.rejected_samples == 6


def test_a_reboot_is_time_back_to_zero_that_stays_for_restart_confirm_s():
    g = gate_at(500_000)
    assert g.admit(imu(0), 10.0) == STALE  # a late copy of the first sample, maybe
    assert g.admit(imu(0), 10.0 + RESTART_CONFIRM_S / 2) == STALE
    assert g.admit(imu(0), 10.0 + RESTART_CONFIRM_S) == REBOOT
    g.answered(0)
    assert g.admit(imu(0), 10.3) == REPEAT  # the new vehicle's hold, answered from the cache


def test_a_late_zero_sample_among_new_ones_is_no_reboot():
    g = gate_at(500_000)
    assert g.admit(imu(0), 10.0) == STALE
    assert g.admit(imu(505_000), 10.1) == NEW  # the stream goes on: the zero was a late copy
    g.answered(505_000)
    assert g.admit(imu(0), 10.0 + RESTART_CONFIRM_S + 0.01) == STALE  # the clock starts again


def test_silence_is_told_once_and_its_end_too(caplog):
    caplog.set_level("INFO", logger="controller")
    g = gate_at(5000)
    g.check_silence(1.0)
    g.check_silence(2.5)
    g.check_silence(3.0)
    assert sum("no samples from the autopilot" in r.message for r in caplog.records) == 1
    g.admit(imu(10_000), 4.0)
    assert any("samples again after 4.0 s" in r.message for r in caplog.records)


AUTOPILOT = Heartbeat(mc.MAV_TYPE_QUADROTOR, mc.MAV_AUTOPILOT_PX4, source=(1, 1))


def flying() -> Heartbeat:
    return Heartbeat(
        mc.MAV_TYPE_QUADROTOR,
        mc.MAV_AUTOPILOT_PX4,
        mc.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mc.MAV_MODE_FLAG_SAFETY_ARMED,
        mc.px4_custom_mode(mc.PX4_MAIN_MODE_OFFBOARD),
        source=(1, 1),
    )


def test_the_handshake_asks_for_streams_then_offboard_after_the_stream_then_arms():
    h = Handshake(0.005, 50.0)
    assert h.due(0.0) == []  # no autopilot heard yet
    h.on_heartbeat(Heartbeat(mc.MAV_TYPE_GCS, 8, source=(255, 190)))  # not an autopilot component
    assert h.target is None
    h.on_heartbeat(AUTOPILOT)
    streams = h.due(1.0)
    assert [(c.command, c.param1, c.param2) for c in streams] == [
        (mc.MAV_CMD_SET_MESSAGE_INTERVAL, mc.MAVLINK_MSG_ID_HIGHRES_IMU, 5000),
        (mc.MAV_CMD_SET_MESSAGE_INTERVAL, mc.MAVLINK_MSG_ID_ATTITUDE, 20000),
    ]
    assert all(c.target == (1, 1) and c.confirmation == 0 for c in streams)
    for c in streams:
        h.on_ack(CommandAck(c.command, mc.MAV_RESULT_ACCEPTED, (1, 191), (1, 1)))
    h.replied(1.0)
    h.replied(1.05)  # the stream began at the first reply
    assert h.due(1.0 + STREAM_BEFORE_OFFBOARD_S - 0.01) == []  # PX4 refuses OFFBOARD before 1 s of setpoints
    (mode,) = h.due(1.0 + STREAM_BEFORE_OFFBOARD_S)
    assert (mode.command, mode.param1, mode.param2) == (
        mc.MAV_CMD_DO_SET_MODE,
        mc.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
        mc.PX4_MAIN_MODE_OFFBOARD,
    )
    assert h.due(2.3) == []  # asked; not again before COMMAND_RETRY_S
    h.on_ack(CommandAck(mc.MAV_CMD_DO_SET_MODE, mc.MAV_RESULT_TEMPORARILY_REJECTED))
    (again,) = h.due(2.2 + COMMAND_RETRY_S)
    assert again.command == mc.MAV_CMD_DO_SET_MODE
    h.on_ack(CommandAck(mc.MAV_CMD_DO_SET_MODE, mc.MAV_RESULT_ACCEPTED))
    (arm,) = h.due(3.0)
    assert (arm.command, arm.param1) == (mc.MAV_CMD_COMPONENT_ARM_DISARM, 1.0)
    h.on_ack(CommandAck(mc.MAV_CMD_COMPONENT_ARM_DISARM, mc.MAV_RESULT_ACCEPTED))
    h.on_heartbeat(flying())
    assert h.due(5.0) == []  # flying: nothing more to ask


def test_unacknowledged_commands_are_resent_with_the_retry_count_then_given_up():
    h = Handshake(0.005, 50.0)
    h.on_heartbeat(AUTOPILOT)
    h.due(0.0)
    sent = []
    now = 0.0
    for _ in range(20):
        now += COMMAND_RETRY_S
        sent += [c for c in h.due(now) if c.command == mc.MAV_CMD_SET_MESSAGE_INTERVAL]
    # two requests, each resent COMMAND_TRIES - 1 times, confirmation 1, 2, ...
    assert len(sent) == 2 * (COMMAND_TRIES - 1)
    assert sorted({c.confirmation for c in sent}) == list(range(1, COMMAND_TRIES))
    assert h.unacked == []


def test_an_ack_settles_the_oldest_command_of_its_kind():
    h = Handshake(0.005, 50.0)
    h.on_heartbeat(AUTOPILOT)
    h.due(0.0)
    h.on_ack(CommandAck(mc.MAV_CMD_SET_MESSAGE_INTERVAL, mc.MAV_RESULT_ACCEPTED))
    (left,) = h.unacked
    assert left[0].param1 == mc.MAVLINK_MSG_ID_ATTITUDE
    (resent,) = h.due(COMMAND_RETRY_S)
    assert resent.param1 == mc.MAVLINK_MSG_ID_ATTITUDE and resent.confirmation == 1


def test_a_reset_asks_for_everything_again():
    h = Handshake(0.005, 50.0)
    h.on_heartbeat(AUTOPILOT)
    assert len(h.due(0.0)) == 2
    h.reset()
    assert len(h.due(0.1)) == 2 and h.target == (1, 1)


def test_timesync_measures_the_round_trip_and_the_offset_of_its_own_requests_only():
    c = TimeSyncClock()
    req = c.request(1_000_000_000)
    assert req == TimeSync(0, 1_000_000_000)
    assert not c.on_message(TimeSync(0, 1_000_000_000), 1_001_000_000)  # a request, not an answer
    assert not c.on_message(TimeSync(77, 5), 1_001_000_000)  # not ours
    assert c.on_message(TimeSync(50_000_000_000, 1_000_000_000), 1_002_000_000)
    assert c.rtt_us == [2000.0] and c.offset_ns == 50_000_000_000 - 1_001_000_000
    assert not c.on_message(TimeSync(50_000_000_000, 1_000_000_000), 1_003_000_000)  # answered once
    c.request(2_000_000_000)
    c.request(8_000_000_000)  # the first is forgotten after 5 s
    assert not c.on_message(TimeSync(1, 2_000_000_000), 8_000_000_100)


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), 1e30])
def test_commands_carry_exactly_seven_params(bad):
    from sitl_iasmc.messages import CommandLong

    c = CommandLong(400, (1.0, bad))
    assert len(c.params) == 7 and c.param1 == 1.0 and c.params[2:] == (0.0,) * 5
