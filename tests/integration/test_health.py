"""The health port and `sitl-iasmc probe`: what the Docker HEALTHCHECK runs (docker/Dockerfile)."""

from __future__ import annotations

import os
import subprocess
import sys
import time

import pytest

from sitl_iasmc.orchestra import free_udp_port

from .peers import processes


def _probe(port: int, timeout_s: float = 3.0) -> subprocess.CompletedProcess:
    return subprocess.run(
        [
            sys.executable,
            "-m",
            "sitl_iasmc",
            "probe",
            "--connect",
            f"udpout:127.0.0.1:{port}",
            "--timeout",
            str(timeout_s),
        ],
        capture_output=True,
        text=True,
        timeout=30,
    )


def _until_healthy(port: int, timeout_s: float = 20.0) -> subprocess.CompletedProcess:
    end = time.monotonic() + timeout_s
    while True:
        r = _probe(port, 1.0)
        if r.returncode == 0 or time.monotonic() > end:
            return r


@pytest.mark.serial
def test_each_process_answers_the_probe_and_a_dead_one_does_not(tmp_path):
    ctl_port, gcs_port = free_udp_port(), free_udp_port()
    health = {name: free_udp_port() for name in ("vehicle", "controller", "gcs")}
    with processes() as spawn:
        gcs = spawn(
            "gcs",
            "--listen",
            f"udpin:127.0.0.1:{gcs_port}",
            "--headless",
            "--health",
            f"udpin:127.0.0.1:{health['gcs']}",
        )
        ctl = spawn(
            "controller",
            "--connect",
            f"udpin:127.0.0.1:{ctl_port}",
            "--gcs",
            f"udpout:127.0.0.1:{gcs_port}",
            "--health",
            f"udpin:127.0.0.1:{health['controller']}",
        )
        veh = spawn(
            "vehicle",
            "--offboard",
            f"udpout:127.0.0.1:{ctl_port}",
            "--gcs",
            f"udpout:127.0.0.1:{gcs_port}",
            "--realtime",  # lockstep until stopped would fly both cores flat out, beside the other tests
            "--duration",
            "0",
            "--health",
            f"udpin:127.0.0.1:{health['vehicle']}",
        )
        for name, words in (
            ("vehicle", "vehicle 1:1"),
            ("controller", "controller 1:191"),
            ("gcs", "ground station 255:190"),
        ):
            r = _until_healthy(health[name])
            assert r.returncode == 0, (name, r.stderr)
            assert words in r.stdout
        # once the controller has armed the vehicle in OFFBOARD, the vehicle's answer says so
        end = time.monotonic() + 20
        while "armed" not in (r := _probe(health["vehicle"])).stdout and time.monotonic() < end:
            time.sleep(0.2)
        assert "state ACTIVE, armed" in r.stdout
        ctl.kill()
        ctl.wait()
        r = _probe(health["controller"], 1.0)
        assert r.returncode == 1 and "no heartbeat" in r.stderr
        # the vehicle, its controller gone, is in failsafe: CRITICAL, unhealthy
        end = time.monotonic() + 10
        while (r := _probe(health["vehicle"], 1.0)).returncode == 0 and time.monotonic() < end:
            time.sleep(0.2)
        assert r.returncode == 1 and "state CRITICAL" in r.stderr
        assert veh.poll() is None and gcs.poll() is None


def test_the_health_port_defaults_to_the_environment(tmp_path):
    port = free_udp_port()
    env = dict(os.environ, SITL_IASMC_HEALTH=f"udpin:127.0.0.1:{port}")
    p = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "sitl_iasmc",
            "gcs",
            "--listen",
            f"udpin:127.0.0.1:{free_udp_port()}",
            "--headless",
            "--duration",
            "20",
        ],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        r = _until_healthy(port)
        assert r.returncode == 0 and "ground station" in r.stdout
    finally:
        p.terminate()
        p.wait(10)
