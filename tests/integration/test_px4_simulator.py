"""`vehicle --physics-for px4` against PX4's side of its simulator MAVLink API, played by a harness built
from PX4-Autopilot's src/modules/simulation/simulator_mavlink/SimulatorMavlink.cpp (commit 002cb24e; no
PX4 runs here): it connects on TCP 4560 + instance as PX4 does, sends PX4's HEARTBEAT and its
SET_MESSAGE_INTERVAL request, reads the simulator's messages field by field, then answers each
HIL_SENSOR with one HIL_ACTUATOR_CONTROLS (lockstep), disarmed, then armed. The harness encodes and
checks frames with its own MAVLink 2 packer (from common.xml's field order and CRC_EXTRA), not pymavlink:
golden frames, so the bytes on the wire are what PX4's c_library_v2 expects."""

from __future__ import annotations

import json
import math
import socket
import struct
import subprocess
import sys
import time

import pytest

pytestmark = pytest.mark.timeout(120)

INSTANCE = 7
PORT = 4560 + INSTANCE
ACCEL, GYRO, MAG, BARO = 0x7, 0x38, 0x1C0, 0x1A00
# common.xml: (msgid, CRC_EXTRA, wire format: fields by size, extensions last)
HIL_SENSOR = (
    107,
    108,
    "<Q13fI",
    "<B",
)  # time_usec; xacc..zmag, abs/diff pressure, pressure_alt, temperature; fields_updated; id
HIL_GPS = (
    113,
    124,
    "<QiiiHHHhhhHBB",
    "<BH",
)  # time, lat, lon, alt, eph, epv, vel, vn, ve, vd, cog, fix_type, sats; id, yaw
HIL_STATE_QUATERNION = (115, 4, "<Q4f3fiii3h2H3h", "")
HIL_ACTUATOR_CONTROLS = (93, 47, "<QQ16fB", "")  # time_usec, flags, controls[16], mode
HEARTBEAT = (0, 50, "<IBBBBB", "")
COMMAND_LONG = (76, 152, "<7fHBBB", "")


def x25(data: bytes, crc: int = 0xFFFF) -> int:
    for b in data:
        tmp = b ^ (crc & 0xFF)
        tmp = (tmp ^ (tmp << 4)) & 0xFF
        crc = ((crc >> 8) ^ (tmp << 8) ^ (tmp << 3) ^ (tmp >> 4)) & 0xFFFF
    return crc


def frame(spec, values, ext=(), seq=0, sysid=1, compid=1) -> bytes:
    """A MAVLink 2 frame, its payload's trailing zeros cut as the protocol does."""
    msgid, extra, fmt, ext_fmt = spec
    payload = struct.pack(fmt, *values) + (struct.pack(ext_fmt, *ext) if ext_fmt else b"")
    payload = payload.rstrip(b"\0") or b"\0"
    header = bytes([len(payload), 0, 0, seq, sysid, compid, msgid & 0xFF, (msgid >> 8) & 0xFF, (msgid >> 16) & 0xFF])
    crc = x25(bytes([extra]), x25(header + payload))
    return b"\xfd" + header + payload + struct.pack("<H", crc)


def unframe(buf: bytearray):
    """(msgid, payload padded to its full length, raw frame) of each whole MAVLink 2 frame in buf."""
    out = []
    while True:
        start = buf.find(b"\xfd")
        if start < 0 or len(buf) - start < 12:
            return out
        n = buf[start + 1]
        if len(buf) - start < 12 + n:
            return out
        raw = bytes(buf[start : start + 12 + n])
        del buf[: start + 12 + n]
        msgid = raw[7] | raw[8] << 8 | raw[9] << 16
        out.append((msgid, raw[10 : 10 + n], raw))


def fields(spec, payload: bytes):
    _, _, fmt, ext_fmt = spec
    full = struct.calcsize(fmt) + (struct.calcsize(ext_fmt) if ext_fmt else 0)
    payload = payload.ljust(full, b"\0")
    main = struct.unpack(fmt, payload[: struct.calcsize(fmt)])
    ext = struct.unpack(ext_fmt, payload[struct.calcsize(fmt) :]) if ext_fmt else ()
    return main, ext


