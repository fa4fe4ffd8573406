"""Crash and restart (issue 6, item 4): a SIGKILLed controller, its restart, a restarted vehicle behind
an unchanged address. (A SIGKILLed ground station's tlog: tests/groundstation/test_station.py.)"""

import math
import signal
import time

import numpy as np
import pytest

from sitl_iasmc.frames import quat_to_euler
from sitl_iasmc.link.mavlink import MAV, PX4_MAIN_MODE_OFFBOARD, px4_main_mode
from sitl_iasmc.orchestra import free_udp_port
from tests.integration.peers import Peer, processes

pytestmark = pytest.mark.timeout(240)

K_INIT = (0.2, 0.2, 0.3)  # iasmc.k_init of paper-attitude


def _offboard_active(m) -> bool:
    return (
        m.get_type() == "HEARTBEAT"
        and m.get_srcComponent() == 1
        and m.base_mode & MAV.MAV_MODE_FLAG_SAFETY_ARMED
        and px4_main_mode(m.custom_mode) == PX4_MAIN_MODE_OFFBOARD
        and m.system_status == MAV.MAV_STATE_ACTIVE
    )


def _iasmc_rows(gcs: Peer) -> list:
    return [m for m in gcs.of("DEBUG_FLOAT_ARRAY") if m.name == "IASMC"]


