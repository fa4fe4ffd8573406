"""MAVSDK 4.x (the native-library Python API) as a ground station connecting to our vehicle."""

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from sitl_iasmc.orchestra import free_udp_port
from tests.integration.peers import processes

pytestmark = pytest.mark.timeout(120)


@pytest.mark.serial
def test_mavsdk_finds_the_autopilot_and_reads_attitude_and_flight_mode():
    pytest.importorskip("mavsdk")
    gcs, port = free_udp_port(), free_udp_port()
    with processes() as spawn:
        sdk = subprocess.Popen(
            [sys.executable, str(Path(__file__).with_name("mavsdk_gcs.py")), str(gcs)],
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
        )
        try:
            spawn(
                "vehicle",
                "--realtime",
                "--duration",
                "0",
                "--offboard",
                f"udpout:127.0.0.1:{port}",
                "--gcs",
                f"udpout:127.0.0.1:{gcs}",
            )
            seen = []
            for line in sdk.stdout:
                seen.append(line.rstrip())
                if line.startswith("manual"):  # MAVSDK saw it disarmed in MANUAL: now give it a controller
                    spawn("controller", "--connect", f"udpin:127.0.0.1:{port}", "--gcs", "none")
            assert sdk.wait(30) == 0, "\n".join(seen)
        finally:
            if sdk.poll() is None:
                sdk.kill()
                sdk.wait()
    stages = {line.split(" ", 1)[0]: line.split(" ", 1)[-1] for line in seen if not line.startswith("[")}
    autopilot = json.loads(stages["autopilot"])
    assert autopilot["sysid"] == 1 and 1 in autopilot["comps"], seen
    assert "manual" in stages, seen
    e = json.loads(stages["offboard"])
    assert all(math.isfinite(v) for v in e.values())
    assert abs(e["roll"]) < 20 and abs(e["pitch"]) < 20 and abs(e["yaw"]) > 0.5, e  # the paper's trajectory