class Px4Harness:
    def __init__(self):
        deadline = time.monotonic() + 30
        while True:
            try:
                self.sock = socket.create_connection(("127.0.0.1", PORT), timeout=5)
                break
            except OSError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.1)
        self.buf = bytearray()
        self.pending: list = []
        self.seq = 0
        # what PX4 sends on connecting: one HEARTBEAT (autopilot PX4), HIL_STATE_QUATERNION at 200 Hz please
        self.send(HEARTBEAT, (0, 0, 12, 0, 3, 3))
        self.send(COMMAND_LONG, (115.0, 5000.0, 0, 0, 0, 0, 0, 511, 0, 0, 0))

    def send(self, spec, values):
        self.sock.sendall(frame(spec, values, seq=self.seq & 0xFF, sysid=1, compid=1))
        self.seq += 1

    def messages(self):
        """(frames since the last call up to and including the next HIL_SENSOR, that HIL_SENSOR); None for
        it when the simulator closed the connection."""
        got = []
        while True:
            while self.pending:
                item = self.pending.pop(0)
                got.append(item)
                if item[0] == HIL_SENSOR[0]:
                    return got, item
            data = self.sock.recv(65536)
            if not data:
                return got, None
            self.buf += data
            self.pending += unframe(self.buf)

    def newest_sensor_when_quiet(self, quiet_s: float = 0.3) -> int:
        """The time of the last HIL_SENSOR once none has come for `quiet_s`: before its first answer the
        simulator sends sensors in real time, and a harness slower than 250 Hz (a busy machine) has more
        of them waiting than it read; answering those one by one ran it a sensor behind for the rest."""
        newest, timeout = None, self.sock.gettimeout()
        self.sock.settimeout(quiet_s)
        try:
            while True:
                self.pending += unframe(self.buf)
                for item in self.pending:
                    if item[0] == HIL_SENSOR[0]:
                        newest = _sensor(item)[0]
                self.pending.clear()
                try:
                    data = self.sock.recv(65536)
                except TimeoutError:
                    break
                if not data:
                    break
                self.buf += data
        finally:
            self.sock.settimeout(timeout)
        assert newest is not None, "no HIL_SENSOR"
        return newest

    def actuate(self, t_us, motors, armed):
        controls = list(motors) + [0.0] * (16 - len(motors))
        self.send(HIL_ACTUATOR_CONTROLS, (t_us, 1, *controls, 1 | (128 if armed else 0)))


def _sensor(item):
    (t, *v, fields_updated), (ident,) = fields(HIL_SENSOR, item[1])
    return t, v[0:3], v[3:6], v[6:9], v[9], v[11], v[12], fields_updated, ident


@pytest.fixture
def vehicle(tmp_path):
    argv = [sys.executable, "-m", "sitl_iasmc", "vehicle", "--physics-for", "px4", "--instance", str(INSTANCE)]
    argv += ["--set", "airframe.frame=x", "--duration", "2", "--out", str(tmp_path)]
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    yield proc
    if proc.poll() is None:
        proc.kill()
    proc.communicate(timeout=10)


