"""What a URL flag accepts, checked before pymavlink sees it (link/endpoint.py, link/ports.py)."""

import pytest

from sitl_iasmc.link import ports
from sitl_iasmc.link.endpoint import EndpointError, check_listen_url, check_url


@pytest.mark.parametrize(
    "url",
    ["udpin:0.0.0.0:14540", "udpout:127.0.0.1:14550", "udp:localhost:1", "tcp:controller:5760", "tcpin:0.0.0.0:5760"]
    + ["/dev/ttyACM0", "COM3"],
)
def test_mavlink_urls_pass(url):
    check_url(url)


@pytest.mark.parametrize(
    "url, words",
    [
        ("foo://bar", "is not a MAVLink URL"),
        ("flight.tlog", "is not a MAVLink URL"),
        ("/dev/ttyUSB0:57600", "is not a MAVLink URL"),  # pymavlink would take it for a UDP address
        ("udpout://127.0.0.1:14550", "expected udpout:HOST:PORT"),
        ("udpin:0.0.0.0:99999", "a port from 1 to 65535"),
        ("udpout:127.0.0.1", "expected udpout:HOST:PORT"),
        ("tcp::5760", "expected tcp:HOST:PORT"),
    ],
)
def test_anything_else_is_refused_naming_it(url, words):
    with pytest.raises(EndpointError, match=words) as err:
        check_url(url)
    assert repr(url) in str(err.value)


def test_a_listening_process_refuses_udpout():
    check_listen_url("udpin:0.0.0.0:14550", "--listen", ports.GCS_LISTEN_URL)
    check_listen_url("tcp:127.0.0.1:5760", "--listen", ports.GCS_LISTEN_URL)  # a GCS may dial a TCP autopilot
    with pytest.raises(EndpointError, match="--listen 'udpout:127.0.0.1:14550': this process listens: udpin:"):
        check_listen_url("udpout:127.0.0.1:14550", "--listen", ports.GCS_LISTEN_URL)


def test_the_ground_stations_client_port_is_beside_its_listen_port():
    assert ports.clients_url(ports.GCS_LISTEN_URL) == "udpin:127.0.0.1:14551"
    assert ports.via_ground_station("udpin:0.0.0.0:14550") == "udpout:127.0.0.1:14551"
    assert ports.clients_url("udpin:127.0.0.1:40000") == "udpin:127.0.0.1:40001"
    assert ports.clients_url("tcpin:0.0.0.0:5760") is None and ports.clients_url("udpin:0.0.0.0:65535") is None
