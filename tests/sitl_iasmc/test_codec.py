"""The one codec: what a socket delivers equals what `link/wire.py` gives the in-process sim."""

import dataclasses
import math

from hypothesis import given
from hypothesis import strategies as st

from sitl_iasmc import messages as msg
from sitl_iasmc.link import codec, wire
from sitl_iasmc.link.codec import DatagramParser
from sitl_iasmc.link.mavlink import MAV
from sitl_iasmc.samples import ActuatorCommand, AttitudeSample, ImuSample, TruthState

f = st.floats(-1e3, 1e3, allow_nan=False)
v3 = st.tuples(f, f, f)
usec = st.integers(0, 10**12).map(lambda t: t - t % 5000)


def _through_the_wire(*msgs):
    tx = MAV.MAVLink(None, srcSystem=1, srcComponent=1)
    data = b"".join(m.pack(tx) for m in msgs)
    return DatagramParser(MAV.MAVLink(None, srcSystem=2, srcComponent=191)).parse(data)


@given(usec, v3, v3, v3)
def test_imu_round_trip_equals_wire_rounding(t, g, a, m):
    s = ImuSample(t, g, a, m)
    (msg,) = _through_the_wire(codec.imu_to_msg(s))
    assert codec.msg_to_imu(msg) == wire.imu(s)


@given(usec, v3)
def test_attitude_round_trip_equals_wire_rounding(t, e):
    s = AttitudeSample(t, e)
    (msg,) = _through_the_wire(codec.attitude_to_msg(s))
    assert codec.msg_to_attitude(msg) == wire.attitude(s)


@given(usec, st.tuples(*[st.floats(0, 1)] * 4))
def test_command_round_trip_equals_wire_rounding(t, c):
    cmd = ActuatorCommand(t, c)
    (msg,) = _through_the_wire(codec.command_to_msg(cmd, 1, 1))
    assert codec.msg_to_command(msg) == wire.command(cmd)
    assert (msg.target_system, msg.target_component) == (1, 1)


def test_truth_quaternion_round_trip_equals_wire_rounding():
    q = (math.cos(0.3), math.sin(0.3) * 0.6, math.sin(0.3) * 0.8, 0.0)
    truth = TruthState(5000, (1.0, 2.0, -10.0), (0.1, 0.2, 0.3), q, (0.0, 0.0, 0.0), (0.1, 0.2, 0.3))
    (msg,) = _through_the_wire(codec.truth_to_msg(truth))
    assert codec.msg_to_truth_euler(msg) == wire.truth_euler(truth)


def test_several_messages_in_one_datagram_and_garbage_is_counted_not_raised():
    s = ImuSample(5000, (0.1, 0.2, 0.3), (0.0, 0.0, -9.8), (0.2, 0.0, 0.4))
    msgs = _through_the_wire(codec.attitude_to_msg(AttitudeSample(5000, (0.1, 0.2, 0.3))), codec.imu_to_msg(s))
    assert [m.get_type() for m in msgs] == ["ATTITUDE", "HIGHRES_IMU"]
    parser = DatagramParser(MAV.MAVLink(None, srcSystem=2, srcComponent=191))
    tx = MAV.MAVLink(None, srcSystem=1, srcComponent=1)
    good = codec.imu_to_msg(s).pack(tx)
    for junk in (b"", b"\x00" * 40, good[:-3], good[:10] + b"\xff" + good[11:], bytes(range(256))):
        assert parser.parse(junk) == []
    assert parser.stats.bad_datagrams >= 3
    assert [m.get_type() for m in parser.parse(good)] == ["HIGHRES_IMU"]  # a truncated frame leaves nothing behind


# --- typed messages (sitl_iasmc/messages.py) --------------------------------------------------------

TYPED = [
    msg.Heartbeat(2, 12, 129, 6 << 16, 4),
    msg.StatusText("Failsafe: offboard lost 1.01s, level+descend", 2),
    msg.CommandLong(400, (1.0,), (1, 1), 3),
    msg.CommandAck(176, 1, (1, 191)),
    msg.AutopilotVersion(8192 | 65536, 0x01000000, 0x5349544C),
    msg.ParamRequestList((1, 191)),
    msg.ParamRequestRead("SM_GAM_P", -1, (1, 191)),
    msg.ParamRequestRead("", 3, (1, 1)),
    msg.ParamSet("COM_OF_LOSS_T", 0.5, (1, 1)),
    msg.ParamValue("OL_KP_R", 6.0, 31, 0),
    msg.TimeSync(0, 123456789012),
    msg.TimeSync(987654321, 123456789012),
    msg.SysStatus(7, 7, 7, 12600, 12, (1, 2, 3, 4)),
    msg.HighresImu(ImuSample(5000, (0.5, 0.25, -0.125), (0.0, 0.0, -9.75), (0.25, 0.0, 0.5))),
    msg.Attitude(AttitudeSample(20000, (0.5, -0.25, 1.5)), (0.125, 0.25, -0.5)),
    msg.HilStateQuaternion(5000, (1.0, 0.0, 0.0, 0.0), (0.5, 0.25, 0.125), (0.0, 0.0, -10.0), (0.25, -0.5, 1.0)),
    msg.AttitudeQuaternion(5, (0.5, 0.5, 0.5, 0.5), (0.5, 0.25, 0.125)),
    msg.LocalPositionNed(5, (1.0, 2.0, -3.0), (0.5, 0.25, 0.125)),
    msg.ActuatorControlTarget(5000, (0.5, 0.25, 0.75, 1.0, 0.0, 0.0, 0.0, 0.0), 0, (1, 1)),
    msg.SetAttitudeTarget(5, 128, (1.0, 0.0, 0.0, 0.0), (0.5, -0.25, 0.125), 0.5, (1, 1)),
    msg.AttitudeTarget(5, (1.0, 0.0, 0.0, 0.0), (0.5, -0.25, 0.125), 0.5),
    msg.DebugFloatArray(5000, "IASMC", 1, (1.5, -2.0) + (0.0,) * 56),
    msg.FileTransfer(bytes(range(251)), (1, 1)),
]


def test_every_typed_message_crosses_the_wire_unchanged_and_names_its_sender():
    got = _through_the_wire(*(codec.encode(x) for x in TYPED))
    assert len(got) == len(TYPED)
    for sent, m in zip(TYPED, got):
        back = codec.decode(m)
        assert m.get_type() == sent.kind
        assert back == dataclasses.replace(sent, source=(1, 1)), sent.kind


def test_messages_the_processes_do_not_read_decode_as_other():
    (m,) = _through_the_wire(MAV.MAVLink_vibration_message(5, 0.1, 0.2, 0.3, 0, 0, 0))
    assert codec.decode(m) == msg.Other("VIBRATION", (1, 1))
    assert codec.encode(m) is m  # a MAVLink message passes through encode as it is


def test_a_statustext_longer_than_the_wire_allows_is_cut():
    (m,) = _through_the_wire(codec.encode(msg.StatusText("x" * 80)))
    assert codec.decode(m).text == "x" * msg.STATUSTEXT_MAX
