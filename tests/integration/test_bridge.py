"""The MAVLink bridge with real processes over UDP loopback: lockstep identity, PX4 rules, restarts, URLs."""

import json
import math
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from sitl_iasmc.link.mavlink import MAV, PX4_MAIN_MODE_OFFBOARD, px4_main_mode
from tests.integration.peers import Peer, interruptible, processes, wait_for_line

pytestmark = pytest.mark.timeout(240)


def cli(*args, timeout=240):
    return subprocess.run([sys.executable, "-m", "sitl_iasmc", *args], capture_output=True, text=True, timeout=timeout)


def test_lockstep_two_processes_equal_the_in_process_sim_bit_for_bit(tmp_path):
    proc = cli("run", "--out", str(tmp_path / "run"), "--no-figures")
    assert proc.returncode == 0, proc.stderr + proc.stdout
    proc = cli("sim", "--out", str(tmp_path / "sim"), "--no-figures")
    assert proc.returncode == 0, proc.stderr
    net = json.loads((tmp_path / "run" / "metrics.json").read_text())["runs"][0]
    ref = json.loads((tmp_path / "sim" / "metrics.json").read_text())["runs"][0]
    assert net["mode"] == "lockstep" and ref["mode"] == "inprocess"
    for key in (
        "scenario",
        "controller",
        "seed",
        "duration_s",
        "angles",
        "rates",
        "torque",
        "sliding",
        "gains",
        "ekf",
        "gyro_only",
    ):
        assert net[key] == ref[key], key
    assert net["timing"]["steps"] == 2400
    link = net["link"]
    assert link["rejected_messages"] == 0 and link["turnaround_us_p99"] > 0


def test_the_vehicle_process_flies_its_truth_and_equals_the_sim_with_it(tmp_path):
    """Plant-only mismatch over the wire: the vehicle process draws and flies its truth (the controller
    process, given the same parameters, never applies it), and the flight is the sim's bit for bit."""
    sets = [
        "--set",
        "scenario.duration_s=3",
        "--set",
        "truth.airframe.inertia_kg_m2=0.0104,0.0104,0.0182",
        "--set",
        "uncertainty.actuator.delay_s=uniform(0.004, 0.016)",
        "--seed",
        "4",
    ]
    proc = cli("run", "--out", str(tmp_path / "run"), "--no-figures", *sets)
    assert proc.returncode == 0, proc.stderr + proc.stdout
    proc = cli("sim", "--out", str(tmp_path / "sim"), "--no-figures", *sets)
    assert proc.returncode == 0, proc.stderr
    net = json.loads((tmp_path / "run" / "metrics.json").read_text())["runs"][0]
    ref = json.loads((tmp_path / "sim" / "metrics.json").read_text())["runs"][0]
    assert net["truth"] == ref["truth"] and net["truth"]["airframe.inertia_kg_m2"] == [0.0104, 0.0104, 0.0182]
    assert 0.004 <= net["truth"]["actuator.delay_s"] <= 0.016
    for key in ("angles", "rates", "torque", "sliding", "gains", "ekf"):
        assert net[key] == ref[key], key
    nominal = cli("sim", "--out", str(tmp_path / "nominal"), "--no-figures", *sets[:2], "--seed", "4")
    assert nominal.returncode == 0, nominal.stderr
    plain = json.loads((tmp_path / "nominal" / "metrics.json").read_text())["runs"][0]
    assert "truth" not in plain and plain["angles"] != ref["angles"]


@pytest.mark.serial
def test_realtime_at_200_hz_tracks_within_a_degree(tmp_path):
    proc = cli("run", "--realtime", "--set", "scenario.duration_s=5", "--out", str(tmp_path), "--no-figures")
    assert proc.returncode == 0, proc.stderr + proc.stdout
    run = json.loads((tmp_path / "metrics.json").read_text())["runs"][0]
    assert run["mode"] == "realtime"
    assert all(v < 1.0 for v in run["angles"]["rmse_after_2s_deg"]), run["angles"]
    assert 0.7 < run["timing"]["realtime_factor"] < 1.3  # it really ran on the wall clock


