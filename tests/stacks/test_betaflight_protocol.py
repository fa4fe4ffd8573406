"""Betaflight SITL's packets, frames, sticks and motor layout as its source defines them (target.h,
sitl.c, imu.c, mixer_init.c of the registry's betaflight 0.0.6 source), and our side of them."""

from __future__ import annotations

import math
import struct

import pytest

from sitl_iasmc.frames import euler_to_quat
from sitl_iasmc.params import ParamError
from sitl_iasmc.reference import AttitudeSetpoint
from sitl_iasmc.stacks import layout, pilot
from sitl_iasmc.stacks.betaflight import build, physics, protocol

# target.h's structs as C lays them out on x86-64 (none packed): field name, count, type
FDM_FIELDS = (
    ("timestamp", 1),
    ("gyro", 3),
    ("accel", 3),
    ("quat", 4),
    ("velocity", 3),
    ("position", 3),
    ("pressure", 1),
)


def _fdm(packet: bytes) -> dict:
    values = struct.unpack("<18d", packet)
    out, at = {}, 0
    for name, n in FDM_FIELDS:
        out[name] = values[at : at + n] if n > 1 else values[at]
        at += n
    return out


def _betaflight_angles(packet: bytes) -> tuple[float, float]:
    """Roll and pitch (deg) as the firmware makes them of a state packet's quaternion: imu.c's
    imuComputeRotationMatrix with its SITL sign change of m10 and m20, then roll = atan2(m21, m22),
    pitch = 90 deg - acos(-m20)."""
    w, x, y, z = _fdm(packet)["quat"]
    m20 = 2.0 * (x * z - w * y)
    m21 = 2.0 * (y * z + w * x)
    m22 = 1.0 - 2.0 * (x * x + y * y)
    m20 = -m20  # the SITL hack
    return math.degrees(math.atan2(m21, m22)), 90.0 - math.degrees(math.acos(-m20))


def test_packet_sizes_are_the_c_structs():
    assert (protocol.FDM.size, protocol.RC.size, protocol.SERVO.size) == (144, 40, 16)


def test_a_state_packet_puts_each_field_where_the_firmware_reads_it():
    q = euler_to_quat(0.1, -0.2, 0.3)
    p = _fdm(protocol.state_packet(2.5, (0.1, 0.2, 0.3), (1.0, 2.0, -9.0), q, 100000.0))
    assert p["timestamp"] == 2.5 and p["gyro"] == (0.1, 0.2, 0.3)  # FRD rates as they are (it flips q, r itself)
    assert p["accel"] == (-1.0, 2.0, -9.0)  # (-fx, fy, fz): it negates all three into its FLU specific force
    assert p["quat"] == pytest.approx(q) and p["pressure"] == 100000.0
    assert p["velocity"] == p["position"] == (0.0, 0.0, 0.0)  # (no GPS in its SITL build)


def test_at_rest_level_the_firmware_reads_one_g_up():
    p = _fdm(physics.rest_packet(0.0, (0.0, 0.0, 0.0), 9.81))
    acc_adc = tuple(-a * 256 / 9.80665 for a in p["accel"])  # sitl.c: -acc * ACC_SCALE
    assert acc_adc == pytest.approx((0.0, 0.0, 256.0 * 9.81 / 9.80665))


@pytest.mark.parametrize(
    ("euler_deg", "roll", "pitch"),
    [((10.0, 0.0, 0.0), 10.0, 0.0), ((0.0, 10.0, 0.0), 0.0, -10.0), ((5.0, -8.0, 40.0), 5.0, 8.0)],
)
def test_the_firmware_sees_our_roll_and_minus_our_pitch(euler_deg, roll, pitch):
    """Its roll is ours (right wing down positive), its pitch is nose down positive."""
    q = euler_to_quat(*map(math.radians, euler_deg))
    got = _betaflight_angles(protocol.state_packet(0.0, (0, 0, 0), (0, 0, -9.81), q, 101325.0))
    assert got == pytest.approx((roll, pitch), abs=1e-9)