def test_px4s_side_of_the_simulator_api_message_by_message(vehicle, tmp_path):
    px4 = Px4Harness()
    # 1. before any HIL_ACTUATOR_CONTROLS the simulator sends on its own (PX4 waits for its first HIL_SENSOR)
    times, gps, truth = [], [], []
    for _ in range(30):
        got, sensor = px4.messages()
        for msgid, payload, _raw in got:
            if msgid == HIL_GPS[0]:
                gps.append(fields(HIL_GPS, payload))
            if msgid == HIL_STATE_QUATERNION[0]:
                truth.append(fields(HIL_STATE_QUATERNION, payload)[0])
        t, acc, gyro, mag, p_hpa, alt, temp, upd, ident = _sensor(sensor)
        times.append(t)
        assert ident == 0, "id 0: the sample that sets PX4's clock"
        assert upd & (ACCEL | GYRO) == ACCEL | GYRO  # every frame: accel and gyro, whole groups
        for group in (MAG, BARO):
            assert upd & group in (0, group), hex(upd)  # a group counts only whole
        assert acc == pytest.approx((0.0, 0.0, -9.81), abs=1e-5) and gyro == [0.0, 0.0, 0.0]  # level, at rest
        if upd & BARO:
            assert p_hpa == pytest.approx(1013.25 * (1 - 2.25577e-5 * alt) ** 5.25588, rel=1e-6) and 900 < p_hpa < 1013
            assert 488.0 <= alt < 600.0 and -40 < temp < 60  # above PX4's default home (488 m AMSL)
            baro_alt = alt
        if upd & MAG:
            assert 0.2 < math.sqrt(sum(b * b for b in mag)) < 0.7  # gauss
        # golden frame: our own packer gives the same bytes for the values decoded
        raw = sensor[2]
        main, ext = fields(HIL_SENSOR, sensor[1])
        assert raw == frame(HIL_SENSOR, main, ext, seq=raw[4], sysid=raw[5], compid=raw[6])
    assert times[0] > 0 and all(b - a == 4000 for a, b in zip(times, times[1:])), times[:5]
    assert gps, "HIL_GPS at 10 Hz"
    (t_gps, lat, lon, alt_mm, eph, epv, vel, vn, ve, vd, cog, fix, sats), _ = gps[0]
    assert (
        (lat, lon) == (473977420, 85455940)
        and alt_mm == round(baro_alt * 1000)
        and fix >= 3
        and sats >= 6
        and (eph, epv) == (30, 50)
    )
    assert (vn, ve, vd) == (0, 0, 0) and cog == 65535
    q = truth[0][1:5]
    assert math.isclose(sum(v * v for v in q), 1.0, rel_tol=1e-6)

    # 2. lockstep, disarmed: one HIL_SENSOR per HIL_ACTUATOR_CONTROLS, 4 ms on; the vehicle stands still
    px4.actuate(times[-1], (0.0,) * 4, armed=False)  # the first answer ends the real-time start
    last = px4.newest_sensor_when_quiet()  # (the sensors sent before it arrived, then its own)
    hover = math.sqrt(9.81 / (4 * 1e-5)) / 900.0
    for _ in range(20):
        px4.actuate(last, (0.0,) * 4, armed=False)
        got, sensor = px4.messages()
        t, acc, gyro, *_ = _sensor(sensor)
        assert t == last + 4000 and gyro == [0.0, 0.0, 0.0]
        assert sum(1 for g in got if g[0] == HIL_SENSOR[0]) == 1
        last = t

    # 3. armed at hover, then each axis: the outputs in none_iris's order turn the vehicle the right way
    def hold(motors, steps):
        nonlocal last
        rates = []
        for _ in range(steps):
            px4.actuate(last, motors, armed=True)
            _, sensor = px4.messages()
            t, acc, gyro, *_ = _sensor(sensor)
            assert t == last + 4000
            last = t
            rates.append(gyro)
        return rates

    hold((hover,) * 4, 25)
    d = 0.06
    yaw = hold((hover + d, hover + d, hover - d, hover - d), 10)  # the CCW pair (FR, RL) up: nose right
    back = hold((hover - d, hover - d, hover + d, hover + d), 10)  # the CW pair up: back the other way
    pitch = hold((hover + d, hover, hover + d, hover), 10)  # FR and FL up: nose up
    roll = hold((hover + d, hover, hover, hover + d), 10)  # FR and RR up: left wing down
    # (yaw's authority is small beside the disturbance torque, whose state at this point depends on how
    # long the vehicle stood before lockstep: the two opposite holds' difference cancels it)
    rise, fall = yaw[-1][2] - yaw[0][2], back[-1][2] - back[0][2]
    assert rise > 0 > fall and rise - fall > 0.1, (yaw, back)
    assert pitch[-1][1] > pitch[0][1] + 0.2, pitch[-1]
    assert roll[-1][0] < roll[0][0] - 0.2, roll[-1]
    # 4. garbled bytes between frames, and out-of-range outputs: counted, clipped and survived; the flight
    # ends after its 2 s
    px4.sock.sendall(b"\xfd\x30garbage, not a frame" + bytes(range(40)))  # in place of its answer
    while True:  # after a second without an answer the simulator sends the same sensors again; the garbage
        _, sensor = px4.messages()  # may take the next frame with it (its flags byte says "signed")
        t = _sensor(sensor)[0]
        if t > last:
            break
        assert t == last
        px4.actuate(last, (hover,) * 4, armed=True)
    last = t
    px4.actuate(last, (float("nan"), 2.0, -1.0, hover), armed=True)
    while px4.messages()[1] is not None:
        px4.actuate(last, (hover,) * 4, armed=True)
        last += 4000
    out, err = vehicle.communicate(timeout=30)
    assert vehicle.returncode == 0, err
    run = json.loads((tmp_path / "metrics.json").read_text())["runs"][0]
    assert run["controller"] == "px4" and run["flight"]["steps"] == 500 and run["flight"]["completed"], run["flight"]
    st = run["stack"]
    assert st["ended_by"] == "the scenario's duration" and st["messages"]["bad_controls"] == 1, st["messages"]
    assert st["messages"]["waits"] >= 1 and st["messages"]["bad_frames"] >= 1  # the garbage: counted
    assert st["messages"]["actuator_messages"] >= 520 and st["armed_at_px4_s"] > 0


def test_a_plus_frame_is_refused_for_none_iris_in_one_line(tmp_path):
    argv = [sys.executable, "-m", "sitl_iasmc", "vehicle", "--physics-for", "px4", "--instance", str(INSTANCE)]
    r = subprocess.run([*argv, "--out", str(tmp_path)], capture_output=True, text=True, timeout=60)
    errors = [ln for ln in r.stderr.splitlines() if "error" in ln]
    assert r.returncode != 0 and len(errors) == 1 and "airframe.frame = plus" in errors[0], r.stderr
    assert "Traceback" not in r.stderr
