"""MAVLink 2 signing on the bridge: signed flights fly; unsigned and wrong-key traffic is refused."""

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from sitl_iasmc.link.mavlink import MAV
from sitl_iasmc.link.signing import write_key
from sitl_iasmc.orchestra import free_udp_port
from tests.integration.hostile import Forge, link_counters
from tests.integration.peers import Peer, processes, wait_for_line

pytestmark = pytest.mark.timeout(240)


def cli(*args, timeout=240):
    return subprocess.run([sys.executable, "-m", "sitl_iasmc", *args], capture_output=True, text=True, timeout=timeout)


def test_a_signed_lockstep_flight_equals_the_unsigned_sim(tmp_path):
    key = tmp_path / "key.bin"
    write_key(key)
    proc = cli(
        "run",
        "--signing-key",
        str(key),
        "--set",
        "scenario.duration_s=3",
        "--out",
        str(tmp_path / "run"),
        "--no-figures",
    )
    assert proc.returncode == 0, proc.stderr + proc.stdout
    assert cli("sim", "--set", "scenario.duration_s=3", "--out", str(tmp_path / "sim"), "--no-figures").returncode == 0
    net = json.loads((tmp_path / "run" / "metrics.json").read_text())["runs"][0]
    ref = json.loads((tmp_path / "sim" / "metrics.json").read_text())["runs"][0]
    assert net["angles"] == ref["angles"] and net["ekf"] == ref["ekf"]
    assert net["link"]["rejected_messages"] == 0
    # every signed frame accepted, none taken for a replay, on either side; a retransmit is only timing (an
    # answer slower than the resend wait on a busy machine: 2 once beside the other test worker), answered
    # from the controller's cache, and the flight still equals sim above
    assert net["link"]["vehicle"]["signing_rejected"] == net["link"]["controller"]["signing_rejected"] == 0
    for log in (tmp_path / "run" / "flights").glob("*/*.log"):
        assert key.read_bytes().hex() not in log.read_text()


