"""`vehicle --physics-for ardupilot` against ArduPilot SITL's JSON backend, played by a harness built from
ArduPilot's libraries/SITL/SIM_JSON.cpp and SIM_JSON.h (no ArduPilot runs here): it sends servo packets
as SIM_JSON does (16 and 32 channels, frame counts, resends, a restart) from its own port and reads each
reply with SIM_JSON's own parsing rule (a key's value starts two characters after it; vectors read as
"[%f,%f,%f]")."""

from __future__ import annotations

import json
import math
import re
import socket
import struct
import subprocess
import sys

import pytest

from tests.integration.peers import wait_udp_bound

pytestmark = pytest.mark.timeout(120)

INSTANCE = 3
PORT = 9002 + 10 * INSTANCE
SERVO16, SERVO32 = struct.Struct("<HHI16H"), struct.Struct("<HHI32H")


def sim_json_value(text: str, section: str, key: str):
    """SIM_JSON's parse_sensors: strstr the section, then the key after it; the value starts at key +
    len + 2 (after `":`); a vector is read as "[%f,%f,%f]"."""
    at = text.find(f'"{section}"') if section else 0
    assert at >= 0, section
    k = text.find(f'"{key}"', at)
    assert k >= 0, key
    value = text[k + len(key) + 2 + 1 :]  # (+1: the closing quote our find included)
    if value.startswith("["):
        m = re.match(r"\[([-+0-9.eE]+),([-+0-9.eE]+),([-+0-9.eE]+)(?:,([-+0-9.eE]+))?\]", value)
        assert m, value[:40]
        return tuple(float(g) for g in m.groups() if g is not None)
    return float(re.match(r"[-+0-9.eE]+", value).group(0))


class ArduPilotHarness:
    def __init__(self):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))  # SITL sends from its own port: the physics answers that one
        self.sock.settimeout(2.0)
        self.count = 0

    def send(self, pwm, count=None, channels=16, magic=None):
        c = self.count if count is None else count
        s = SERVO16 if channels == 16 else SERVO32
        magic = magic or (18458 if channels == 16 else 29569)
        pwm = list(pwm) + [0] * (channels - len(pwm))
        self.sock.sendto(s.pack(magic, 1000, c, *pwm), ("127.0.0.1", PORT))

    def reply(self) -> str:
        data = self.sock.recv(65536)
        text = data.decode("ascii")
        assert text.startswith("\n") and text.endswith("\n") and text.count("\n") == 2, repr(text[:60])
        assert ": " not in text and ", " not in text and "NaN" not in text and "Infinity" not in text
        return text

    def frame(self, pwm, **kw) -> dict:
        self.send(pwm, **kw)
        text = self.reply()
        if kw.get("count") is None:
            self.count += 1
        doc = json.loads(text)
        got = {k: sim_json_value(text, s, k) for s, k in (("", "timestamp"), ("imu", "gyro"), ("imu", "accel_body"))}
        got |= {k: sim_json_value(text, "", k) for k in ("position", "velocity", "quaternion")}
        assert got["gyro"] == tuple(doc["imu"]["gyro"]) and got["quaternion"] == tuple(doc["quaternion"])
        return got


@pytest.fixture
def physics(tmp_path):
    argv = [sys.executable, "-m", "sitl_iasmc", "vehicle", "--physics-for", "ardupilot", "--instance", str(INSTANCE)]
    argv += ["--set", "airframe.frame=x", "--duration", "1", "--out", str(tmp_path)]
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    wait_udp_bound(PORT, proc)
    yield proc
    if proc.poll() is None:
        proc.kill()
    proc.communicate(timeout=10)


def test_sim_jsons_side_frame_by_frame(physics, tmp_path):
    ap = ArduPilotHarness()
    # on the stand (motors at 1000 us): at rest, level, NED from home; the clock steps 1 ms per frame
    first = ap.frame([1000] * 4)
    assert first["accel_body"] == (0.0, 0.0, -9.81) and first["gyro"] == (0.0, 0.0, 0.0)
    assert first["quaternion"] == (1.0, 0.0, 0.0, 0.0) and first["position"][2] < 0  # above home
    second = ap.frame([1000] * 4)
    assert second["timestamp"] - first["timestamp"] == pytest.approx(0.001)
    # a resend (the same frame_count) gets the same reply, without a step
    ap.send([1000] * 4, count=ap.count - 1)
    again = ap.reply()
    ap.send([1000] * 4, count=ap.count - 1)
    assert ap.reply() == again and sim_json_value(again, "", "timestamp") == second["timestamp"]
    # not a servo packet: no reply
    ap.sock.sendto(b"\x00" * 39, ("127.0.0.1", PORT))
    ap.send([1000] * 4, magic=1234)
    ap.sock.settimeout(0.3)
    with pytest.raises(TimeoutError):
        ap.sock.recv(100)
    ap.sock.settimeout(2.0)
    # armed: the motors spin at hover (32 channels this time), then each axis turns the right way
    hover = 1000 + round(1000 * math.sqrt(9.81 / (4 * 1e-5)) / 900.0)
    for _ in range(30):
        ap.frame([hover] * 4, channels=32)

    def hold(pwm, n=25):
        return [ap.frame(pwm)["gyro"] for _ in range(n)]

    d = 60
    yaw = hold([hover + d, hover + d, hover - d, hover - d], 50)  # Motor1, 2 (CCW) up: nose right
    pitch = hold([hover + d, hover, hover + d, hover])  # front right and front left up: nose up
    roll = hold([hover + d, hover, hover, hover + d])  # front right and rear right up: left wing down
    assert yaw[-1][2] > yaw[0][2] + 0.03 and pitch[-1][1] > pitch[0][1] + 0.2 and roll[-1][0] < roll[0][0] - 0.2
    # a lower frame count: ArduPilot restarted; the flight starts over from the stand
    restarted = ap.frame([1000] * 4, count=0)
    ap.count = 1
    assert restarted["gyro"] == (0.0, 0.0, 0.0) and restarted["accel_body"] == (0.0, 0.0, -9.81)
    # the 1 s flight, to its end
    for _ in range(1000):
        ap.frame([hover] * 4)
    out, err = physics.communicate(timeout=30)
    assert physics.returncode == 0, err
    run = json.loads((tmp_path / "metrics.json").read_text())["runs"][0]
    assert run["controller"] == "ardupilot" and run["flight"]["steps"] == 1000 and run["flight"]["completed"]
    msgs = run["stack"]["messages"]
    assert msgs["repeats"] == 2 and msgs["restarts"] == 1 and msgs["bad"] == 2, msgs
    assert run["stack"]["ended_by"] == "the scenario's duration"
