"""The health port: a process's MAVLink heartbeat, on request, for a container HEALTHCHECK.

A process started with `--health URL` (or with SITL_IASMC_HEALTH set, as the Docker image does) opens
one more endpoint, normally `udpin:127.0.0.1:14600`, and answers every HEARTBEAT that arrives there with
its own current heartbeat: the one its main loop sends to its peers (type, mode, armed, system state).
It is polled from that main loop, so a hung loop stops answering, and it is a port of its own, so a
probe never becomes the peer of a flight link. It handles HEARTBEAT only: nothing sent there is applied.
`sitl-iasmc probe` is the other end.
"""

from __future__ import annotations

import time

from sitl_iasmc.cadence import Every
from sitl_iasmc.link.endpoint import Endpoint, EndpointError, lookup
from sitl_iasmc.link.mavlink import GCS_SYSID, MAV
from sitl_iasmc.link.ports import DEFAULT_PROBE_URL, HEALTH_ENV, HEALTH_URL, default_url
from sitl_iasmc.messages import Heartbeat

POLL_S = 0.1
PROBE_COMPID = MAV.MAV_COMP_ID_ONBOARD_COMPUTER4  # not a component any of our processes talks to


class HealthPort:
    def __init__(self, url: str, sysid: int, compid: int):
        if not url.startswith("udpin:"):
            raise EndpointError(
                f"--health {url!r}: the health port listens: udpin:HOST:PORT (e.g. {HEALTH_URL})"
                + (f" (from ${HEALTH_ENV})" if url == default_url() else "")
            )
        self.ep = Endpoint(url, sysid, compid)
        self._every = Every(POLL_S)
        self.answered = 0

    def poll(self, beat, now: float) -> None:
        """Answer waiting probes with beat(), the process's current Heartbeat; cheap when none wait."""
        if not self._every.due(now):
            return
        for m in self.ep.receive(0.0):
            if m.get_type() == "HEARTBEAT":
                self.ep.send(beat())
                self.answered += 1

    def close(self) -> None:
        self.ep.close()


STATE_NAMES = {
    getattr(MAV, n): n[len("MAV_STATE_") :]
    for n in dir(MAV)
    if n.startswith("MAV_STATE_") and n != "MAV_STATE_ENUM_END"
}
TYPE_NAMES = {
    MAV.MAV_TYPE_QUADROTOR: "vehicle",
    MAV.MAV_TYPE_ONBOARD_CONTROLLER: "controller",
    MAV.MAV_TYPE_GCS: "ground station",
}


def probe(url: str = DEFAULT_PROBE_URL, timeout_s: float = 3.0) -> tuple[bool, str]:
    """Ask the process behind url for its heartbeat. Healthy: one arrives within timeout_s and its
    system state is not CRITICAL or EMERGENCY (the vehicle's failsafe). Returns (healthy, one line)."""
    host = url.split(":")[1] if url.count(":") >= 2 else ""
    if lookup(host) is None:  # a probe is one shot: a name that does not resolve now is an answer
        raise EndpointError(f"--connect {url!r}: cannot resolve {host!r}") from None
    ep = Endpoint(url, GCS_SYSID, PROBE_COMPID)
    try:
        ask = Heartbeat(MAV.MAV_TYPE_GCS, MAV.MAV_AUTOPILOT_INVALID)
        deadline = time.monotonic() + timeout_s
        resend = Every(0.5)
        while time.monotonic() < deadline:
            if resend.due(time.monotonic()):
                ep.send(ask)
            for m in ep.receive(0.05):
                if m.get_type() != "HEARTBEAT":
                    continue
                state = STATE_NAMES.get(m.system_status, str(m.system_status))
                armed = bool(m.base_mode & MAV.MAV_MODE_FLAG_SAFETY_ARMED)
                who = TYPE_NAMES.get(m.type, f"MAV_TYPE {m.type}")
                line = f"{who} {m.get_srcSystem()}:{m.get_srcComponent()} heartbeat: state {state}{', armed' if armed else ''}"
                return m.system_status not in (MAV.MAV_STATE_CRITICAL, MAV.MAV_STATE_EMERGENCY), line
        return False, f"no heartbeat from {url} within {timeout_s:g} s"
    finally:
        ep.close()
