"""MAVProxy 1.8.75, headless, as a user would put it between our processes: router, GCS, tuner."""

import json
import math
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from sitl_iasmc.orchestra import free_udp_port
from sitl_iasmc.procutil import die_with_parent
from sitl_iasmc.runtime import SIM_COMPLETE
from tests.integration.peers import interruptible, processes, wait_udp_bound

pytestmark = pytest.mark.timeout(300)

MAVPROXY = shutil.which("mavproxy.py", path=str(Path(sys.executable).parent))


def cli(*args, timeout=240):
    return subprocess.run([sys.executable, "-m", "sitl_iasmc", *args], capture_output=True, text=True, timeout=timeout)


def mavproxy(master: str, *args: str, log=None, stdin=None) -> subprocess.Popen:
    assert MAVPROXY, "mavproxy.py is not installed in this environment (make venv installs it)"
    return subprocess.Popen(
        [sys.executable, MAVPROXY, f"--master={master}", *args],
        env={**os.environ, "PYTHONUNBUFFERED": "1"},  # its console lines reach the log as printed
        stdout=log or subprocess.DEVNULL,
        stderr=subprocess.STDOUT,
        stdin=stdin or subprocess.DEVNULL,
        start_new_session=True,
        preexec_fn=lambda: (die_with_parent(), interruptible()),  # stop() sends SIGINT
    )


def until(done, what: str, timeout: float = 30.0) -> None:
    """Wait for done() (MAVProxy's output or our log saying so), or fail naming what did not happen."""
    deadline = time.monotonic() + timeout
    while not done():
        assert time.monotonic() < deadline, f"{what}: not done within {timeout} s"
        time.sleep(0.1)


def stop(p: subprocess.Popen) -> None:
    if p.poll() is None:
        p.send_signal(signal.SIGINT)
        try:
            p.wait(10)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


def _flight_logged(path: Path, timeout: float = 20.0) -> None:
    """Wait until the tlog holds the flight's end (the vehicle's SIM COMPLETE) and then grows by no more
    than MAVProxy's own heartbeats for 0.5 s (what the controller said last may come just after). With
    flushlogs each message is written as it comes, MAVProxy's once-a-second heartbeat too (29 B), so the
    file never stays still: waiting for 1 s of no growth took the whole timeout (measured, 18 s)."""
    end, mark = time.monotonic() + timeout, None
    while time.monotonic() < end:
        data = path.read_bytes() if path.exists() else b""
        if mark is None and SIM_COMPLETE.encode() in data:
            mark = (len(data), time.monotonic())
        elif mark is not None and time.monotonic() - mark[1] >= 0.5:
            if len(data) - mark[0] < 100:
                return
            mark = (len(data), time.monotonic())
        time.sleep(0.1)
    raise AssertionError(f"{path}: no {SIM_COMPLETE} and then quiet within {timeout} s")


def test_mavproxy_routes_a_full_lockstep_flight_identical_to_the_sim(tmp_path):
    a, b = free_udp_port(), free_udp_port()
    router = mavproxy(
        f"udpin:127.0.0.1:{a}",
        f"--out=udpout:127.0.0.1:{b}",
        "--daemon",
        "--non-interactive",
        f"--state-basedir={tmp_path}",
        log=open(tmp_path / "mavproxy.log", "w"),
    )
    try:
        with processes() as spawn:
            ctl = spawn("controller", "--connect", f"udpin:127.0.0.1:{b}", "--gcs", "none", "--out", str(tmp_path))
            time.sleep(2.0)
            veh = spawn("vehicle", "--offboard", f"udpout:127.0.0.1:{a}", "--gcs", "none", "--out", str(tmp_path))
            assert veh.wait(240) == 0
            ctl.wait(20)
    finally:
        stop(router)
    assert "Detected vehicle 1:1" in (tmp_path / "mavproxy.log").read_text()
    ref = cli("sim", "--out", str(tmp_path / "sim"), "--no-figures")
    assert ref.returncode == 0
    from sitl_iasmc.orchestra import merged_metrics
    from sitl_iasmc.params import load_params

    run, _ = merged_metrics(tmp_path, load_params(), "iasmc", 1, "lockstep")
    sim = json.loads((tmp_path / "sim" / "metrics.json").read_text())["runs"][0]
    for group in ("angles", "rates", "torque", "sliding", "gains", "ekf", "gyro_only"):
        assert run[group] == sim[group], group


