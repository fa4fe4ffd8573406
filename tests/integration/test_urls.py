"""URL flags as a new user types them: one line naming what is wrong, exit 2, never a silent wait."""

import subprocess
import sys
import time

import pytest

from sitl_iasmc.orchestra import free_udp_port
from tests.integration.peers import processes

pytestmark = pytest.mark.timeout(120)

# Names that do not resolve and never reach a DNS server (traffic stays on this machine): a label over
# 63 characters is refused by the IDNA codec before any lookup, as a name no server knows is refused by
# the server. One dotted (a mistake, refused at once), one bare (a container not yet started, retried).
NO_HOST = "no-such-host-" + "x" * 51 + ".invalid"
NO_CONTAINER = "nosuchcontainer" + "x" * 49


def cli(*args):
    return subprocess.run([sys.executable, "-m", "sitl_iasmc", *args], capture_output=True, text=True, timeout=60)


@pytest.mark.parametrize(
    "args, words",
    [
        (("vehicle", "--offboard", "foo://bar"), "'foo://bar' is not a MAVLink URL"),
        (
            ("vehicle", "--offboard", f"udpout:{NO_HOST}:1", "--gcs", "none"),
            f"host '{NO_HOST}' does not resolve",
        ),
        (
            ("controller", "--connect", f"tcp:{NO_HOST}:5760", "--gcs", "none"),
            f"host '{NO_HOST}' does not resolve",
        ),
        (
            ("gcs", "--listen", "udpout:127.0.0.1:14550", "--headless"),
            "--listen 'udpout:127.0.0.1:14550': this process listens",
        ),
    ],
)
def test_a_bad_url_is_refused_in_one_line(args, words):
    r = cli(*args)
    assert r.returncode == 2 and words in r.stderr, r.stderr
    said = [line for line in r.stderr.strip().splitlines() if not line.startswith("sitl-iasmc: warning: ")]
    assert "Traceback" not in r.stderr and len(said) == 1, r.stderr  # (warnings about the parameters aside)


def test_a_bare_name_that_does_not_resolve_yet_is_retried_and_said_so(tmp_path):
    """A compose service name resolves once its container runs: the vehicle says so and keeps trying."""
    log_path = tmp_path / "vehicle.log"
    with open(log_path, "w") as log, processes() as spawn:
        veh = spawn(
            "vehicle", "--offboard", f"udpout:{NO_CONTAINER}:14540", "--gcs", "none", "--duration", "0", log=log
        )
        deadline = time.monotonic() + 30
        while "does not resolve yet" not in log_path.read_text() and time.monotonic() < deadline:
            time.sleep(0.1)
        assert veh.poll() is None  # still up, retrying
    text = log_path.read_text()
    assert f"udpout:{NO_CONTAINER}:14540: host '{NO_CONTAINER}' does not resolve yet" in text
    assert "normal while the container of that name starts" in text


def test_a_port_out_of_range_is_refused_before_anything_binds():
    port = free_udp_port()
    r = cli("controller", "--connect", f"udpin:127.0.0.1:{port}", "--gcs", "udpout:127.0.0.1:99999")
    assert r.returncode == 2 and "'udpout:127.0.0.1:99999': expected udpout:HOST:PORT" in r.stderr
