"""Every default port and URL, in one place. Like PX4 SITL: the vehicle sends offboard traffic to
127.0.0.1:14540 and ground-station traffic to 127.0.0.1:14550; the controller listens on 14540 (PX4's
offboard API port), the ground station on 14550 (QGC's port). Every one is a pymavlink URL flag, so
tests run on free ephemeral ports in parallel.
"""

from __future__ import annotations

import os

OFFBOARD_PORT = 14540
GCS_PORT = 14550
HEALTH_PORT = 14600

VEHICLE_OFFBOARD_URL = f"udpout:127.0.0.1:{OFFBOARD_PORT}"  # vehicle --offboard
VEHICLE_GCS_URL = f"udpout:127.0.0.1:{GCS_PORT}"  # vehicle --gcs, controller --gcs
CONTROLLER_CONNECT_URL = f"udpin:0.0.0.0:{OFFBOARD_PORT}"  # controller --connect
GCS_LISTEN_URL = f"udpin:0.0.0.0:{GCS_PORT}"  # gcs --listen, param --connect
HEALTH_URL = f"udpin:127.0.0.1:{HEALTH_PORT}"  # what the Docker image sets $SITL_IASMC_HEALTH to
PROBE_URL = f"udpout:127.0.0.1:{HEALTH_PORT}"  # probe --connect
DEFAULT_PROBE_URL = PROBE_URL
HEALTH_ENV = "SITL_IASMC_HEALTH"  # --health's default (every command's parser reads it: no pymavlink here)

# The ground station also serves local clients (`sitl-iasmc param`, another tool) on the next port, on
# loopback, and relays between them and what it listens to, as MAVProxy's --out does: so a parameter
# client can tune while the ground station records.
CLIENTS_PORT_OFFSET = 1


def _host_port(url: str) -> tuple[str, int] | None:
    scheme, _, rest = url.partition(":")
    host, _, port = rest.rpartition(":")
    if not scheme or not port.isdigit():
        return None
    return host, int(port)


def clients_url(listen_url: str) -> str | None:
    """Where a ground station listening on listen_url serves local clients: udpin on loopback, the listen
    port + 1 (14551 for the default 14550). None for a listen URL without a UDP port."""
    if not listen_url.startswith(("udpin:", "udp:")):
        return None
    hp = _host_port(listen_url)
    if hp is None or hp[1] + CLIENTS_PORT_OFFSET > 65535:
        return None
    return f"udpin:127.0.0.1:{hp[1] + CLIENTS_PORT_OFFSET}"


def via_ground_station(listen_url: str) -> str | None:
    """The udpout URL a client uses to reach the ground station that holds listen_url."""
    url = clients_url(listen_url)
    return None if url is None else "udpout:" + url[len("udpin:") :]


def default_url() -> str | None:
    """--health's default: the environment's, else none."""
    return os.environ.get(HEALTH_ENV) or None


def probe_default() -> str:
    """probe --connect's default: the address the environment's health port listens on, else
    DEFAULT_PROBE_URL (udpin:0.0.0.0:P is probed at 127.0.0.1:P)."""
    url = default_url()
    if not url or not url.startswith("udpin:"):
        return DEFAULT_PROBE_URL
    host, _, port = url[len("udpin:") :].rpartition(":")
    return f"udpout:{'127.0.0.1' if host in ('0.0.0.0', '') else host}:{port}"