@pytest.mark.serial
@pytest.mark.parametrize("mode", ["--lockstep", "--realtime"])
def test_a_killed_controller_fails_safe_and_its_restart_resumes_offboard_from_scratch(tmp_path, mode):
    gcs = Peer()
    port = free_udp_port()
    ctl_args = ("controller", "--connect", f"udpin:127.0.0.1:{port}", "--gcs", f"udpout:127.0.0.1:{gcs.port}")
    with processes() as spawn:
        first = spawn(*ctl_args)
        spawn(
            "vehicle",
            mode,
            "--duration",
            "0",
            "--offboard",
            f"udpout:127.0.0.1:{port}",
            "--gcs",
            f"udpout:127.0.0.1:{gcs.port}",
        )
        gcs.wait_for(_offboard_active, 30)
        # until its gains have adapted well away from k_init (what the restart must not keep): 1.5 s of wall
        # time was once not enough in lockstep beside the rest of the suite (0.289 of the 0.3 below)
        gcs.pump(1.5)
        deadline = time.monotonic() + 20
        while max(abs(a - b) for a, b in zip(_iasmc_rows(gcs)[-1].data[3:6], K_INIT)) <= 0.3:
            if time.monotonic() > deadline:
                break
            gcs.pump(0.25)
        k_before = _iasmc_rows(gcs)[-1].data[3:6]
        killed_at = time.monotonic()
        first.send_signal(signal.SIGKILL)
        first.wait(5)
        t, _ = gcs.wait_for(lambda m: m.get_type() == "STATUSTEXT" and "Failsafe" in m.text, 5)
        failsafe_after = t - killed_at
        # COM_OF_LOSS_T + one control period, + the scheduling of two processes on a busy 2-core host
        assert 0.9 <= failsafe_after <= 1.0 + 0.005 + 0.25
        gcs.log.clear()
        gcs.pump(3.0)
        late = gcs.of("HIL_STATE_QUATERNION")[-40:]  # the failsafe's last ~0.8 s
        assert max(abs(math.degrees(a)) for s in late for a in quat_to_euler(tuple(s.attitude_quaternion))[:2]) < 2.0
        tilt = max(abs(math.degrees(a)) for s in late for a in quat_to_euler(tuple(s.attitude_quaternion))[:2])
        vz = float(np.mean([s.vz / 100.0 for s in late]))
        assert 0.5 < vz < 1.5  # level, descending at about 1 m/s
        assert gcs.of("HEARTBEAT")[-1].system_status == MAV.MAV_STATE_CRITICAL

        # the restart: heartbeat, streams asked for, setpoints for 1.2 s, OFFBOARD; still armed (PX4 keeps a
        # landing vehicle armed), so no arming needed; a fresh EKF and fresh gains
        log_path = tmp_path / "second.log"
        with open(log_path, "w") as log:
            gcs.log.clear()
            restarted_at = time.monotonic()
            spawn(*ctl_args, log=log)
            t, _ = gcs.wait_for(_offboard_active, 20)
            back_after = t - restarted_at

            def tracking_error_deg() -> float:
                """Desired (the controller's telemetry) against true (the vehicle's), the last 100 steps."""
                desired = {m.time_usec: m.data[19:22] for m in _iasmc_rows(gcs)}
                true = {m.time_usec: m.data[7:10] for m in gcs.of("DEBUG_FLOAT_ARRAY") if m.name == "VEHICLE"}
                common = sorted(set(desired) & set(true))[-100:]
                if len(common) < 100:
                    return float("inf")
                return max(abs(math.degrees(d - a)) for t in common for d, a in zip(desired[t], true[t]))

            # it converges from scratch (fresh EKF and gains): after 2 s here, later on a slower host
            # (real time loses steps when starved of CPU), so wait for it rather than a fixed time
            gcs.pump(2.0)
            deadline = time.monotonic() + 20
            while (err := tracking_error_deg()) >= 3.0 and time.monotonic() < deadline:
                gcs.pump(0.5)
        rows = _iasmc_rows(gcs)
        assert rows, "the new controller's telemetry"
        k_first = rows[0].data[3:6]
        # one step of adaptation from k_init (the reference moved on while the vehicle flew level), where
        # the killed controller's gains had adapted far away
        assert all(abs(k - k0) < 0.15 for k, k0 in zip(k_first, K_INIT)), (k_first, k_before)
        assert max(abs(a - b) for a, b in zip(k_before, K_INIT)) > 0.3, k_before
        states = gcs.of("HIL_STATE_QUATERNION")
        tail = states[-50:]
        assert all(math.isfinite(s.rollspeed) for s in states)
        assert tail[-1].time_usec > tail[0].time_usec  # the flight goes on
        assert err < 3.0, err  # and tracks again
        print(
            f"measured ({mode}): failsafe {failsafe_after:.3f} s after SIGKILL; in failsafe max tilt {tilt:.2f} deg, "
            f"descent {vz:.2f} m/s; OFFBOARD again {back_after:.2f} s after the restart (process start included); "
            f"first k {[round(v, 3) for v in k_first]} (killed controller's {[round(v, 3) for v in k_before]}); "
            f"tracking error after {err:.2f} deg"
        )
        text = log_path.read_text()
        assert "requesting streams" in text and "asking for OFFBOARD" in text and "OFFBOARD accepted" in text
        assert not any("Failsafe" in m.text for m in gcs.of("STATUSTEXT"))


