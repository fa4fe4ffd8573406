"""The fault relay (`sitl-iasmc faults`, `run --faults`): a lossy, duplicating, reordering, delaying
link between vehicle and controller, real processes over UDP loopback (issue 6, items 1-3)."""

import json
import math
import signal
import socket
import subprocess
import sys
import time

import pytest

from sitl_iasmc.orchestra import free_udp_port
from tests.integration.peers import processes, wait_for_line

pytestmark = pytest.mark.timeout(300)


def cli(*args, timeout=280):
    return subprocess.run([sys.executable, "-m", "sitl_iasmc", *args], capture_output=True, text=True, timeout=timeout)


def _udp(port: int = 0) -> socket.socket:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", port))
    s.settimeout(0.2)
    return s


def _drain(sock: socket.socket, seconds: float) -> list[tuple[bytes, tuple]]:
    got, end = [], time.monotonic() + seconds
    while time.monotonic() < end:
        try:
            got.append(sock.recvfrom(65536))
        except TimeoutError:
            pass
    return got


def test_the_relay_damages_each_direction_as_told_and_counts_what_it_did(tmp_path):
    listen, forward = free_udp_port(), free_udp_port()
    side_a, side_b, stranger = _udp(), _udp(forward), _udp()
    stats = tmp_path / "faults.json"
    log = tmp_path / "relay.log"
    with open(log, "w") as out, processes() as spawn:
        relay = spawn(
            "faults",
            "--listen",
            f"udpin:127.0.0.1:{listen}",
            "--forward",
            f"udpout:127.0.0.1:{forward}",
            "--loss",
            "0.3",
            "--seed",
            "2",
            "--spec",
            "back.loss=0,back.dup=0.5",
            "--stats",
            str(stats),
            log=out,
        )
        wait_for_line(log, "relay 127.0.0.1")
        at_b, at_a = [], []
        for i in range(1000):  # in bursts of 50, read as they come (a socket buffer holds ~300 of them)
            side_a.sendto(b"a%d" % i, ("127.0.0.1", listen))
            if i % 50 == 49:
                at_b += _drain(side_b, 0.05)
        at_b += _drain(side_b, 0.5)
        relay_fwd_addr = at_b[0][1]
        for i in range(500):
            side_b.sendto(b"b%d" % i, relay_fwd_addr)
            if i % 50 == 49:
                at_a += _drain(side_a, 0.05)
        for _ in range(7):
            stranger.sendto(b"not from the forward side", relay_fwd_addr)
        at_a += _drain(side_a, 0.5)
        relay.send_signal(signal.SIGTERM)
        relay.wait(10)
    s = json.loads(stats.read_text())
    assert s["fwd"]["received"] == 1000 and s["fwd"]["sent"] == len(at_b) == 1000 - s["fwd"]["dropped"]
    assert 0.25 < s["fwd"]["dropped"] / 1000 < 0.35
    assert s["back"]["received"] == 500 and s["back"]["dropped"] == 0
    assert len(at_a) == s["back"]["sent"] == 500 + s["back"]["duplicated"]
    assert 200 < s["back"]["duplicated"] < 300
    assert all(addr == ("127.0.0.1", listen) for _, addr in at_a)  # side A hears the address it sends to
    assert s["foreign_datagrams"] == 7


@pytest.mark.parametrize(
    "args, words",
    [
        (
            ["--listen", "udpout:127.0.0.1:5000", "--forward", "udpout:127.0.0.1:5001"],
            "the relay takes udpin:HOST:PORT here",
        ),
        (
            ["--listen", "udpin:127.0.0.1:5000", "--forward", "udpout:127.0.0.1:5001", "--loss", "2"],
            "a probability must be within 0..1",
        ),
        (
            ["--listen", "udpin:127.0.0.1:5000", "--forward", "udpout:127.0.0.1:5001", "--spec", "drop=0.1"],
            "key 'drop' is unknown",
        ),
    ],
)
def test_bad_relay_arguments_are_refused_in_one_line(args, words):
    r = cli("faults", *args, timeout=30)
    assert r.returncode == 2 and words in r.stderr and "Traceback" not in r.stderr


def _metrics(path):
    return json.loads((path / "metrics.json").read_text())["runs"][0]