def test_motor_packets_are_checked():
    good = struct.pack("<4f", 0.055, 0.5, 1.0, 0.3)
    assert protocol.motors(good) == pytest.approx((0.055, 0.5, 1.0, 0.3))
    assert protocol.motors(good[:12]) is None and protocol.motors(good + b"\0") is None
    assert protocol.motors(struct.pack("<4f", math.nan, 0, 0, 0)) is None
    assert (
        protocol.motors(struct.pack("<4f", 1.5, 0, 0, 0)) is None
        and protocol.motors(struct.pack("<4f", -0.1, 0, 0, 0)) is None
    )


def test_sticks_are_linear_in_the_angle_mode_targets():
    s = protocol.Sticks(18)
    ch = s.channels(18.0, 9.0, 100.0, 0.0, armed=False)
    assert ch[0] == 2000 and ch[1] == 1250  # full right roll; nose up 9 deg is stick back (its pitch is nose down)
    assert ch[3] == 1750 and ch[2] == 1000 and ch[protocol.ARM_AUX] == 1000  # yaw 100 of 200 deg/s; disarmed
    armed = s.channels(0.0, 0.0, 0.0, 0.5, armed=True)
    assert armed[protocol.ARM_AUX] > 1700 and armed[2] == 1525 and armed[0] == armed[1] == armed[3] == 1500
    assert s.channels(90.0, -90.0, 1e4, 2.0, armed=True)[:4] == [2000, 2000, 2000, 2000]  # clipped to the range
    assert protocol.RC.unpack(protocol.rc_packet(1.0, ch))[1:] == tuple(ch)


def test_throttle_maps_the_motor_output_back_to_the_stick():
    assert protocol.throttle_for(protocol.IDLE) == 0.0 and protocol.throttle_for(1.0) == 1.0
    assert protocol.throttle_for(0.5) == pytest.approx((0.5 - 0.055) / 0.945)


def test_the_configuration_sets_the_mixer_of_our_frame_and_linear_sticks():
    plus, x = protocol.config_lines("plus", 18), protocol.config_lines("x", 30)
    assert "mixer QUADP" in plus and "set yaw_motors_reversed = ON" in plus and "set angle_limit = 18" in plus
    assert "mixer QUADX" in x and "set yaw_motors_reversed = OFF" in x and "set angle_limit = 30" in x
    assert "aux 0 0 0 1700 2100 0 0" in plus and "aux 1 1 1 900 2100 0 0" in plus  # ARM on AUX1, ANGLE always
    for axis in ("roll", "pitch", "yaw"):
        assert f"set {axis}_rc_rate = 20" in plus and f"set {axis}_srate = 20" in plus
    assert protocol.angle_limit_for((12.0, 10.0)) == 18 and protocol.angle_limit_for((1.0, 1.0)) == 10
    assert protocol.angle_limit_for((70.0, 0.0)) == 80


def test_each_motor_drives_our_rotor_at_its_place_with_its_spin():
    assert layout.rotor_order("x", protocol.LAYOUTS["x"], "bf") == (0, 1, 2, 3)  # ours is ArduPilot's order too
    # QUADP's outputs are right, left, front, rear; ours are rear, right, front, left
    assert layout.rotor_order("plus", protocol.LAYOUTS["plus"], "bf") == (1, 3, 2, 0)
    with pytest.raises(ParamError, match="does not match airframe.frame = plus"):
        layout.rotor_order("plus", protocol.LAYOUTS["x"], "PX4's none_iris")
    assert layout.thrust_fractions((0.5, 1.0, 0.0, 2.0), (1, 3, 2, 0)) == (1.0, 0.25, 0.0, 1.0)


def test_our_layouts_spin_as_the_allocation_matrix_says():
    # x: front right and rear left counter-clockwise (+ yaw torque), as PX4's none_iris and ArduPilot's quad X
    assert layout.our_layout("x") == ((1, 1, 1), (-1, -1, 1), (1, -1, -1), (-1, 1, -1))
    assert layout.our_layout("plus") == ((-1, 0, 1), (0, 1, -1), (1, 0, 1), (0, -1, -1))