@pytest.mark.serial
def test_a_vehicle_restarted_behind_the_same_address_is_noticed_and_flown_afresh(tmp_path):
    """Through the fault relay the controller's peer address stays the same when the vehicle restarts:
    only the vehicle's clock going back to t = 0, and staying there (its pre-flight hold), tells it."""
    gcs = Peer()
    ctl_port, relay_port = free_udp_port(), free_udp_port()

    def armed(m):
        return (
            m.get_type() == "HEARTBEAT" and m.get_srcComponent() == 1 and m.base_mode & MAV.MAV_MODE_FLAG_SAFETY_ARMED
        )

    vehicle = (
        "vehicle",
        "--realtime",
        "--duration",
        "0",
        "--offboard",
        f"udpout:127.0.0.1:{relay_port}",
        "--gcs",
        f"udpout:127.0.0.1:{gcs.port}",
    )
    with open(tmp_path / "controller.log", "w") as ctl_log, processes() as spawn:
        spawn("controller", "--connect", f"udpin:127.0.0.1:{ctl_port}", "--gcs", "none", log=ctl_log)
        spawn(
            "faults",
            "--listen",
            f"udpin:127.0.0.1:{relay_port}",
            "--forward",
            f"udpout:127.0.0.1:{ctl_port}",
            "--dup",
            "0.05",
            "--reorder",
            "0.05",
            "--seed",
            "3",
        )
        first = spawn(*vehicle)
        gcs.wait_for(armed, 30)
        gcs.pump(1.0)
        first.send_signal(signal.SIGKILL)
        first.wait(5)
        deadline = time.monotonic() + 20  # the controller says it hears nothing
        while "no samples from the autopilot" not in (tmp_path / "controller.log").read_text():
            assert time.monotonic() < deadline, "the controller never said the samples stopped"
            time.sleep(0.1)
        gcs.log.clear()
        spawn(*vehicle)
        gcs.wait_for(lambda m: m.get_type() == "HEARTBEAT" and not m.base_mode & MAV.MAV_MODE_FLAG_SAFETY_ARMED, 20)
        gcs.wait_for(armed, 30)
        gcs.pump(1.0)
        assert all(math.isfinite(s.rollspeed) for s in gcs.of("HIL_STATE_QUATERNION"))
    log = (tmp_path / "controller.log").read_text()
    assert (
        log.count("vehicle restarted, resetting EKF and gains") == 1
    )  # and duplicates/reordering never looked like one
    assert "no samples from the autopilot for 2 s" in log and "samples again after" in log
    assert log.count("arm accepted") >= 2


def _walk_tlog(data: bytes) -> tuple[int, int]:
    """(whole records, bytes of a cut last record) of a MAVLink 2 tlog: 8-byte time, then a frame."""
    i = n = 0
    while i + 8 + 3 <= len(data):
        assert data[i + 8] == 0xFD, f"record {n} at byte {i} does not start a MAVLink 2 frame"
        size = 8 + 10 + data[i + 9] + 2 + (13 if data[i + 10] & 1 else 0)
        if i + size > len(data):
            break
        i, n = i + size, n + 1
    return n, len(data) - i


def test_a_ground_station_killed_mid_flight_leaves_a_tlog_readable_to_its_last_whole_record(tmp_path):
    from sitl_iasmc.link.mavlink import mavutil

    port, gcs_port = free_udp_port(), free_udp_port()
    tlog = tmp_path / "flight.tlog"
    with processes() as spawn:
        gcs = spawn("gcs", "--listen", f"udpin:127.0.0.1:{gcs_port}", "--headless", "--tlog", str(tlog))
        spawn("controller", "--connect", f"udpin:127.0.0.1:{port}", "--gcs", f"udpout:127.0.0.1:{gcs_port}")
        # lockstep: about 10,000 messages a second to the ground station
        veh = spawn(
            "vehicle",
            "--set",
            "scenario.duration_s=20",
            "--offboard",
            f"udpout:127.0.0.1:{port}",
            "--gcs",
            f"udpout:127.0.0.1:{gcs_port}",
        )
        deadline = time.monotonic() + 30
        while (not tlog.exists() or tlog.stat().st_size < 500_000) and time.monotonic() < deadline:
            time.sleep(0.05)
        gcs.send_signal(signal.SIGKILL)
        gcs.wait(5)
        assert veh.wait(120) == 0  # the flight went on without its ground station
    data = tlog.read_bytes()
    whole, cut = _walk_tlog(data)
    log = mavutil.mavlink_connection(str(tlog), dialect="common")
    parsed = 0
    while log.recv_match() is not None:
        parsed += 1
    print(
        f"measured: killed at {len(data)} bytes: {whole} whole records, {cut} bytes of a cut one; pymavlink read {parsed}"
    )
    assert whole > 5000 and parsed == whole  # every whole record, nothing invented from the cut tail
