"""The two-terminal bridge as a person runs it (real processes on free loopback ports): what each side
says while it waits for its peer, the scenario line said once (and again to a new ground station), and
the results table the controller prints at the end of the flight, without --out."""

import re
import subprocess
import sys

import pytest

from sitl_iasmc.link.mavlink import MAV
from sitl_iasmc.orchestra import free_udp_port
from sitl_iasmc.runtime import GroundStations
from tests.integration.peers import Peer, processes, wait_for_line

pytestmark = pytest.mark.timeout(240)

ARMED = lambda m: m.get_type() == "HEARTBEAT" and m.base_mode & MAV.MAV_MODE_FLAG_SAFETY_ARMED  # noqa: E731
GCS_BEAT = MAV.MAVLink_heartbeat_message(MAV.MAV_TYPE_GCS, MAV.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3)


def _scenario_lines(peer: Peer, compid: int) -> list[str]:
    return [
        m.text for m in peer.of("STATUSTEXT") if m.get_srcComponent() == compid and m.text.startswith("sitl-iasmc ")
    ]


@pytest.mark.serial
def test_the_scenario_line_is_said_once_and_again_to_a_new_ground_station():
    gcs = Peer()  # a ground station that does not heartbeat yet: nobody knows it is there
    port = free_udp_port()
    with processes() as spawn:
        spawn("controller", "--connect", f"udpin:127.0.0.1:{port}", "--gcs", f"udpout:127.0.0.1:{gcs.port}")
        vehicle = ("vehicle", "--realtime", "--duration", "0", "--offboard", f"udpout:127.0.0.1:{port}")
        spawn(*vehicle, "--gcs", f"udpout:127.0.0.1:{gcs.port}")
        gcs.wait_for(ARMED, 30)
        gcs.pump(3.5)  # 3.5 s of flight: the controller used to repeat its line once a second
        assert _scenario_lines(gcs, 191) == ["sitl-iasmc controller=iasmc output=motors"]
        assert [t.split()[1] for t in _scenario_lines(gcs, 1)] == ["scenario=paper-attitude"]
        gcs.ep.send(GCS_BEAT)  # now it heartbeats: a new ground station, told what flies
        gcs.wait_for(lambda m: m.get_type() == "STATUSTEXT" and m.text.startswith("sitl-iasmc controller="), 5)
        for _ in range(3):  # the same ground station heartbeating on: nothing more
            gcs.pump(1.0)
            gcs.ep.send(GCS_BEAT)
        gcs.pump(0.5)
        assert len(_scenario_lines(gcs, 191)) == 2, _scenario_lines(gcs, 191)
        assert len(_scenario_lines(gcs, 1)) == 2, _scenario_lines(gcs, 1)  # the vehicle's too


def test_a_ground_station_is_new_at_its_first_heartbeat_and_after_a_silence():
    stations = GroundStations(lost_s=3.0)
    assert stations.heard((255, 190), 0.0)
    assert not stations.heard((255, 190), 1.0) and not stations.heard((255, 190), 3.9)
    assert stations.heard((254, 190), 4.0)  # another source
    assert stations.heard((255, 190), 8.0)  # silent 4.1 s: a restarted ground station


@pytest.mark.serial
def test_each_side_says_it_waits_reminds_and_says_when_the_peer_is_found(tmp_path):
    ctl_port, nobody = free_udp_port(), free_udp_port()
    ctl_log, veh_log, veh2_log = tmp_path / "controller.log", tmp_path / "vehicle.log", tmp_path / "vehicle2.log"
    with open(ctl_log, "w") as c, open(veh_log, "w") as v, open(veh2_log, "w") as v2, processes() as spawn:
        spawn("controller", "--connect", f"udpin:127.0.0.1:{ctl_port}", "--gcs", "none", log=c)
        lonely = spawn("vehicle", "--offboard", f"udpout:127.0.0.1:{nobody}", "--gcs", "none", log=v)
        wait_for_line(ctl_log, f"waiting for a vehicle on udpin:127.0.0.1:{ctl_port} (Ctrl-C to stop)")
        wait_for_line(veh_log, f"waiting for a controller on udpout:127.0.0.1:{nobody} (Ctrl-C to stop)")
        wait_for_line(ctl_log, "still waiting for a vehicle", 20)
        wait_for_line(veh_log, "still waiting for a controller", 20)
        lonely.terminate()
        veh = spawn(
            "vehicle",
            "--offboard",
            f"udpout:127.0.0.1:{ctl_port}",
            "--gcs",
            "none",
            "--set",
            "scenario.duration_s=1",
            log=v2,
        )
        assert veh.wait(120) == 0
    ctl, veh_text = ctl_log.read_text(), veh2_log.read_text()
    assert "autopilot found: system 1 component 1" in ctl
    after = ctl.split("autopilot found")[1]
    assert "waiting for a vehicle" not in after  # no reminder once found
    assert ctl.count("waiting for a vehicle") <= 3  # said, reminded every 5 s: not a flood
    assert "controller found: system 1 component 191" in veh_text
    assert "waiting for a controller" not in veh_text.split("controller found")[1]


def _row(text: str, label: str) -> str:
    line = next(ln for ln in text.splitlines() if label in ln)
    return re.sub(r"\s+", " ", line.split(label, 1)[1]).strip(" │")


def test_the_controller_prints_the_results_table_at_the_end_without_out(tmp_path):
    """Two terminals, no --out: the controller prints the table `run` (and `sim`) prints, from its own
    rows and the vehicle's state that came with each sample (float32 on the wire)."""
    port = free_udp_port()
    sets = ["--set", "scenario.duration_s=3"]
    ctl_out = tmp_path / "controller.out"
    with open(ctl_out, "w") as out, processes() as spawn:
        ctl = subprocess.Popen(
            [sys.executable, "-m", "sitl_iasmc", "controller", "--connect", f"udpin:127.0.0.1:{port}"]
            + ["--gcs", "none", *sets],
            stdout=out,
            stderr=subprocess.DEVNULL,
            stdin=subprocess.DEVNULL,
        )
        try:
            veh = spawn("vehicle", "--offboard", f"udpout:127.0.0.1:{port}", "--gcs", "none", *sets)
            assert veh.wait(120) == 0
            assert ctl.wait(30) == 0
        finally:
            if ctl.poll() is None:
                ctl.kill()
    printed = ctl_out.read_text()
    sim = subprocess.run(
        [sys.executable, "-m", "sitl_iasmc", "sim", *sets, "--out", str(tmp_path / "sim"), "--no-figures"],
        capture_output=True,
        text=True,
        timeout=240,
    )
    assert sim.returncode == 0, sim.stderr
    assert "paper-attitude, seed 1" in printed and "IASMC" in printed, printed
    for label in ("angle RMSE after 2 s [deg]", "rate RMSE [deg/s]", "||s|| peak [rad/s]", "k final", "estimator RMSE"):
        assert _row(printed, label) == _row(sim.stdout, label), (label, printed)
    assert "claims: the paper's claims are checked on its full 12 s run only" in printed
    assert re.search(r"link: turnaround p50 \d+ us, p99 \d+ us", printed)
