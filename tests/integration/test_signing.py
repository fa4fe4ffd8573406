"""MAVLink 2 signing on the bridge: signed flights fly; unsigned and wrong-key traffic is refused."""

import json
import os
import subprocess
import sys

import pytest

from sitl_iasmc.link.mavlink import MAV
from sitl_iasmc.link.signing import signing_now, write_key
from tests.integration.peers import Peer, processes

pytestmark = pytest.mark.timeout(240)


def cli(*args, timeout=240):
    return subprocess.run([sys.executable, "-m", "sitl_iasmc", *args], capture_output=True, text=True, timeout=timeout)


def test_a_signed_lockstep_flight_equals_the_unsigned_sim(tmp_path):
    key = tmp_path / "key.bin"
    write_key(key)
    proc = cli("run", "--signing-key", str(key), "--set", "scenario.duration_s=3", "--out", str(tmp_path / "run"), "--no-figures")
    assert proc.returncode == 0, proc.stderr + proc.stdout
    assert cli("sim", "--set", "scenario.duration_s=3", "--out", str(tmp_path / "sim"), "--no-figures").returncode == 0
    net = json.loads((tmp_path / "run" / "metrics.json").read_text())["runs"][0]
    ref = json.loads((tmp_path / "sim" / "metrics.json").read_text())["runs"][0]
    assert net["angles"] == ref["angles"] and net["ekf"] == ref["ekf"]
    assert net["link"]["rejected_messages"] == 0
    assert net["link"]["retransmits"] == 0  # every signed answer accepted at the first try (no replays)
    for log in (tmp_path / "run" / "flights").glob("*/*.log"):
        assert key.read_bytes().hex() not in log.read_text()


def test_unsigned_and_wrong_key_commands_are_refused(tmp_path):
    key = tmp_path / "key.bin"
    write_key(key)
    peer = Peer(sysid=1, compid=191)  # unsigned: it still reads the vehicle's signed messages
    other = tmp_path / "other.bin"
    with processes() as spawn:
        spawn("vehicle", "--duration", "0", "--signing-key", str(key), "--offboard", f"udpout:127.0.0.1:{peer.port}", "--gcs", "none")
        _, hb = peer.wait_for(lambda m: m.get_type() == "HEARTBEAT", 20)
        arm = MAV.MAVLink_command_long_message(1, 1, MAV.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
        peer.ep.send(arm)  # unsigned
        wrong = MAV.MAVLink(None, srcSystem=1, srcComponent=191)  # signed, but with another key
        wrong.signing.secret_key, wrong.signing.sign_outgoing, wrong.signing.link_id = write_key(other), True, 9
        wrong.signing.timestamp = signing_now()
        peer.ep.write(arm.pack(wrong))
        peer.pump(1.5)
        assert not peer.of("COMMAND_ACK")  # neither was answered ...
        statuses = peer.of("SYS_STATUS")
        assert statuses and statuses[-1].errors_comm >= 2  # ... both were counted
        assert not any(m.base_mode & MAV.MAV_MODE_FLAG_SAFETY_ARMED for m in peer.of("HEARTBEAT"))


@pytest.mark.parametrize("content, mode, words", [
    (os.urandom(16), 0o600, "exactly 32 bytes (it holds 16)"),
    (os.urandom(32), 0o644, "readable by others"),
])  # fmt: skip
def test_a_bad_key_file_is_refused_with_a_clear_error(tmp_path, content, mode, words):
    key = tmp_path / "key.bin"
    key.write_bytes(content)
    key.chmod(mode)
    for command in ("vehicle", "controller", "run"):
        proc = cli(command, "--signing-key", str(key), timeout=60)
        assert proc.returncode == 2, (command, proc.stderr)
        assert words in proc.stderr and content.hex() not in proc.stderr
