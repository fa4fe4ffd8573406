"""The parameter protocol against the real processes, driven by our `param` client."""

import signal
import subprocess
import sys
import time

import pytest

from sitl_iasmc.link.mavlink import MAV
from sitl_iasmc.orchestra import free_udp_port
from tests.integration.peers import Peer, processes

pytestmark = pytest.mark.timeout(240)


def param(port, *args):
    return subprocess.run(
        [sys.executable, "-m", "sitl_iasmc", "param", "--connect", f"udpin:127.0.0.1:{port}", *args],
        capture_output=True,
        text=True,
        timeout=60,
    )


def test_list_get_set_and_refuse_across_both_components():
    port, gcs = free_udp_port(), free_udp_port()
    with processes() as spawn:
        spawn("controller", "--connect", f"udpin:127.0.0.1:{port}", "--gcs", f"udpout:127.0.0.1:{gcs}")
        spawn(
            "vehicle", "--duration", "0", "--offboard", f"udpout:127.0.0.1:{port}", "--gcs", f"udpout:127.0.0.1:{gcs}"
        )
        time.sleep(1.0)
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
        assert param(gcs, "--target", "1:1", "get", "SM_GAM_P").returncode == 1  # not the autopilot's
        only = param(gcs, "--target", "1:191", "list")
        assert only.returncode == 0 and "SM_GAM_P" in only.stdout and "COM_OF_LOSS_T" not in only.stdout
        assert "COM_OF_LOSS_T" in param(gcs, "--target", "1:1", "get", "COM_OF_LOSS_T").stdout
        nobody = param(gcs, "--target", "2:1", "list")
        assert nobody.returncode == 1 and "no heartbeat from 2:1" in nobody.stderr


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
