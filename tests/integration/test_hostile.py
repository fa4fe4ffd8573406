"""Hostile input (issue 6, item 5), loopback only, bounded in count and time: floods of random bytes,
truncated and bit-flipped frames, valid frames with NaN / inf / huge values, unknown message ids and
wrong target ids, at least 50,000 datagrams within 10 s at the vehicle's and the controller's ports.

Three views: the flood from the peer's own address (so it reaches the parser and every handler), at
the vehicle and at the controller; and a flood from a third address at both during a real flight."""

import json
import math
import re
import signal
import socket
import sys
import time

import pytest

from sitl_iasmc.link.mavlink import MAV, PX4_MAIN_MODE_OFFBOARD
from sitl_iasmc.orchestra import free_udp_port
from tests.integration.hostile import controller_flood, expected, link_counters, udp_drops, vehicle_flood
from tests.integration.peers import Peer, processes

pytestmark = pytest.mark.timeout(240)

FLOOD = 55_000
FLOOD_S = 10.0


def _flood(send, datagrams: list[bytes], between=None) -> float:
    """Send FLOOD datagrams (cycling through the given ones) within FLOOD_S, in 10 ms bursts."""
    start = time.monotonic()
    bursts = int(FLOOD_S / 0.011)
    per = -(-FLOOD // bursts)
    sent = 0
    while sent < FLOOD:
        for _ in range(min(per, FLOOD - sent)):
            send(datagrams[sent % len(datagrams)])
            sent += 1
        if between:
            between()
        time.sleep(max(0.0, start + (sent / per) * 0.011 - time.monotonic()))
    elapsed = time.monotonic() - start
    assert elapsed <= FLOOD_S + 0.5, elapsed
    return elapsed


def _stop(proc) -> None:
    proc.send_signal(signal.SIGTERM)
    proc.wait(15)


def test_a_flood_from_the_peers_address_is_counted_and_nothing_in_it_is_applied(tmp_path):
    pool, kinds = vehicle_flood(seed=1, per_kind=500)  # 5,500 distinct datagrams, 10 passes
    expect = expected(kinds, FLOOD)
    peer, gcs = Peer(sysid=1, compid=191), Peer()  # the peer: where the vehicle sends offboard traffic
    log_path = tmp_path / "vehicle.log"
    with open(log_path, "w") as log, processes() as spawn:
        veh = spawn(
            "vehicle",
            "--duration",
            "0",
            "--offboard",
            f"udpout:127.0.0.1:{peer.port}",
            "--gcs",
            f"udpout:127.0.0.1:{gcs.port}",
            log=log,
        )
        peer.wait_for(lambda m: m.get_type() == "HEARTBEAT", 20)
        _, sample = peer.wait_for(lambda m: m.get_type() == "HIGHRES_IMU", 5)
        vehicle_addr = peer.ep.peer  # the vehicle's udpout socket, which the peer answers
        sock = peer.ep.conn.port
        _flood(lambda d: sock.sendto(d, vehicle_addr), pool, between=lambda: (peer.pump(0), gcs.pump(0)))
        gcs.pump(1.0)
        assert veh.poll() is None
        beats = [m for m in gcs.of("HEARTBEAT") if m.get_srcComponent() == 1]
        assert len(beats) >= 9 and not beats[-1].base_mode & MAV.MAV_MODE_FLAG_SAFETY_ARMED  # the wrong-target ARMs
        # the vehicle still does what its real peer asks: parameters intact, OFFBOARD and arming by the rules
        peer.ep.send(MAV.MAVLink_param_request_read_message(1, 1, b"COM_OF_LOSS_T", -1))
        _, value = peer.wait_for(lambda m: m.get_type() == "PARAM_VALUE" and m.param_id == "COM_OF_LOSS_T", 5)
        assert value.param_value == 1.0  # the NaN / huge / wrong-target PARAM_SETs changed nothing
        end = time.monotonic() + 1.3
        while time.monotonic() < end:
            peer.ep.send(MAV.MAVLink_set_actuator_control_target_message(0, 0, 1, 1, [0.3] * 4 + [0.0] * 4))
            peer.pump(0.02)
        for cmd, p1, p2 in (
            (MAV.MAV_CMD_DO_SET_MODE, MAV.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, PX4_MAIN_MODE_OFFBOARD),
            (MAV.MAV_CMD_COMPONENT_ARM_DISARM, 1, 0),
        ):
            peer.ep.send(MAV.MAVLink_set_actuator_control_target_message(0, 0, 1, 1, [0.3] * 4 + [0.0] * 4))
            peer.ep.send(MAV.MAVLink_command_long_message(1, 1, cmd, 0, p1, p2, 0, 0, 0, 0, 0))
            _, ack = peer.wait_for(lambda m, c=cmd: m.get_type() == "COMMAND_ACK" and m.command == c, 5)
            assert ack.result == MAV.MAV_RESULT_ACCEPTED, ack
        last = -1
        for _ in range(40):  # fly 40 lockstep steps, answering each sample
            _, imu = peer.wait_for(lambda m, t=last: m.get_type() == "HIGHRES_IMU" and m.time_usec > t, 5)
            last = imu.time_usec
            peer.ep.send(MAV.MAVLink_set_actuator_control_target_message(last, 0, 1, 1, [0.3] * 4 + [0.0] * 4))
        assert last >= 35 * 5000
        gcs.pump(0.5)
        states = gcs.of("HIL_STATE_QUATERNION")
        assert states and all(math.isfinite(v) for s in states for v in (*s.attitude_quaternion, s.rollspeed, s.vz))
        drops = udp_drops(vehicle_addr[1])
        _stop(veh)
    got = link_counters(log_path.read_text())
    print(f"measured: vehicle counters {got}, kernel drops {drops}")
    assert drops < 0.01 * FLOOD
    for key in ("rejected_setpoints", "rejected_commands", "rejected_params", "not_for_us"):  # exact, less kernel drops
        assert expect[key] - drops <= got[key] <= expect[key], (key, got[key], expect[key], drops)
    assert got["ignored_setpoints"] >= expect["ignored_setpoints"]  # (+ the hold's own, before OFFBOARD)
    # a damaged frame can turn into a well-formed frame of an unknown id (MAVLink checks no CRC there)
    junk = expect["bad_datagrams"] + expect["unknown_messages"]
    assert (
        got["bad_datagrams"] + got["unknown_messages"] >= junk - drops
        and got["bad_datagrams"] >= 0.9 * expect["bad_datagrams"]
    )
    assert got["handler_errors"] == 0
    text = log_path.read_text()
    assert "Traceback" not in text


def test_a_flood_at_the_controller_leaves_its_answers_finite_and_every_reject_counted(tmp_path):
    pool, kinds = controller_flood(seed=2, per_kind=1000)  # 9,000 distinct, cycled
    expect = expected(kinds, FLOOD)
    port = free_udp_port()
    gcs = Peer()
    log_path = tmp_path / "controller.log"
    with open(log_path, "w") as log, processes() as spawn:
        ctl = spawn(
            "controller", "--connect", f"udpin:127.0.0.1:{port}", "--gcs", f"udpout:127.0.0.1:{gcs.port}", log=log
        )
        vehicle = Peer(sysid=1, compid=1)  # the test plays the vehicle: it is the controller's peer
        target = ("127.0.0.1", port)
        beat = vehicle.ep.pack(MAV.MAVLink_heartbeat_message(2, 12, 0, 0, 4, 3)).data
        gcs.wait_for(lambda m: m.get_type() == "HEARTBEAT" and m.get_srcComponent() == 191, 30)  # it is up
        vehicle.ep.conn.port.sendto(beat, target)
        step = {"t": 0, "sent": 0}
        answers = []

        def sample():
            step["t"] += 5000
            msg = MAV.MAVLink_highres_imu_message(
                step["t"], 0, 0, -9.81, 0.01, -0.01, 0.0, 0.2, 0, 0.4, 0, 0, 0, 0, 0x1FF, 0
            )
            vehicle.ep.conn.port.sendto(vehicle.ep.pack(msg).data, target)
            step["sent"] += 1
            vehicle.pump(0)
            gcs.pump(0)

        sock = vehicle.ep.conn.port
        _flood(lambda d: sock.sendto(d, target), pool, between=sample)

        def unanswered() -> int:  # valid samples still to be answered, but those the kernel dropped
            answered = {m.time_usec for m in vehicle.of("SET_ACTUATOR_CONTROL_TARGET")}
            return step["sent"] - udp_drops(port) - udp_drops(vehicle.port) - len(answered)

        # a slow host works through the flood's backlog for a while: wait for it, not a fixed time
        deadline = time.monotonic() + 60
        while unanswered() > 0 and time.monotonic() < deadline:
            vehicle.pump(0.1)
            gcs.pump(0)
        answers = [m for m in vehicle.of("SET_ACTUATOR_CONTROL_TARGET")]
        assert ctl.poll() is None
        drops, answer_drops = udp_drops(port), udp_drops(vehicle.port)
        gcs.wait_for(lambda m: m.get_type() == "SYS_STATUS" and m.get_srcComponent() == 191, 5)  # a fresh one
        _stop(ctl)
    print(
        f"measured: {FLOOD} datagrams, {step['sent']} samples, {len(answers)} answers, kernel drops {drops} (controller) "
        f"{answer_drops} (answers)"
    )
    # every valid sample answered (but those the kernel dropped on the way), with finite, in-range commands
    assert len({m.time_usec for m in answers}) >= step["sent"] - drops - answer_drops
    # most of the flood reached the handlers (the exact counts below are less what the kernel dropped)
    assert step["sent"] > 800 and drops < 0.1 * FLOOD and answer_drops < 0.02 * step["sent"]
    assert all(math.isfinite(v) and 0.0 <= v <= 1.0 for m in answers for v in m.controls[:4])
    rows = [m for m in gcs.of("DEBUG_FLOAT_ARRAY") if m.name == "IASMC"]
    assert rows and all(math.isfinite(v) for m in rows for v in m.data[:34])  # s, k, torque, EKF state
    status = [m for m in gcs.of("SYS_STATUS") if m.get_srcComponent() == 191]
    assert status and status[-1].errors_count1 > 0  # rejected samples, as the ground station sees them
    got = link_counters(log_path.read_text())
    print(f"measured: controller counters {got}")
    for key in ("rejected_samples", "rejected_params", "not_for_us"):  # exact, less what the kernel dropped
        assert expect[key] - drops <= got[key] <= expect[key], (key, got[key], expect[key], drops)
    junk = expect["bad_datagrams"] + expect["unknown_messages"]
    assert got["bad_datagrams"] + got["unknown_messages"] >= junk - drops
    assert got["handler_errors"] == 0 and got["resets"] == 0


# a flood of 55,000 datagrams to both processes inside a 16 s real-time flight: beside the rest and another
# real-time test on a fresh clone the controller missed 1161 of 3200 deadlines (p99 turnaround 109 ms) and
# the vehicle flipped (CI, 2026-12-25); the machine to itself, it holds
@pytest.mark.alone
def test_a_third_party_flood_during_a_flight_changes_nothing_but_the_counters(tmp_path):
    """Datagrams from an address that is not the peer's: the vehicle drops them unread, the controller
    parses them (it listens for anyone) but takes MAVLink only from its autopilot's address."""
    pool_v, _ = vehicle_flood(seed=3, per_kind=500)
    pool_c, _ = controller_flood(seed=4, per_kind=500)
    out = tmp_path / "flight"
    out.mkdir()
    port = free_udp_port()
    with open(out / "vehicle.log", "w") as vlog, open(out / "controller.log", "w") as clog, processes() as spawn:
        spawn("controller", "--connect", f"udpin:127.0.0.1:{port}", "--gcs", "none", "--out", str(out), log=clog)
        veh = spawn(
            "vehicle",
            "--realtime",
            "--set",
            "scenario.duration_s=16",
            "--offboard",
            f"udpout:127.0.0.1:{port}",
            "--gcs",
            "none",
            "--out",
            str(out),
            log=vlog,
        )
        deadline = time.monotonic() + 30
        while "flight starts" not in (text := (out / "vehicle.log").read_text()) and time.monotonic() < deadline:
            time.sleep(0.1)
        vehicle_port = int(re.search(r"\(from [\d.]+:(\d+)\)", text).group(1))
        stranger = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        stranger.bind(("127.0.0.1", 0))
        time.sleep(2.0)
        i = {"n": 0}

        def both(d):
            stranger.sendto(d, ("127.0.0.1", vehicle_port))
            stranger.sendto(pool_c[i["n"] % len(pool_c)], ("127.0.0.1", port))
            i["n"] += 1

        _flood(both, pool_v)
        drops = udp_drops(vehicle_port), udp_drops(port)
        assert veh.wait(60) == 0
    run = json.loads((out / "metrics.json").read_text())["runs"][0]
    assert all(v < 1.0 for v in run["angles"]["rmse_after_2s_deg"]), run["angles"]
    veh_c, ctl_c = link_counters((out / "vehicle.log").read_text()), link_counters((out / "controller.log").read_text())
    print(
        f"measured: RMSE after 2 s {run['angles']['rmse_after_2s_deg']}, deadline misses {run['link']['deadline_misses']}, "
        f"kernel drops {drops}, vehicle {veh_c}, controller {ctl_c}"
    )
    assert (
        veh_c["foreign_datagrams"] == FLOOD - drops[0]
        and veh_c["bad_datagrams"] == 0
        and veh_c["rejected_setpoints"] == 0
    )
    assert ctl_c["foreign_datagrams"] + ctl_c["bad_datagrams"] + ctl_c["unknown_messages"] >= FLOOD - drops[1]
    assert ctl_c["rejected_samples"] == 0 and ctl_c["resets"] == 0  # nothing of it reached the handlers
    assert "Failsafe" not in (out / "vehicle.log").read_text()


# A controller with a handler bug on purpose: a PARAM_SET of BOOM raises inside its parameter server.
# Nothing in the real handlers raises on any input (test_handler_properties.py); this stands for the
# bug that would, to show what a flood of such messages does to the process and its log.
BROKEN_CONTROLLER = """
import sys
from sitl_iasmc import param_server
handle = param_server.ParamServer.handle
def broken(self, req, now_s):
    if getattr(req, "name", "") == "BOOM":
        raise RuntimeError("a handler bug, on purpose")
    return handle(self, req, now_s)
param_server.ParamServer.handle = broken
from sitl_iasmc.cli import main
sys.exit(main(["controller", *sys.argv[1:]]))
"""
GCS_FLOOD = 5000


@pytest.mark.serial
def test_a_flood_that_makes_the_controllers_ground_station_handler_raise_is_counted_the_log_bounded(tmp_path):
    """The controller's ground-station link has the handler-error budget too (sitl_iasmc/runtime.py):
    5 tracebacks a second at most, every error counted, and the flight goes on."""
    gcs = Peer()  # the ground station's seat: the controller sends there and takes datagrams from it
    port = free_udp_port()
    out = tmp_path / "flight"
    ctl_log, veh_log = tmp_path / "controller.log", tmp_path / "vehicle.log"
    with open(ctl_log, "w") as clog, open(veh_log, "w") as vlog, processes() as spawn:
        ctl = spawn(
            log=clog,
            argv=[sys.executable, "-c", BROKEN_CONTROLLER, "--connect", f"udpin:127.0.0.1:{port}"]
            + ["--gcs", f"udpout:127.0.0.1:{gcs.port}", "--out", str(out)],
        )
        veh = spawn(
            "vehicle",
            "--realtime",
            "--set",
            "scenario.duration_s=8",
            "--offboard",
            f"udpout:127.0.0.1:{port}",
            "--gcs",
            "none",
            "--out",
            str(out),
            log=vlog,
        )
        gcs.wait_for(lambda m: m.get_type() == "HEARTBEAT" and m.get_srcComponent() == 191, 30)
        deadline = time.monotonic() + 30
        while "arm accepted" not in ctl_log.read_text() and time.monotonic() < deadline:
            gcs.pump(0.1)
        controller_addr = gcs.ep.peer
        frame = gcs.ep.pack(MAV.MAVLink_param_set_message(1, 191, b"BOOM", 1.0, MAV.MAV_PARAM_TYPE_REAL32)).data
        sock = gcs.ep.conn.port
        for i in range(GCS_FLOOD):  # in bursts of 50 every 20 ms: 2 s of it
            sock.sendto(frame, controller_addr)
            if i % 50 == 49:
                gcs.pump(0.02)
        drops = udp_drops(controller_addr[1])  # at the controller's ground-station socket
        assert veh.wait(60) == 0  # the flight went on to its end
        gcs.pump(0.5)
        assert ctl.poll() is None or ctl.wait(15) == 0
        status = [m for m in gcs.of("SYS_STATUS") if m.get_srcComponent() == 191]
    text = ctl_log.read_text()
    got = link_counters(text)
    tracebacks = [ln for ln in text.splitlines() if "could not handle PARAM_SET" in ln]
    per_second = {}
    for ln in tracebacks:
        per_second[ln[:8]] = per_second.get(ln[:8], 0) + 1  # HH:MM:SS
    print(
        f"measured: {GCS_FLOOD} raising messages, {got['handler_errors']} counted, {len(tracebacks)} logged {per_second}"
    )
    assert got["handler_errors"] == GCS_FLOOD - drops
    assert tracebacks and text.count("Traceback") == len(tracebacks)
    # a budget window of a second can straddle two calendar seconds: at most 10 in any one
    assert max(per_second.values()) <= 10 and len(tracebacks) <= 5 * (len(per_second) + 1)
    assert status and status[-1].errors_count2 > 0  # the ground station sees them counted (SYS_STATUS)
    run = json.loads((out / "metrics.json").read_text())["runs"][0]
    assert run["flight"]["completed"] and run["flight"]["failsafe_steps"] == 0
    assert all(v < 1.0 for v in run["angles"]["rmse_after_2s_deg"]), run["angles"]
