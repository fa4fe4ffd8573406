"""tshark decodes our ports with the dissector `make dissector` generates (pymavlink's mavgen WLua)."""

import os
import shutil
import signal
import subprocess
import time
from pathlib import Path

import pytest

from sitl_iasmc.orchestra import free_udp_port
from tests.integration.peers import interruptible, processes

ROOT = Path(__file__).resolve().parents[2]
DISSECTOR = ROOT / "out" / "wireshark" / "mavlink_2_common.lua"
pytestmark = pytest.mark.timeout(180)


def test_tshark_decodes_the_bridge_traffic():
    if shutil.which("tshark") is None:
        if os.environ.get("CI"):
            pytest.fail("tshark is missing: .ci/run installs it (apt-get install tshark)")
        pytest.skip("tshark is not installed here (apt-get install tshark)")
    if not DISSECTOR.exists():
        subprocess.run(["make", "dissector"], cwd=ROOT, check=True, capture_output=True, timeout=120)
    port = free_udp_port()
    cap = subprocess.Popen(
        [
            "tshark",
            "-i",
            "lo",
            "-f",
            f"udp port {port}",
            "-a",
            "duration:120",  # a bound; it is stopped once the flight is over
            "-X",
            f"lua_script:{DISSECTOR}",
            "-d",
            f"udp.port=={port},mavlink_proto",
            "-T",
            "fields",
            "-e",
            "mavlink_proto.msgid",
            "-e",
            "mavlink_proto.sysid",
            "-e",
            "mavlink_proto.compid",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=interruptible,  # stopped with SIGINT
    )
    told = []  # tshark must be capturing before the flight starts: it says so on stderr
    for line in cap.stderr:
        told.append(line)
        if "Capturing on" in line:
            break
    assert "Capturing on" in told[-1], "".join(told)
    with processes() as spawn:
        ctl = spawn(
            "controller", "--connect", f"udpin:127.0.0.1:{port}", "--gcs", "none", "--set", "scenario.duration_s=2"
        )
        veh = spawn(
            "vehicle", "--offboard", f"udpout:127.0.0.1:{port}", "--gcs", "none", "--set", "scenario.duration_s=2"
        )
        assert veh.wait(60) == 0
        ctl.wait(20)
    time.sleep(0.5)  # the last datagrams through the capture
    cap.send_signal(signal.SIGINT)  # tshark prints what it has and exits
    out, err = cap.communicate(timeout=60)
    err = "".join(told) + err
    # one row per datagram; a datagram with several frames lists their fields comma-separated
    rows = [line.split("\t") for line in out.splitlines() if line.strip()]
    frames = [
        (int(m), int(s), int(c))
        for r in rows
        if len(r) >= 3 and r[0]
        for m, s, c in zip(r[0].split(","), r[1].split(","), r[2].split(","))
    ]
    msgids = [m for m, _, _ in frames]
    assert msgids.count(105) >= 400, err[-500:]  # HIGHRES_IMU from the vehicle, every step
    assert msgids.count(139) >= 400  # SET_ACTUATOR_CONTROL_TARGET from the controller
    assert msgids.count(30) >= 100  # ATTITUDE at 50 Hz, in the IMU's datagram
    assert (1, 191) in {(s, c) for _, s, c in frames} and (1, 1) in {(s, c) for _, s, c in frames}