def test_lockstep_through_20_percent_loss_each_way_flies_the_clean_trajectory(tmp_path):
    """Retransmission plus idempotent answers (the lockstep contract): the lossy run equals sim, bit for bit."""
    spec = "loss=0.2,dup=0.01,reorder=0.01,seed=1"
    short = ("--set", "scenario.duration_s=6")  # RELIABILITY.md quotes the full 12 s flight
    r = cli("run", "--faults", spec, *short, "--out", str(tmp_path / "lossy"), "--no-figures")
    assert r.returncode == 0, r.stderr + r.stdout
    assert "fault relay: fwd" in r.stdout and "retransmits" in r.stdout
    r = cli("sim", *short, "--out", str(tmp_path / "sim"), "--no-figures")
    assert r.returncode == 0, r.stderr
    lossy, ref = _metrics(tmp_path / "lossy"), _metrics(tmp_path / "sim")
    for key in ("angles", "rates", "torque", "sliding", "gains", "ekf", "gyro_only"):
        assert lossy[key] == ref[key], key
    link = lossy["link"]
    faults = link["faults"]
    for d in ("fwd", "back"):
        assert 0.17 < faults[d]["dropped"] / faults[d]["received"] < 0.23, faults[d]
        assert faults[d]["duplicated"] > 0 and faults[d]["reordered"] > 0
    print(f"measured: retransmits {link['retransmits']}, repeated samples {link['controller']['repeated_samples']}")
    assert link["retransmits"] > 250  # reported, and it is what kept the run whole
    assert link["controller"]["repeated_samples"] > 150  # resends answered from the cache
    assert link["vehicle"]["rejected_setpoints"] == 0 and link["controller"]["rejected_samples"] == 0


def _all_finite(obj) -> bool:
    if isinstance(obj, dict):
        return all(_all_finite(v) for v in obj.values())
    if isinstance(obj, list):
        return all(_all_finite(v) for v in obj)
    return not isinstance(obj, float) or math.isfinite(obj)


@pytest.mark.serial
def test_real_time_stays_stable_under_loss_and_delay(tmp_path):
    """Issue 6 item 3: 5 % and 20 % loss, and 10 ms +- 5 ms each way; RMSE after 2 s at most 2x the
    clean run's at 5 %. RELIABILITY.md quotes the full-length numbers."""
    common = ["run", "--realtime", "--set", "scenario.duration_s=6", "--no-figures"]
    runs = {}
    for name, spec in (
        ("clean", None),
        ("loss5", "loss=0.05,seed=1"),
        ("loss20", "loss=0.2,seed=1"),
        ("delay", "delay_ms=10,jitter_ms=5,seed=1"),
    ):
        r = cli(*common, *(["--faults", spec] if spec else []), "--out", str(tmp_path / name))
        assert r.returncode == 0, (name, r.stderr + r.stdout)
        runs[name] = _metrics(tmp_path / name)
        assert _all_finite(runs[name]), name
        flight = runs[name]["flight"]
        assert flight["completed"] and flight["steps"] == 1200 and not flight["diverged"], (name, flight)
        # the joined record ends at the controller's last answer: with 10 +- 5 ms each way the answers to
        # the last few samples may still be on the wire when the vehicle stops
        assert 1200 - 6 <= runs[name]["timing"]["steps"] <= 1200, name
    clean = runs["clean"]["angles"]["rmse_after_2s_deg"]
    assert all(a <= 2 * c for a, c in zip(runs["loss5"]["angles"]["rmse_after_2s_deg"], clean)), runs["loss5"]["angles"]
    for name in ("loss20", "delay"):
        assert all(v < 2.0 for v in runs[name]["angles"]["max_abs_after_2s_deg"]), (name, runs[name]["angles"])
    assert runs["loss20"]["link"]["deadline_misses"] > runs["loss5"]["link"]["deadline_misses"] > 0
    # 20 ms of round trip at a 5 ms period: every answer misses its step and acts a few steps late
    assert runs["delay"]["link"]["deadline_misses"] > 1100
    assert runs["delay"]["link"]["controller"]["stale_samples"] > 0  # jitter reordered samples: not answered twice
