"""The benchmark's floor: a raw pymavlink round trip between two processes over loopback, HIGHRES_IMU
out, parsed, a SET_ACTUATOR_CONTROL_TARGET back, parsed; no estimation, no control, no physics. It lives
in link/ because it speaks raw MAVLink messages on purpose (`sitl-iasmc bench link` calls it).
"""

from __future__ import annotations

import socket
import subprocess
import sys
import time
from typing import Any

ECHO_CODE = """
import sys
from sitl_iasmc.link import codec
from sitl_iasmc.link.endpoint import Endpoint
from sitl_iasmc.samples import ActuatorCommand
ep = Endpoint(sys.argv[1], 1, 191)
while True:
    for m in ep.receive(1.0):
        if m.get_type() == "HIGHRES_IMU":
            if m.time_usec == 0:
                sys.exit(0)
            ep.send(codec.command_to_msg(ActuatorCommand(m.time_usec, (0.3, 0.3, 0.3, 0.3)), 1, 1))
"""


def _port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def floor(round_trips: int = 5000) -> dict[str, Any]:
    from sitl_iasmc.link import codec
    from sitl_iasmc.link.endpoint import Endpoint
    from sitl_iasmc.samples import ImuSample

    port = _port()
    echo = subprocess.Popen([sys.executable, "-c", ECHO_CODE, f"udpin:127.0.0.1:{port}"])
    try:
        ep = Endpoint(f"udpout:127.0.0.1:{port}", 1, 1)
        sample = ImuSample(1, (0.01, 0.02, 0.03), (0.0, 0.0, -9.81), (0.2, 0.0, 0.4))
        # wait for the echo process to be up
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            ep.send(codec.imu_to_msg(sample))
            if any(m.get_type() == "SET_ACTUATOR_CONTROL_TARGET" for m in ep.receive(0.1)):
                break
        start = time.perf_counter()
        done = 0
        for k in range(1, round_trips + 1):
            ep.send(codec.imu_to_msg(ImuSample(k * 5000, sample.gyro_rad_s, sample.accel_m_s2, sample.mag_gauss)))
            while True:
                msgs = ep.receive(0.5)
                if not msgs:
                    break  # lost: go on (loopback does not lose in practice)
                if any(m.get_type() == "SET_ACTUATOR_CONTROL_TARGET" and m.time_usec == k * 5000 for m in msgs):
                    done += 1
                    break
        wall = time.perf_counter() - start
        ep.send(codec.imu_to_msg(ImuSample(0, sample.gyro_rad_s, sample.accel_m_s2, sample.mag_gauss)))
    finally:
        try:
            echo.wait(5)
        except subprocess.TimeoutExpired:
            echo.kill()
    return {"round_trips": done, "wall_s": wall, "steps_per_s": done / wall}
