"""The parameter protocol against the real processes, driven by our `param` client."""

import json
import signal
import subprocess
import sys
import time

import pytest

from sitl_iasmc.link.mavlink import MAV
from sitl_iasmc.orchestra import free_udp_port
from tests.integration.peers import Peer, processes, wait_for_line

pytestmark = pytest.mark.timeout(240)


def param(port, *args):
    return subprocess.run(
        [sys.executable, "-m", "sitl_iasmc", "param", "--connect", f"udpin:127.0.0.1:{port}", *args],
        capture_output=True,
        text=True,
        timeout=60,
    )


def test_list_get_set_and_refuse_across_both_components(tmp_path):
    port, gcs = free_udp_port(), free_udp_port()
    ctl_log, veh_log = tmp_path / "controller.log", tmp_path / "vehicle.log"
    with open(ctl_log, "w") as clog, open(veh_log, "w") as vlog, processes() as spawn:
        spawn("controller", "--connect", f"udpin:127.0.0.1:{port}", "--gcs", f"udpout:127.0.0.1:{gcs}", log=clog)
        spawn(
            "vehicle",
            "--realtime",  # lockstep until stopped would fly both cores flat out, beside the other tests
            "--duration",
            "0",
            "--offboard",
            f"udpout:127.0.0.1:{port}",
            "--gcs",
            f"udpout:127.0.0.1:{gcs}",
            log=vlog,
        )
        wait_for_line(ctl_log, "listening on")  # both up and heartbeating
        wait_for_line(veh_log, "vehicle up")
        listed = param(gcs, "list")
        assert listed.returncode == 0, listed.stderr
        rows = [line.split() for line in listed.stdout.splitlines()]
        names = {(r[0], r[1]): float(r[2]) for r in rows}
        assert names[("1:191", "SM_GAM_P")] == 4.0 and names[("1:191", "SM_KMAX_R")] == 3.0
        assert names[("1:191", "OL_KP_Y")] == 8.0 and names[("1:191", "CTL_TAU_Y")] == pytest.approx(0.4)
        assert names[("1:1", "COM_OF_LOSS_T")] == 1.0
        assert all(len(n) <= 16 for _, n in names)
        ok = param(gcs, "set", "SM_GAM_P", "5.5")
        assert ok.returncode == 0 and "5.5" in ok.stdout
        assert "5.5" in param(gcs, "get", "SM_GAM_P").stdout
        bad = param(gcs, "set", "SM_GAM_P", "-3")
        assert bad.returncode == 1 and "refused: range 0..1000" in bad.stderr and bad.stderr.count("refused") == 1
        assert "5.5" in bad.stdout  # answered with the unchanged value
        assert param(gcs, "get", "NO_SUCH_PARAM").returncode == 1
        typo = param(gcs, "set", "SM_GAMMA_P", "1")
        assert (
            typo.returncode == 1 and "no component has a parameter 'SM_GAMMA_P'; close: SM_GAM_P (1:191)" in typo.stderr
        )
        elsewhere = param(gcs, "--target", "1:1", "get", "SM_GAM_P")  # not the autopilot's
        assert elsewhere.returncode == 1
        assert "1:1 has no parameter 'SM_GAM_P'; 1:191 has it (--target 1:191)" in elsewhere.stderr
        only = param(gcs, "--target", "1:191", "list")
        assert only.returncode == 0 and "SM_GAM_P" in only.stdout and "COM_OF_LOSS_T" not in only.stdout
        assert "COM_OF_LOSS_T" in param(gcs, "--target", "1:1", "get", "COM_OF_LOSS_T").stdout
        nobody = param(gcs, "--target", "2:1", "list")
        assert nobody.returncode == 1 and "no heartbeat from 2:1" in nobody.stderr


@pytest.mark.serial
def test_a_parameter_set_applies_live():
    """COM_OF_LOSS_T set to 0.3 s mid-flight: a killed controller now engages the failsafe in ~0.3 s."""
    port, gcs = free_udp_port(), Peer()
    with processes() as spawn:
        ctl = spawn("controller", "--connect", f"udpin:127.0.0.1:{port}", "--gcs", "none")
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
        gcs.ep.send(MAV.MAVLink_param_set_message(1, 1, b"COM_OF_LOSS_T", 0.3, MAV.MAV_PARAM_TYPE_REAL32))
        _, value = gcs.wait_for(lambda m: m.get_type() == "PARAM_VALUE", 5)
        assert value.param_value == pytest.approx(0.3)
        killed = time.monotonic()
        ctl.send_signal(signal.SIGKILL)
        t, _ = gcs.wait_for(lambda m: m.get_type() == "STATUSTEXT" and "Failsafe" in m.text, 5)
        assert 0.25 <= t - killed <= 0.45