@pytest.mark.alone  # beside another real-time flight MAVProxy lost 3 of 800 steps' messages (measured)
def test_report_reads_a_tlog_that_mavproxy_recorded(tmp_path):
    """In real time (MAVProxy, a Python GCS, drops messages at lockstep's ~10,000 messages/s)."""
    gcs_port, port = free_udp_port(), free_udp_port()
    tlog = tmp_path / "mavproxy.tlog"
    gcs = mavproxy(
        f"udpin:127.0.0.1:{gcs_port}",
        "--daemon",
        "--non-interactive",
        f"--logfile={tlog}",
        f"--state-basedir={tmp_path}",
        # each write flushed: its log thread otherwise keeps the tlog's last few KB in the file's buffer,
        # and a tlog stopped then lacked the flight's last steps and its SIM COMPLETE (CI, 2026-12-25)
        "--cmd=set flushlogs True",
        log=open(tmp_path / "mavproxy.log", "w"),
    )
    try:
        wait_udp_bound(gcs_port, gcs)  # (what comes before MAVProxy reads its socket waits in it)
        with processes() as spawn:
            ctl = spawn(
                "controller",
                "--connect",
                f"udpin:127.0.0.1:{port}",
                "--gcs",
                f"udpout:127.0.0.1:{gcs_port}",
                "--set",
                "scenario.duration_s=4",
                "--out",
                str(tmp_path),
            )
            veh = spawn(
                "vehicle",
                "--realtime",
                "--offboard",
                f"udpout:127.0.0.1:{port}",
                "--gcs",
                f"udpout:127.0.0.1:{gcs_port}",
                "--set",
                "scenario.duration_s=4",
                "--out",
                str(tmp_path),
            )
            assert veh.wait(120) == 0
            ctl.wait(20)
        _flight_logged(tlog)  # MAVProxy may still be writing what it has received
    finally:
        stop(gcs)
    assert tlog.stat().st_size > 10_000
    proc = cli("report", str(tlog), "--out", str(tmp_path / "rep"), "--no-figures")
    assert proc.returncode == 0, proc.stderr
    from sitl_iasmc.orchestra import merged_metrics
    from sitl_iasmc.params import load_params

    live, _ = merged_metrics(tmp_path, load_params(overrides=["scenario.duration_s=4"]), "iasmc", 1, "realtime")
    rebuilt = json.loads((tmp_path / "rep" / "metrics.json").read_text())["runs"][0]
    assert rebuilt["duration_s"] == live["duration_s"], proc.stdout + proc.stderr  # every step reached the tlog
    for a, b in zip(
        live["angles"]["rmse_deg"] + live["ekf"]["rmse_deg"], rebuilt["angles"]["rmse_deg"] + rebuilt["ekf"]["rmse_deg"]
    ):
        assert math.isclose(a, b, rel_tol=1e-4)


@pytest.mark.alone  # MAVProxy's param fetch against its 30 s limit: timed out once beside the other worker
def test_mavproxy_lists_and_sets_the_controllers_parameters(tmp_path):
    gcs_port, port = free_udp_port(), free_udp_port()
    with processes() as spawn:
        log = open(tmp_path / "controller.log", "w")
        spawn("controller", "--connect", f"udpin:127.0.0.1:{port}", "--gcs", f"udpout:127.0.0.1:{gcs_port}", log=log)
        spawn(
            "vehicle",
            "--realtime",  # lockstep until stopped would fly both cores flat out, beside the other tests
            "--duration",
            "0",
            "--offboard",
            f"udpout:127.0.0.1:{port}",
            "--gcs",
            f"udpout:127.0.0.1:{gcs_port}",
        )
        out = open(tmp_path / "mavproxy.log", "w")
        mp = mavproxy(
            f"udpin:127.0.0.1:{gcs_port}",
            "--target-system=1",
            "--target-component=191",
            f"--state-basedir={tmp_path}",
            log=out,
            stdin=subprocess.PIPE,
        )
        mp_log = tmp_path / "mavproxy.log"
        received = lambda: mp_log.read_text().count("Received 25 parameters")  # noqa: E731

        def command(line: str, done, what: str) -> None:
            mp.stdin.write((line + "\n").encode())
            mp.stdin.flush()
            until(done, what)

        try:
            # MAVProxy tries MAVFTP first; our NAK (link/ftp.py) makes it fall back to the parameter protocol,
            # and it fetches every parameter by itself once it has seen the component
            until(lambda: received() >= 1, "MAVProxy's own parameter fetch")
            command("param fetch", lambda: received() >= 2, "param fetch")
            command("param show SM_GAM_P", lambda: "SM_GAM_P         4.0" in mp_log.read_text(), "param show")
            command(
                "param set SM_GAM_P 5.5",
                lambda: "parameter SM_GAM_P = 5.5" in (tmp_path / "controller.log").read_text(),
                "param set",
            )
        finally:
            stop(mp)
    controller_log = (tmp_path / "controller.log").read_text()
    assert "parameter SM_GAM_P = 5.5" in controller_log, (tmp_path / "mavproxy.log").read_text()[-2000:]
    assert "SM_GAM_P" in (tmp_path / "mavproxy.log").read_text()
