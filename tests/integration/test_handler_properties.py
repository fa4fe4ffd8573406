"""Property tests (hypothesis) on every message handler (issue 6, item 5): any message of the types a
process handles, with any field values the wire can carry (NaN, inf, huge, wrong targets, junk names),
never raises out of the handler, is never applied unless valid, and leaves the state finite."""

from __future__ import annotations

import math
import time

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from groundstation.station import GroundStation, StationOptions
from sitl_iasmc import messages as msg
from sitl_iasmc.controller import ControllerOptions, ControllerProcess
from sitl_iasmc.link import ftp
from sitl_iasmc.link.codec import DatagramParser, decode
from sitl_iasmc.link.faults import FaultPlan, FaultSpec, models
from sitl_iasmc.link.mavlink import MAV, mavutil
from sitl_iasmc.orchestra import free_udp_port
from sitl_iasmc.params import load_params
from sitl_iasmc.samples import ActuatorCommand, RateTarget, controls_valid
from vehicle.autopilot import Autopilot
from vehicle.runner import VehicleOptions, VehicleProcess

SETTINGS = settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
INT_BITS = {
    "uint8_t": 8,
    "uint16_t": 16,
    "uint32_t": 32,
    "uint64_t": 64,
    "int8_t": -8,
    "int16_t": -16,
    "int32_t": -32,
    "int64_t": -64,
}
NAMES = ["COM_OF_LOSS_T", "SR_HIL_HZ", "SM_GAM_P", "OL_KP_R", "CTL_TAU_Y", "PID_P_R", "", "X" * 16, "SM_KMAX_R"]
TYPES = [
    "SET_ACTUATOR_CONTROL_TARGET",
    "SET_ATTITUDE_TARGET",
    "COMMAND_LONG",
    "COMMAND_ACK",
    "PARAM_SET",
    "PARAM_REQUEST_READ",
    "PARAM_REQUEST_LIST",
    "HEARTBEAT",
    "TIMESYNC",
    "HIGHRES_IMU",
    "ATTITUDE",
    "HIL_STATE_QUATERNION",
    "STATUSTEXT",
    "FILE_TRANSFER_PROTOCOL",
    "DEBUG_FLOAT_ARRAY",
]
wire_floats = st.one_of(
    st.floats(width=32), st.sampled_from([0.0, 0.5, 1.0, -1.0, 1e30, -1e30, float("nan"), float("inf")])
)
_packer = mavutil.mavlink_connection("udpout:127.0.0.1:9", source_system=1, source_component=191, dialect="common")
_reader = mavutil.mavlink_connection("udpout:127.0.0.1:9", source_system=1, source_component=1, dialect="common")


def _field(kind: str, length: int, name: str):
    if kind == "char":
        if name == "param_id":
            return st.one_of(st.sampled_from(NAMES), st.text(max_size=16)).map(lambda s: s.encode()[:16])
        return st.binary(max_size=length or 1)
    if kind in ("float", "double"):
        base = wire_floats
    else:
        bits = INT_BITS[kind]
        small = {"target_system": [0, 1, 2, 255], "target_component": [0, 1, 191, 9]}.get(name, [0, 1])
        base = st.one_of(
            st.sampled_from(small),
            st.integers(0, 2**bits - 1) if bits > 0 else st.integers(-(2 ** (-bits - 1)), 2 ** (-bits - 1) - 1),
        )
        if name == "command":
            base = st.one_of(st.sampled_from([400, 176, 511, 512, 12345]), base)
    return st.lists(base, min_size=length, max_size=length) if length else base


@st.composite
def messages(draw, types=TYPES):
    """A message of one of `types` with drawn fields, through the wire and back, decoded to its typed
    dataclass (as a process gets it)."""
    return decode(draw(raw_messages(types)))


@st.composite
def raw_messages(draw, types=TYPES):
    """A message of one of `types` with drawn fields, through the wire and back (the pymavlink object)."""
    kind = draw(st.sampled_from(types))
    cls = getattr(MAV, "MAVLink_" + kind.lower() + "_message")
    lengths = dict(zip(cls.ordered_fieldnames, cls.array_lengths))
    kinds = dict(zip(cls.fieldnames, cls.fieldtypes))
    values = {n: draw(_field(kinds[n], lengths[n], n)) for n in cls.fieldnames}
    msg = cls(**values)
    data = msg.pack(_packer.mav, force_mavlink1=False)
    got = _reader.mav.parse_buffer(data)
    assert got and got[0].get_type() == kind
    return got[0]


def _finite(values) -> bool:
    return all(math.isfinite(v) for v in values)


@SETTINGS
@given(st.lists(messages(), min_size=1, max_size=20))
def test_the_autopilot_applies_only_valid_setpoints_and_never_raises(msgs):
    ap = Autopilot(output="motors")
    ap.armed, ap.main_mode = True, 6  # flying OFFBOARD: the case where a bad setpoint would matter
    now = 0.0
    for m in msgs:
        now += 0.01
        if isinstance(m, msg.ActuatorControlTarget | msg.SetAttitudeTarget):
            got = ap.on_setpoint(m, now, 10_000_000)
            if isinstance(got, ActuatorCommand):
                assert controls_valid(got)
            elif isinstance(got, RateTarget):
                assert _finite((*got.rates_rad_s, got.thrust)) and 0.0 <= got.thrust <= 1.0
        elif isinstance(m, msg.CommandLong):
            replies = ap.on_command_long(m, now)
            assert all(isinstance(r, msg.CommandAck | msg.StatusText | msg.AutopilotVersion) for r in replies)
        ap.check_offboard_loss(now)
    assert ap.main_mode in range(0, 9) and isinstance(ap.armed, bool)