def test_the_pilot_flies_the_reference_and_holds_height():
    sp = AttitudeSetpoint((0.1, -0.2, 0.5), (0.0, 0.0, 0.3), (0.0, 0.0, 0.0))
    roll, pitch, yaw_rate, thrust = pilot.angle_mode_targets(sp, (0.0, 0.0, 0.5), 0.0, 1.0, 9.81)
    assert (roll, pitch) == pytest.approx((math.degrees(0.1), math.degrees(-0.2)))
    assert yaw_rate == pytest.approx(math.degrees(0.3)) and thrust == pytest.approx(9.81)
    _, _, yaw_rate, _ = pilot.angle_mode_targets(sp, (0.0, 0.0, 0.4), 0.0, 1.0, 9.81)
    assert yaw_rate == pytest.approx(math.degrees(0.3 + pilot.K_YAW * 0.1))  # closes the yaw angle
    tilted = pilot.angle_mode_targets(sp, (0.3, 0.0, 0.5), 0.5, 1.0, 9.81)[3]
    assert tilted == pytest.approx((9.81 + pilot.K_VZ * 0.5) / math.cos(0.3))  # tilt and sinking: more thrust


def test_a_rotor_speed_fraction_gives_a_quarter_of_the_thrust_each():
    u = physics.fraction_of_speed(9.81, 1e-5, 900.0)
    assert 4 * 1e-5 * (u * 900.0) ** 2 == pytest.approx(9.81)
    assert physics.pressure_pa(0.0) == 101325.0 and physics.pressure_pa(100.0) == pytest.approx(100129, abs=5)


def test_builds_are_kept_per_version_and_patch_set():
    assert build.folder().name == f"{build.FIRMWARE_VERSION}-sdist{build.PACKAGE_VERSION}-stock"
    assert build.folder(("gyropid-sync",)).name.endswith("-gyropid-sync")
    with pytest.raises(build.BuildError, match="unknown Betaflight patch 'nope'"):
        build.firmware(("nope",))


class _Clock:
    """flight.py's clock for the schedule's tests: time moves only by sleeping or by `stall`; a sleep may
    overrun (a process that lost its core)."""

    def __init__(self):
        self.now, self.overrun = 100.0, 0.0

    def monotonic(self):
        return self.now

    def sleep(self, s):
        self.now += s + self.overrun
        self.overrun = 0.0


def _schedule(monkeypatch):
    """A _Flight's clock only (no firmware, no vehicle), its packets' send times, the clock."""
    from sitl_iasmc.stacks.betaflight import flight

    clock, sent = _Clock(), []
    monkeypatch.setattr(flight, "time", clock)

    class Link:  # what _send uses of the link
        stats = physics.LinkStats()

        def rc(self, t, channels):
            pass

        def send_state(self, packet):  # noqa: ARG002 - its time only
            sent.append(clock.now)

    f = object.__new__(flight._Flight)
    f.link, f.dt, f.wall_dt, f.t_fc, f.n, f.wall0 = Link(), 1e-3, 1e-3, 0.0, 0, clock.now
    return f, sent, clock


def test_a_late_step_moves_the_schedule_instead_of_sending_a_burst(monkeypatch):
    """The firmware rates its clock by the gap between the last two state packets (sitl.c's simRate): after
    a stall our packets keep their spacing. A burst of catch-up packets ran its clock tens of times fast and
    its RX failsafe disarmed it in flight (`vehicle --physics-for betaflight` at real time on 2 cores)."""
    f, sent, clock = _schedule(monkeypatch)
    f._send(b"", None)
    clock.now += 0.03  # a stall of 30 steps
    for _ in range(10):
        f._send(b"", None)
    gaps = [b - a for a, b in zip(sent[1:], sent[2:])]
    assert min(gaps) >= 1e-3 - 1e-9, gaps  # spaced by the step, not sent at once (catching up, all were)
    assert f.link.stats.deadline_misses == 1 and f.n == 11


def test_a_sleep_that_overran_is_late_too(monkeypatch):
    f, sent, clock = _schedule(monkeypatch)
    for k in range(6):
        clock.overrun = 5e-3 if k == 3 else 0.0  # the sleep before the 4th packet ends 5 ms late
        f._send(b"", None)
    gaps = [b - a for a, b in zip(sent, sent[1:])]
    assert min(gaps) >= 1e-3 - 1e-9, gaps  # the packet after the late one still waits its step
    assert f.link.stats.deadline_misses == 1