def _vehicle(spawn, peer, *extra):
    return spawn("vehicle", "--offboard", f"udpout:127.0.0.1:{peer.port}", "--gcs", "none", *extra)


def _command(peer, command, *params):
    p = list(params) + [0.0] * (7 - len(params))
    peer.ep.send(MAV.MAVLink_command_long_message(1, 1, command, 0, *p))


def test_offboard_is_refused_without_a_setpoint_stream_and_granted_with_one():
    peer = Peer(sysid=1, compid=191)
    with processes() as spawn:
        _vehicle(spawn, peer, "--duration", "0")
        peer.wait_for(lambda m: m.get_type() == "HEARTBEAT", 20)
        _command(peer, MAV.MAV_CMD_DO_SET_MODE, MAV.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, PX4_MAIN_MODE_OFFBOARD)
        _, ack = peer.wait_for(lambda m: m.get_type() == "COMMAND_ACK", 5)
        assert ack.command == MAV.MAV_CMD_DO_SET_MODE and ack.result == MAV.MAV_RESULT_TEMPORARILY_REJECTED
        peer.pump(0.2)
        assert any("OFFBOARD refused" in t for t in peer.texts()), peer.texts()
        # now stream setpoints at 50 Hz for 1.2 s, then ask again
        end = time.monotonic() + 1.3
        while time.monotonic() < end:
            peer.ep.send(MAV.MAVLink_set_actuator_control_target_message(0, 0, 1, 1, [0.3] * 4 + [0.0] * 4))
            peer.pump(0.02)
        _command(peer, MAV.MAV_CMD_DO_SET_MODE, MAV.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, PX4_MAIN_MODE_OFFBOARD)
        _, ack = peer.wait_for(lambda m: m.get_type() == "COMMAND_ACK" and m.command == MAV.MAV_CMD_DO_SET_MODE, 5)
        assert ack.result == MAV.MAV_RESULT_ACCEPTED
        _, hb = peer.wait_for(
            lambda m: m.get_type() == "HEARTBEAT" and px4_main_mode(m.custom_mode) == PX4_MAIN_MODE_OFFBOARD, 5
        )
        assert hb.type == MAV.MAV_TYPE_QUADROTOR and hb.get_srcComponent() == 1


