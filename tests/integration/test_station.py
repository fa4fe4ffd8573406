"""The ground station as a real process: tlog format, SIGKILL safety, report from the tlog alone."""

import json
import math
import signal
import struct
import subprocess
import sys
import time

import pytest

from sitl_iasmc.link.mavlink import MAV, mavutil
from sitl_iasmc.orchestra import free_udp_port
from tests.integration.peers import processes, wait_for_line

pytestmark = pytest.mark.timeout(240)


def cli(*args, timeout=240):
    return subprocess.run([sys.executable, "-m", "sitl_iasmc", *args], capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="module")
def flight(tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    proc = cli("run", "--out", str(out), "--no-figures")
    assert proc.returncode == 0, proc.stderr + proc.stdout
    return out


def _close(a, b, path=""):
    if isinstance(a, dict):
        for k in a:
            _close(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, list):
        for i, (x, y) in enumerate(zip(a, b)):
            _close(x, y, f"{path}[{i}]")
    elif isinstance(a, float):
        assert math.isclose(a, b, rel_tol=1e-4, abs_tol=1e-6), (path, a, b)
    else:
        assert a == b, (path, a, b)


def test_report_from_the_tlog_alone_equals_the_live_metrics(flight, tmp_path):
    tlog = flight / "flights" / "iasmc_seed1" / "flight.tlog"
    proc = cli("report", str(tlog), "--out", str(tmp_path))
    assert proc.returncode == 0, proc.stderr
    live = json.loads((flight / "metrics.json").read_text())["runs"][0]
    rebuilt = json.loads((tmp_path / "metrics.json").read_text())["runs"][0]
    assert rebuilt["scenario"] == "paper-attitude" and rebuilt["controller"] == "iasmc" and rebuilt["seed"] == 1
    for group in ("angles", "rates", "torque", "sliding", "gains", "ekf", "gyro_only"):
        _close(live[group], rebuilt[group], group)
    assert len(list(tmp_path.glob("fig*.png"))) == 9
    # the vehicle heartbeats on every mode change: even a lockstep flight shorter than a wall-clock
    # second shows the ground station OFFBOARD and armed
    log = mavutil.mavlink_connection(str(tlog), dialect="common")
    offboard = False
    while (m := log.recv_match(type="HEARTBEAT")) is not None:
        if (
            m.get_srcComponent() == 1
            and (m.custom_mode >> 16) & 0xFF == 6
            and m.base_mode & MAV.MAV_MODE_FLAG_SAFETY_ARMED
        ):
            offboard = True
    assert offboard


def test_our_tlog_is_the_standard_format_and_pymavlink_reads_it(flight):
    tlog = flight / "flights" / "iasmc_seed1" / "flight.tlog"
    raw = tlog.read_bytes()
    (first_usec,) = struct.unpack(">Q", raw[:8])
    assert abs(first_usec / 1e6 - time.time()) < 3600  # unix microseconds
    assert raw[8] == 0xFD  # a MAVLink 2 frame follows
    dump = subprocess.run(
        [sys.executable, "-m", "pymavlink.tools.mavlogdump", str(tlog)], capture_output=True, text=True, timeout=120
    )
    if dump.returncode != 0:  # older layouts ship it only as a script
        dump = subprocess.run(
            [sys.executable.replace("python", "mavlogdump.py"), str(tlog)], capture_output=True, text=True, timeout=120
        )
    assert dump.returncode == 0, dump.stderr
    lines = dump.stdout.splitlines()
    kinds = {line.split()[2] for line in lines if len(line.split()) > 2}
    assert {"HEARTBEAT", "HIL_STATE_QUATERNION", "DEBUG_FLOAT_ARRAY", "ATTITUDE_TARGET", "STATUSTEXT"} <= kinds
    assert sum("HIL_STATE_QUATERNION" in line for line in lines) >= 2400  # every lockstep step


@pytest.mark.serial
def test_a_sigkilled_ground_station_leaves_a_tlog_readable_to_its_last_record(tmp_path):
    port = free_udp_port()
    tlog = tmp_path / "cut.tlog"
    with processes() as spawn:
        gcs = spawn("gcs", "--listen", f"udpin:127.0.0.1:{port}", "--headless", "--tlog", str(tlog))
        veh = spawn(
            "vehicle",
            "--duration",
            "0",
            "--offboard",
            f"udpout:127.0.0.1:{free_udp_port()}",
            "--gcs",
            f"udpout:127.0.0.1:{port}",
        )
        deadline = time.time() + 30
        # a held vehicle sends ~130 bytes/s to its ground station: 500 bytes is several flushes on disk
        while time.time() < deadline and (not tlog.exists() or tlog.stat().st_size < 500):
            time.sleep(0.1)
        gcs.send_signal(signal.SIGKILL)
        gcs.wait(5)
        killed_size = tlog.stat().st_size
        del veh
    assert killed_size > 0
    log = mavutil.mavlink_connection(str(tlog), dialect="common")
    n = 0
    while log.recv_match() is not None:
        n += 1
    assert n >= 3  # heartbeats and SYS_STATUS of the held vehicle, each a whole record


def test_headless_gcs_tracks_sources_heartbeats_and_stops_after_its_duration(tmp_path):
    port = free_udp_port()
    with processes() as spawn:
        peer_port = free_udp_port()
        log = open(tmp_path / "gcs.log", "w")
        gcs = spawn("gcs", "--listen", f"udpin:127.0.0.1:{port}", "--headless", "--duration", "4", log=log)
        spawn(
            "vehicle",
            "--duration",
            "0",
            "--offboard",
            f"udpout:127.0.0.1:{peer_port}",
            "--gcs",
            f"udpout:127.0.0.1:{port}",
        )
        assert gcs.wait(30) == 0
    text = (tmp_path / "gcs.log").read_text()
    assert "new source: system 1 component 1" in text
    assert "vehicle[1:1]" in text and "MANUAL" in text


@pytest.mark.serial
def test_the_tlog_reaches_the_disk_within_100_ms_when_traffic_stops(tmp_path):
    from sitl_iasmc.link.endpoint import Endpoint

    port = free_udp_port()
    tlog = tmp_path / "idle.tlog"
    log = tmp_path / "gcs.log"
    with open(log, "w") as out, processes() as spawn:
        gcs = spawn("gcs", "--listen", f"udpin:127.0.0.1:{port}", "--headless", "--tlog", str(tlog), log=out)
        wait_for_line(log, "ground station listening")
        ep = Endpoint(f"udpout:127.0.0.1:{port}", 1, 1)
        ep.send(MAV.MAVLink_heartbeat_message(2, 12, 0, 0, 3, 3))  # one message, then silence
        time.sleep(0.15)
        size = tlog.stat().st_size
        gcs.send_signal(signal.SIGKILL)
    assert size >= 8 + 21  # timestamp + a whole HEARTBEAT frame, on disk before the kill