@pytest.fixture(scope="module")
def controller():
    params = load_params("paper-attitude")
    proc = ControllerProcess(
        params, ControllerOptions(f"udpin:127.0.0.1:{free_udp_port()}", f"udpout:127.0.0.1:{free_udp_port()}")
    )
    yield proc
    proc.ep.close()
    proc.gcs.close()


@SETTINGS
@given(st.lists(messages(), min_size=1, max_size=30))
def test_the_controller_handles_anything_and_its_state_stays_finite(controller, msgs):
    for m in msgs:
        controller._on_message(m, time.perf_counter())  # raises on a handler bug: the test fails
    fc = controller.fc
    assert _finite(fc.estimator.euler) and _finite(fc.estimator.bias)
    k = fc.rate_loop.k if hasattr(fc.rate_loop, "k") else [0.0]
    assert _finite(k) and all(0.0 <= v <= km for v, km in zip(k, controller.params.iasmc.k_max))
    for p in controller.param_server.params:
        v = p.get()
        assert math.isfinite(v) and p.lo - 1e-6 <= v <= p.hi + 1e-6, p.name
    if fc.last_status is not None:
        st_ = fc.last_status
        assert _finite(st_.rate_sp) and _finite(st_.rate.torque_cmd_nm)


@pytest.fixture(scope="module")
def vehicle():
    params = load_params("paper-attitude")
    proc = VehicleProcess(
        params, VehicleOptions(f"udpout:127.0.0.1:{free_udp_port()}", f"udpout:127.0.0.1:{free_udp_port()}")
    )
    yield proc
    proc.offboard.close()
    proc.gcs.close()


@SETTINGS
@given(st.lists(messages(), min_size=1, max_size=30), st.sampled_from(["offboard", "gcs"]))
def test_the_vehicle_dispatches_anything_and_applies_only_valid_input(vehicle, msgs, link):
    for m in msgs:
        got = vehicle._dispatch(m, time.monotonic(), link)
        if isinstance(got, ActuatorCommand):
            assert controls_valid(got)
        elif isinstance(got, RateTarget):
            assert _finite((*got.rates_rad_s, got.thrust))
    for p in vehicle.param_server.params:
        v = p.get()
        assert math.isfinite(v) and p.lo - 1e-6 <= v <= p.hi + 1e-6, p.name
    assert vehicle.autopilot.offboard_loss_timeout_s >= 0.1


@SETTINGS
@given(st.lists(raw_messages(), min_size=1, max_size=30))
def test_the_ground_station_records_anything(tmp_path_factory, msgs):
    opts = StationOptions(f"udpin:127.0.0.1:{free_udp_port()}", tmp_path_factory.mktemp("gs") / "x.tlog")
    opts.clients_url = None
    gs = GroundStation(opts)
    try:
        for m in msgs:
            gs.on_message(decode(m), time.monotonic(), bytes(m.get_msgbuf()))
        gs.summary_line(time.monotonic())
        from groundstation.dashboard import render

        render(gs, 80)
        assert gs.tlog.records == len(msgs)
    finally:
        gs.tlog.close()
        gs.ep.close()


@SETTINGS
@given(messages(types=["FILE_TRANSFER_PROTOCOL"]))
def test_the_ftp_nak_answers_anything_for_us_and_nothing_else(m):
    nak = ftp.nak_for(m, 1, 1)
    for_us = m.target[0] in (0, 1) and m.target[1] in (0, 1)
    assert (nak is not None) == for_us
    if nak is not None:
        assert nak.payload[3] == ftp.OP_NAK and nak.target == m.source and len(nak.payload) == ftp.PAYLOAD_BYTES


@settings(max_examples=500, deadline=None)
@given(st.binary(max_size=600))
def test_the_datagram_parser_never_raises_and_counts_what_it_cannot_decode(data):
    parser = DatagramParser(_reader.mav)
    before = parser.stats.bad_datagrams
    msgs = parser.parse(data)
    assert parser.stats.bad_datagrams - before <= 1  # a datagram counts once
    assert msgs or parser.stats.bad_datagrams == before + 1 or not data or parser.stats.unknown_messages


@settings(max_examples=200, deadline=None)
@given(
    st.lists(st.binary(min_size=1, max_size=64), max_size=50),
    st.integers(0, 2**32 - 1),
    st.floats(0, 1),
    st.floats(0, 1),
    st.floats(0, 1),
    st.floats(0, 1),
    st.floats(0, 50),
    st.floats(0, 50),
)
def test_the_fault_model_loses_nothing_it_does_not_count(datagrams, seed, loss, dup, reorder, corrupt, delay, jitter):
    m = models(FaultPlan(FaultSpec(loss, dup, reorder, corrupt, delay, jitter), FaultSpec(), seed))["fwd"]
    out = []
    for i, d in enumerate(datagrams):
        out += m.admit(d, i * 0.001)
    out += m.release_held(1.0)
    c = m.counts
    assert len(out) == c.received - c.dropped + c.duplicated
    assert all(at >= 0 for at, _ in out)