def _port_pair() -> int:
    """A free UDP port P whose neighbour P + 1 is free too (the ground station's client port)."""
    import socket

    for _ in range(50):
        p = free_udp_port()
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            try:
                s.bind(("127.0.0.1", p + 1))
            except OSError:
                continue
        return p
    raise AssertionError("no two free neighbouring UDP ports")


@pytest.mark.serial
def test_param_tunes_through_a_recording_ground_station_and_the_tlog_keeps_everything(tmp_path):
    """`param` and `gcs` both default to udpin 14550: with the port held by a ground station, `param`
    goes through the station's client port (link/ports.py) and the station relays and records."""
    from sitl_iasmc.link.mavlink import mavutil

    gcs_port, port = _port_pair(), free_udp_port()
    tlog, out = tmp_path / "flight.tlog", tmp_path / "flight"
    gcs_log, ctl_log = tmp_path / "gcs.log", tmp_path / "controller.log"
    with open(gcs_log, "w") as glog, open(ctl_log, "w") as clog, processes() as spawn:
        gcs = spawn("gcs", "--listen", f"udpin:127.0.0.1:{gcs_port}", "--headless", "--tlog", str(tlog), log=glog)
        wait_for_line(gcs_log, "ground station listening")
        assert f"serving local clients on udpin:127.0.0.1:{gcs_port + 1}" in gcs_log.read_text()
        spawn("controller", "--connect", f"udpin:127.0.0.1:{port}", "--gcs", f"udpout:127.0.0.1:{gcs_port}", log=clog)
        veh = spawn(
            "vehicle",
            "--realtime",
            "--set",
            "scenario.duration_s=10",
            "--offboard",
            f"udpout:127.0.0.1:{port}",
            "--gcs",
            f"udpout:127.0.0.1:{gcs_port}",
            "--out",
            str(out),
        )
        wait_for_line(gcs_log, "[1:1] Armed")
        assert veh.poll() is None, "the flight is still on while we tune"
        ok = param(gcs_port, "set", "SM_GAM_P", "5.5")
        assert ok.returncode == 0, ok.stderr
        assert "1:191  SM_GAM_P" in ok.stdout and "5.5" in ok.stdout
        assert "is already in use by another process: going through the ground station there" in ok.stderr
        got = param(gcs_port, "get", "SM_GAM_P")
        assert got.returncode == 0 and "5.5" in got.stdout, got.stderr
        assert veh.poll() is None, "tuned in flight"
        assert veh.wait(60) == 0
        gcs.send_signal(signal.SIGTERM)
        assert gcs.wait(15) == 0
    assert "parameter SM_GAM_P = 5.5" in ctl_log.read_text()
    steps = json.loads((out / "metrics.json").read_text())["runs"][0]["timing"]["steps"]
    log = mavutil.mavlink_connection(str(tlog), dialect="common")
    vehicle_rows, controller_rows, sets, values = set(), 0, [], []
    while (m := log.recv_match()) is not None:
        kind = m.get_type()
        if kind == "DEBUG_FLOAT_ARRAY" and m.name == "VEHICLE":
            vehicle_rows.add(m.time_usec)
        elif kind == "DEBUG_FLOAT_ARRAY" and m.name == "IASMC":
            controller_rows += 1
        elif kind == "PARAM_SET":
            sets.append((m.get_srcSystem(), m.param_id, m.param_value))
        elif kind == "PARAM_VALUE" and m.param_id == "SM_GAM_P":
            values.append((m.get_srcComponent(), m.param_value))
    # every step of the flight, as if nobody had tuned; and the tuning itself, both ways
    assert vehicle_rows == {k * 5000 for k in range(steps)}, (len(vehicle_rows), steps)
    assert controller_rows >= 0.95 * steps
    assert sets == [(255, "SM_GAM_P", 5.5)] and (191, 5.5) in values
    assert "relayed" in gcs_log.read_text()