def test_unsigned_and_wrong_key_commands_are_refused(tmp_path):
    key = tmp_path / "key.bin"
    write_key(key)
    peer = Peer(sysid=1, compid=191)  # unsigned: it still reads the vehicle's signed messages
    other = tmp_path / "other.bin"
    with processes() as spawn:
        spawn(
            "vehicle",
            "--duration",
            "0",
            "--signing-key",
            str(key),
            "--offboard",
            f"udpout:127.0.0.1:{peer.port}",
            "--gcs",
            "none",
        )
        _, hb = peer.wait_for(lambda m: m.get_type() == "HEARTBEAT", 20)
        arm = MAV.MAVLink_command_long_message(1, 1, MAV.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
        peer.ep.send(arm)  # unsigned
        peer.ep.write(Forge(1, 191, write_key(other), link_id=9).frame(arm))  # signed, but with another key
        peer.pump(1.5)
        assert not peer.of("COMMAND_ACK")  # neither was answered ...
        statuses = peer.of("SYS_STATUS")
        assert statuses and statuses[-1].errors_comm >= 2  # ... both were counted
        assert not any(m.base_mode & MAV.MAV_MODE_FLAG_SAFETY_ARMED for m in peer.of("HEARTBEAT"))


@pytest.mark.parametrize(
    "content, mode, words",
    [
        (os.urandom(16), 0o600, "exactly 32 bytes (it holds 16)"),
        (os.urandom(32), 0o644, "readable by others"),
    ],
    ids=["short", "world-readable"],  # (the keys are random: test ids must be the same in every worker)
)
def test_a_bad_key_file_is_refused_with_a_clear_error(tmp_path, content, mode, words):
    key = tmp_path / "key.bin"
    key.write_bytes(content)
    key.chmod(mode)
    for command in ("vehicle", "controller", "run"):
        proc = cli(command, "--signing-key", str(key), timeout=60)
        assert proc.returncode == 2, (command, proc.stderr)
        assert words in proc.stderr and content.hex() not in proc.stderr


# --- the full suite (issue 6, item 6) ---------------------------------------------------------------


def _setpoint(t: int, value: float):
    return MAV.MAVLink_set_actuator_control_target_message(t, 0, 1, 1, [value] * 4 + [0.0] * 4)


def _param_set(name: bytes, value: float, target=(1, 1)):
    return MAV.MAVLink_param_set_message(*target, name, value, MAV.MAV_PARAM_TYPE_REAL32)


def _read_param(peer: Peer, name: str, target=(1, 1)) -> float:
    peer.ep.send(MAV.MAVLink_param_request_read_message(*target, name.encode(), -1))
    _, v = peer.wait_for(lambda m: m.get_type() == "PARAM_VALUE" and m.param_id == name, 5)
    return v.param_value


def _key_forms(key: bytes) -> list[bytes]:
    import base64

    return [key, key.hex().encode(), key.hex().upper().encode(), base64.b64encode(key)]


def test_unsigned_wrong_key_and_replayed_setpoints_commands_and_params_are_never_applied(tmp_path):
    """The vehicle, signed, flown in lockstep by the test as its (signed) controller; an attacker on the
    controller's own address sends unsigned, wrong-key and replayed frames. None is applied; each is
    counted; the ground station hears one STATUSTEXT per offending source; the key is in no log or tlog."""
    key, other = tmp_path / "key.bin", tmp_path / "other.bin"
    k, wrong_key = write_key(key), write_key(other)
    peer = Peer(sysid=1, compid=191, signing_key=k)  # the controller's seat, signing with the right key
    gcs_port = free_udp_port()
    unsigned, wrong = Forge(1, 191), Forge(7, 7, wrong_key)
    replayer = Forge(1, 191, k, link_id=3)
    injected = 0

    def inject(*frames: bytes) -> None:
        nonlocal injected
        for f in frames:
            peer.ep.write(f)
            injected += 1

    tlog = tmp_path / "gcs.tlog"
    with open(tmp_path / "vehicle.log", "w") as vlog, open(tmp_path / "gcs.log", "w") as glog, processes() as spawn:
        gcs = spawn(
            "gcs",
            "--listen",
            f"udpin:127.0.0.1:{gcs_port}",
            "--headless",
            "--tlog",
            str(tlog),
            "--signing-key",
            str(key),
            log=glog,
        )
        veh = spawn(
            "vehicle",
            "--duration",
            "0",
            "--signing-key",
            str(key),
            "--offboard",
            f"udpout:127.0.0.1:{peer.port}",
            "--gcs",
            f"udpout:127.0.0.1:{gcs_port}",
            log=vlog,
        )
        peer.wait_for(lambda m: m.get_type() == "HEARTBEAT", 20)
        # 1. the handshake, signed: setpoints for 1.3 s, OFFBOARD, arm
        end = time.monotonic() + 1.3
        while time.monotonic() < end:
            peer.ep.send(_setpoint(0, 0.3))
            peer.pump(0.02)
        for cmd, p1, p2 in (
            (MAV.MAV_CMD_DO_SET_MODE, MAV.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 6),
            (MAV.MAV_CMD_COMPONENT_ARM_DISARM, 1, 0),
        ):
            peer.ep.send(_setpoint(0, 0.3), MAV.MAVLink_command_long_message(1, 1, cmd, 0, p1, p2, 0, 0, 0, 0, 0))
            _, ack = peer.wait_for(lambda m, c=cmd: m.get_type() == "COMMAND_ACK" and m.command == c, 5)
            assert ack.result == MAV.MAV_RESULT_ACCEPTED
        # 2. lockstep: a forged answer to the current sample must not advance the vehicle; the real one does
        last, previous = -1, b""
        for step in range(30):
            _, imu = peer.wait_for(lambda m, t=last: m.get_type() == "HIGHRES_IMU" and m.time_usec > t, 5)
            t = imu.time_usec
            assert last < 0 or t == last + 5000  # exactly one step per real answer
            inject(unsigned.frame(_setpoint(t, 1.0)), wrong.frame(_setpoint(t, 1.0)))
            if step:  # and the previous step's real answer, replayed
                inject(previous)
            peer.pump(0.03)
            assert not [m for m in peer.of("HIGHRES_IMU") if m.time_usec > t], "a forged setpoint advanced the vehicle"
            previous = peer.ep.pack(_setpoint(t, 0.3)).data
            peer.ep.write(previous)
            last = t
        # 3. parameters: signed 2.0 then 3.0; the 2.0 frame replayed; unsigned and wrong-key 9.0
        first = replayer.frame(_param_set(b"COM_OF_LOSS_T", 2.0))
        peer.ep.write(first)
        assert _read_param(peer, "COM_OF_LOSS_T") == 2.0
        peer.ep.send(_param_set(b"COM_OF_LOSS_T", 3.0))
        assert _read_param(peer, "COM_OF_LOSS_T") == 3.0
        inject(first, unsigned.frame(_param_set(b"COM_OF_LOSS_T", 9.0)), wrong.frame(_param_set(b"COM_OF_LOSS_T", 9.0)))
        peer.pump(0.3)
        assert _read_param(peer, "COM_OF_LOSS_T") == 3.0
        # 4. commands: forged DISARMs; a signed request answered once, its replay not at all
        disarm = MAV.MAVLink_command_long_message(1, 1, MAV.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0, 0, 0, 0, 0, 0, 0)
        inject(unsigned.frame(disarm), wrong.frame(disarm))
        request = replayer.frame(
            MAV.MAVLink_command_long_message(
                1, 1, MAV.MAV_CMD_REQUEST_MESSAGE, 0, MAV.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0
            )
        )
        peer.ep.write(request)
        peer.wait_for(lambda m: m.get_type() == "AUTOPILOT_VERSION", 5)
        peer.log.clear()
        inject(request)
        peer.pump(1.2)
        assert not peer.of("AUTOPILOT_VERSION") and not peer.of("COMMAND_ACK")
        beats = [m for m in peer.of("HEARTBEAT") if m.get_srcComponent() == 1]
        assert beats and beats[-1].base_mode & MAV.MAV_MODE_FLAG_SAFETY_ARMED  # still armed
        _, status = peer.wait_for(lambda m: m.get_type() == "SYS_STATUS", 3)
        assert status.errors_comm >= injected
        for source in ("unsigned msg from 1:191", "wrong-key msg from 7:7"):  # announced, and recorded
            wait_for_line(tmp_path / "gcs.log", f"[1:1] Signing: rejected {source}")
        veh.send_signal(signal.SIGTERM)
        veh.wait(15)
        wait_for_line(tmp_path / "gcs.log", "[1:1] SIM STOPPED")  # the vehicle's last words reached the tlog
        gcs.terminate()
        gcs.wait(15)
    vehicle_log = (tmp_path / "vehicle.log").read_text()
    counters = link_counters(vehicle_log)
    assert int(counters["signing_rejected"]) == injected
    line = next(ln for ln in vehicle_log.splitlines() if "signing rejects on udpout" in ln)
    print(
        f"measured: {injected} forged or replayed frames, {counters['signing_rejected']} rejected; {line.split(': ', 1)[1]}"
    )
    assert "1:191 unsigned 32, replayed 31" in line and "7:7 wrong-key 32" in line  # 30 + 1 + 1; 29 + 1 + 1, line
    # one STATUSTEXT per offending source, as the ground station recorded them
    from sitl_iasmc.link.mavlink import mavutil

    log = mavutil.mavlink_connection(str(tlog), dialect="common")
    texts = []
    while (m := log.recv_match(type="STATUSTEXT")) is not None:
        if m.get_srcComponent() == 1 and m.text.startswith("Signing:"):
            texts.append(m.text)
    assert sorted(texts) == ["Signing: rejected unsigned msg from 1:191", "Signing: rejected wrong-key msg from 7:7"], (
        texts
    )
    # the key is nowhere it should not be
    for path in (tlog, tmp_path / "vehicle.log", tmp_path / "gcs.log"):
        data = path.read_bytes()
        assert not any(form in data for form in _key_forms(k)), path


def test_the_controller_refuses_forged_and_replayed_parameter_sets(tmp_path):
    key = tmp_path / "key.bin"
    k = write_key(key)
    gcs = Peer(sysid=255, compid=190, signing_key=k)  # the controller's ground station, signed
    with open(tmp_path / "controller.log", "w") as clog, processes() as spawn:
        ctl = spawn(
            "controller",
            "--signing-key",
            str(key),
            "--connect",
            f"udpin:127.0.0.1:{free_udp_port()}",
            "--gcs",
            f"udpout:127.0.0.1:{gcs.port}",
            log=clog,
        )
        gcs.wait_for(lambda m: m.get_type() == "HEARTBEAT" and m.get_srcComponent() == 191, 20)
        target = (1, 191)
        signed = Forge(255, 190, k, link_id=8)
        first = signed.frame(_param_set(b"SM_GAM_P", 4.5, target))
        gcs.ep.write(first)
        assert _read_param(gcs, "SM_GAM_P", target) == 4.5
        gcs.ep.send(_param_set(b"SM_GAM_P", 5.5, target))
        assert _read_param(gcs, "SM_GAM_P", target) == 5.5
        gcs.ep.write(first)  # replayed
        gcs.ep.write(Forge(255, 190).frame(_param_set(b"SM_GAM_P", 6.5, target)))  # unsigned
        gcs.ep.write(Forge(9, 9, os.urandom(32)).frame(_param_set(b"SM_GAM_P", 7.5, target)))  # wrong key
        gcs.pump(1.5)
        assert _read_param(gcs, "SM_GAM_P", target) == 5.5
        texts = sorted(m.text for m in gcs.of("STATUSTEXT") if m.text.startswith("Signing:"))
        assert texts == ["Signing: rejected replayed msg from 255:190", "Signing: rejected wrong-key msg from 9:9"], (
            texts
        )
        ctl.terminate()
        ctl.wait(15)
    text = (tmp_path / "controller.log").read_text()
    assert "255:190 replayed 1, unsigned 1" in text and "9:9 wrong-key 1" in text
    assert not any(form.decode() in text for form in _key_forms(k)[1:])


def test_a_peer_started_a_minute_after_the_vehicle_still_flies_signed(tmp_path):
    """pymavlink's signing clock advances one unit per message: without the catch-up to the wall clock
    (link/signing.py) a long-running peer falls behind and one started later rejects it as a replay.

    The vehicle starts with its signing clock 61 s behind the wall clock ($SITL_IASMC_SIGNING_LAG_S), the
    state a minute of pymavlink's own clock leaves it in, instead of the test waiting a minute: the same
    process, the same bytes on the wire, the controller started after it. (Without the catch-up every one
    of its messages is rejected and the flight never starts; tests/sitl_iasmc/test_signing_clock.py shows
    that on an injected wall clock.)"""
    key = tmp_path / "key.bin"
    write_key(key)
    port = free_udp_port()
    out = tmp_path / "flight"
    lagging = dict(os.environ, SITL_IASMC_SIGNING_LAG_S="61")
    with open(tmp_path / "vehicle.log", "w") as vlog, processes() as spawn:
        veh = spawn(
            "vehicle",
            "--signing-key",
            str(key),
            "--set",
            "scenario.duration_s=2",
            "--offboard",
            f"udpout:127.0.0.1:{port}",
            "--gcs",
            "none",
            "--out",
            str(out),
            log=vlog,
            env=lagging,
        )
        wait_for_line(tmp_path / "vehicle.log", "vehicle up")
        assert veh.poll() is None
        spawn(
            "controller",
            "--signing-key",
            str(key),
            "--connect",
            f"udpin:127.0.0.1:{port}",
            "--gcs",
            "none",
            "--out",
            str(out),
        )
        assert veh.wait(60) == 0
    run = json.loads((out / "metrics.json").read_text())["runs"][0]
    assert run["timing"]["steps"] == 400 and run["link"]["vehicle"]["signing_rejected"] == 0