def test_bad_commands_are_counted_in_sys_status_and_autopilot_version_answers():
    peer = Peer(sysid=1, compid=191)
    with processes() as spawn:
        _vehicle(spawn, peer, "--duration", "0")
        peer.wait_for(lambda m: m.get_type() == "HEARTBEAT", 20)
        for bad in ([float("nan")] * 4, [float("inf"), 0.3, 0.3, 0.3], [2.0, 0.3, 0.3, 0.3], [-0.5, 0.3, 0.3, 0.3]):
            peer.ep.send(MAV.MAVLink_set_actuator_control_target_message(0, 0, 1, 1, bad + [0.0] * 4))
        for junk in (b"\x00" * 10, b"\xfd\x09garbage", bytes(range(256))):
            peer.ep.write(junk)
        _command(peer, 12345)  # unknown command: UNSUPPORTED, counted
        _command(peer, MAV.MAV_CMD_REQUEST_MESSAGE, MAV.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
        _, ver = peer.wait_for(lambda m: m.get_type() == "AUTOPILOT_VERSION", 5)
        assert ver.capabilities & MAV.MAV_PROTOCOL_CAPABILITY_MAVLINK2
        _, st = peer.wait_for(lambda m: m.get_type() == "SYS_STATUS" and m.errors_count1 >= 4 and m.errors_comm >= 2, 5)
        assert st.errors_count1 == 4 and st.errors_count2 >= 1


@pytest.mark.serial
def test_a_killed_controller_engages_the_failsafe_and_the_vehicle_stays_level(tmp_path):
    ctl_port_peer = Peer()  # the ground station's port, where truth and STATUSTEXT arrive
    gcs = ctl_port_peer
    from sitl_iasmc.orchestra import free_udp_port

    port = free_udp_port()
    with processes() as spawn:
        ctl = spawn("controller", "--connect", f"udpin:127.0.0.1:{port}", "--gcs", f"udpout:127.0.0.1:{gcs.port}")
        spawn(
            "vehicle",
            "--realtime",
            "--duration",
            "0",
            "--offboard",
            f"udpout:127.0.0.1:{port}",
            "--gcs",
            f"udpout:127.0.0.1:{gcs.port}",
        )
        gcs.wait_for(lambda m: m.get_type() == "HEARTBEAT" and m.base_mode & MAV.MAV_MODE_FLAG_SAFETY_ARMED, 30)
        gcs.pump(2.0)  # fly a little
        # the controller's telemetry reaches the ground station: setpoints and IASMC internals
        assert len(gcs.of("ATTITUDE_TARGET")) > 20
        debug = [m for m in gcs.of("DEBUG_FLOAT_ARRAY") if m.name == "IASMC"]
        assert len(debug) > 20 and debug[-1].get_srcComponent() == 191
        k = debug[-1].data[3:6]
        assert all(0.0 <= v <= kmax for v, kmax in zip(k, (2.0, 2.0, 3.0)))
        killed_at = time.monotonic()
        ctl.send_signal(signal.SIGKILL)
        t, text = gcs.wait_for(lambda m: m.get_type() == "STATUSTEXT" and "Failsafe" in m.text, 5)
        # COM_OF_LOSS_T + one control period, + the scheduling of two processes on a busy 2-core host
        assert t - killed_at <= 1.0 + 0.005 + 0.25
        assert t - killed_at >= 0.9
        gcs.log.clear()
        gcs.pump(4.0)  # the rotors held the last command for COM_OF_LOSS_T, as PX4 does: let it recover
        states = gcs.of("HIL_STATE_QUATERNION")
        assert len(states) > 100
        from sitl_iasmc.frames import quat_to_euler

        late = states[3 * len(states) // 4 :]  # the last second
        euler = [quat_to_euler(tuple(s.attitude_quaternion)) for s in late]
        assert max(abs(math.degrees(a)) for e in euler for a in e[:2]) < 2.0  # level
        vz = [s.vz / 100.0 for s in late]
        assert 0.5 < np.mean(vz) < 1.5  # descending at about 1 m/s (NED: down positive)
        _, hb = gcs.wait_for(lambda m: m.get_type() == "HEARTBEAT", 3)
        assert hb.system_status == MAV.MAV_STATE_CRITICAL and px4_main_mode(hb.custom_mode) == 4


@pytest.mark.parametrize("output", ["torques", "attitude-target"])
def test_each_output_format_drives_the_vehicle(tmp_path, output):
    proc = cli("run", "--set", "scenario.duration_s=4", "--out", str(tmp_path), "--no-figures", "--output", output)
    assert proc.returncode == 0, proc.stderr + proc.stdout
    run = json.loads((tmp_path / "metrics.json").read_text())["runs"][0]
    assert all(v < 1.0 for v in run["angles"]["rmse_after_2s_deg"]), run["angles"]
    assert run["controller"] == "iasmc"  # metrics.json names the controller; the printed table what flew
    header = next(line for line in proc.stdout.splitlines() if "metric" in line)
    if output == "attitude-target":  # the vehicle's own PID flew the rate loop, not the IASMC
        assert "IASMC OUTER + VEHICLE PID RATES" in header, proc.stdout
    else:
        assert header.split("┃")[2].strip() == "IASMC", header


def test_the_controller_notices_a_vehicle_restart_and_flies_the_new_one(tmp_path):
    from sitl_iasmc.orchestra import free_udp_port

    gcs = Peer()
    port = free_udp_port()
    ctl_log = open(tmp_path / "controller.log", "w")
    armed = lambda m: m.get_type() == "HEARTBEAT" and m.base_mode & MAV.MAV_MODE_FLAG_SAFETY_ARMED  # noqa: E731
    with processes() as spawn:
        spawn("controller", "--connect", f"udpin:127.0.0.1:{port}", "--gcs", "none", log=ctl_log)
        vehicle_args = (
            "vehicle",
            "--duration",
            "0",
            "--offboard",
            f"udpout:127.0.0.1:{port}",
            "--gcs",
            f"udpout:127.0.0.1:{gcs.port}",
        )
        first = spawn(*vehicle_args)
        gcs.wait_for(armed, 30)
        gcs.pump(1.0)
        first.send_signal(signal.SIGKILL)
        first.wait(5)
        gcs.log.clear()
        spawn(*vehicle_args)
        gcs.wait_for(lambda m: m.get_type() == "HEARTBEAT" and not m.base_mode & MAV.MAV_MODE_FLAG_SAFETY_ARMED, 20)
        gcs.wait_for(armed, 30)  # re-armed by the same controller, after a fresh handshake
        gcs.pump(1.0)
        states = gcs.of("HIL_STATE_QUATERNION")
        assert len(states) > 20 and all(math.isfinite(s.rollspeed) for s in states)
    log = (tmp_path / "controller.log").read_text()
    assert "vehicle restarted, resetting EKF and gains" in log
    assert log.count("arm accepted") >= 2


@pytest.mark.serial
def test_ground_station_streams_follow_set_message_interval():
    from sitl_iasmc.orchestra import free_udp_port

    gcs = Peer()
    port = free_udp_port()

    def rates(seconds, *kinds):
        """Messages per second of each kind over one window of `seconds`."""
        gcs.log.clear()
        gcs.pump(seconds)
        return [len(gcs.of(kind)) / seconds for kind in kinds]

    def interval(msg_id, us):
        gcs.ep.send(
            MAV.MAVLink_command_long_message(1, 1, MAV.MAV_CMD_SET_MESSAGE_INTERVAL, 0, msg_id, us, 0, 0, 0, 0, 0)
        )
        _, ack = gcs.wait_for(
            lambda m: m.get_type() == "COMMAND_ACK" and m.command == MAV.MAV_CMD_SET_MESSAGE_INTERVAL, 5
        )
        return ack.result

    with processes() as spawn:
        spawn("controller", "--connect", f"udpin:127.0.0.1:{port}", "--gcs", "none")
        spawn(
            "vehicle",
            "--realtime",
            "--duration",
            "0",
            "--offboard",
            f"udpout:127.0.0.1:{port}",
            "--gcs",
            f"udpout:127.0.0.1:{gcs.port}",
        )
        gcs.wait_for(lambda m: m.get_type() == "HEARTBEAT" and m.base_mode & MAV.MAV_MODE_FLAG_SAFETY_ARMED, 30)
        hil, pos, att, imu = rates(
            2.0, "HIL_STATE_QUATERNION", "LOCAL_POSITION_NED", "ATTITUDE_QUATERNION", "HIGHRES_IMU"
        )
        assert 40 <= hil <= 55 and 25 <= pos <= 35 and 40 <= att <= 55  # 50, 30, 50 Hz by default
        assert imu == 0  # off on the GCS link until asked for
        assert interval(MAV.MAVLINK_MSG_ID_HIL_STATE_QUATERNION, 100_000) == MAV.MAV_RESULT_ACCEPTED
        assert 8 <= rates(2.0, "HIL_STATE_QUATERNION")[0] <= 11
        assert interval(MAV.MAVLINK_MSG_ID_HIL_STATE_QUATERNION, -1) == MAV.MAV_RESULT_ACCEPTED
        assert rates(1.0, "HIL_STATE_QUATERNION") == [0]
        assert interval(MAV.MAVLINK_MSG_ID_HIL_STATE_QUATERNION, 0) == MAV.MAV_RESULT_ACCEPTED  # default again
        assert interval(MAV.MAVLINK_MSG_ID_HIGHRES_IMU, 10_000) == MAV.MAV_RESULT_ACCEPTED
        hil, imu = rates(2.0, "HIL_STATE_QUATERNION", "HIGHRES_IMU")
        assert 40 <= hil <= 55 and 80 <= imu <= 110
        assert interval(9999, 10_000) == MAV.MAV_RESULT_UNSUPPORTED


def test_tcp_urls_carry_a_lockstep_flight_identical_to_the_sim(tmp_path):
    from sitl_iasmc.orchestra import free_udp_port

    port = free_udp_port()  # also free for TCP on loopback in practice; the test fails loudly if not
    ctl_log = tmp_path / "controller.log"
    with open(ctl_log, "w") as log, processes() as spawn:
        ctl = spawn(
            "controller",
            "--connect",
            f"tcpin:127.0.0.1:{port}",
            "--gcs",
            "none",
            "--set",
            "scenario.duration_s=2",
            "--out",
            str(tmp_path),
            log=log,
        )
        wait_for_line(ctl_log, "listening on")  # the server must listen before the client connects
        veh = spawn(
            "vehicle",
            "--offboard",
            f"tcp:127.0.0.1:{port}",
            "--gcs",
            "none",
            "--set",
            "scenario.duration_s=2",
            "--out",
            str(tmp_path),
        )
        assert veh.wait(120) == 0
        ctl.wait(20)
    assert cli("sim", "--set", "scenario.duration_s=2", "--out", str(tmp_path / "sim"), "--no-figures").returncode == 0
    net = json.loads((tmp_path / "metrics.json").read_text())["runs"][0]
    ref = json.loads((tmp_path / "sim" / "metrics.json").read_text())["runs"][0]
    assert net["angles"] == ref["angles"]


def test_ctrl_c_stops_run_and_all_its_children(tmp_path):
    proc = subprocess.Popen(
        [sys.executable, "-m", "sitl_iasmc", "run", "--out", str(tmp_path), "--set", "scenario.duration_s=60"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
        preexec_fn=interruptible,
    )
    try:
        deadline = time.time() + 60
        while time.time() < deadline and not list(tmp_path.glob("flights/*/vehicle.log")):
            time.sleep(0.2)
        wait_for_line(next(tmp_path.glob("flights/*/vehicle.log")), "flight starts")  # mid-flight
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130
    assert "interrupted" in err
    leftovers = subprocess.run(["pgrep", "-f", f"--out {tmp_path}"], capture_output=True, text=True).stdout.split()
    assert not [p for p in leftovers if int(p) != proc.pid], leftovers


def test_a_crashed_child_stops_run_with_a_clear_message(tmp_path):
    proc = subprocess.Popen(
        [sys.executable, "-m", "sitl_iasmc", "run", "--out", str(tmp_path), "--set", "scenario.duration_s=60"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    try:
        deadline = time.time() + 60
        log = tmp_path / "flights" / "iasmc_seed1" / "vehicle.log"
        while time.time() < deadline and not (log.exists() and "flight starts" in log.read_text()):
            time.sleep(0.2)
        pids = subprocess.run(
            ["pgrep", "-f", f"controller.*--out {tmp_path}"], capture_output=True, text=True
        ).stdout.split()
        assert pids
        for pid in pids:
            os.kill(int(pid), signal.SIGKILL)
        out, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 1
    assert "the controller exited early (status -9)" in err
    assert not subprocess.run(
        ["pgrep", "-f", f"vehicle.*--out {tmp_path}"], capture_output=True, text=True
    ).stdout.split()
