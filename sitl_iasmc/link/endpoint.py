"""A MAVLink endpoint from any pymavlink URL (`udpin:`, `udpout:`, `udp:`, `tcp:`, `tcpin:`).

pymavlink's mavutil is the transport and nothing more: we send packed frames (several per datagram when
they belong together) and parse each received datagram whole with `DatagramParser`, never relying on
`recv_match` timeouts for simulation time.
"""

from __future__ import annotations

import select
import time

from sitl_iasmc.link import signing
from sitl_iasmc.link.codec import DatagramParser
from sitl_iasmc.link.mavlink import MAV, mavutil


class Packet:
    """Frames packed for one datagram, with the messages they came from: a signed resend must be packed
    anew (a fresh signing timestamp), or the peer rightly rejects it as a replay."""

    __slots__ = ("msgs", "data", "sent")

    def __init__(self, msgs: tuple, data: bytes):
        self.msgs, self.data, self.sent = msgs, data, False


class EndpointError(RuntimeError):
    """An endpoint URL that cannot be opened; the message names the URL."""


NETWORK_SCHEMES = ("udpin:", "udpout:", "udp:", "udpbcast:", "tcpin:", "tcp:")


def check_url(url: str) -> None:
    """Refuse a network URL whose host:port is malformed, before pymavlink fails obscurely on it."""
    scheme = next((s for s in NETWORK_SCHEMES if url.startswith(s)), None)
    if scheme is None:
        if ":" not in url and not url.startswith("/dev/"):
            raise EndpointError(f"{url!r} is not a MAVLink URL (e.g. udpin:0.0.0.0:14540, udpout:127.0.0.1:14550, tcp:host:5760)")
        return  # serial devices and the rest: pymavlink decides
    host, _, port = url[len(scheme):].rpartition(":")
    if not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise EndpointError(f"{url!r}: expected {scheme}HOST:PORT with a port from 1 to 65535")


class Endpoint:
    def __init__(self, url: str, sysid: int, compid: int, signing_key: bytes | None = None, link_id: int = 0):
        self.url = url
        self.stream = url.startswith("tcp")  # a byte stream: keep the parser's state across reads
        check_url(url)
        try:
            self.conn = mavutil.mavlink_connection(url, source_system=sysid, source_component=compid, dialect="common")
        except Exception as exc:  # noqa: BLE001 - pymavlink raises many kinds for a bad URL
            raise EndpointError(f"cannot open {url!r}: {exc}") from None
        self.mav = self.conn.mav
        self.signed = signing_key is not None
        if signing_key is not None:
            signing.enable(self.conn, signing_key, link_id)
        self.parser = DatagramParser(self.mav)
        self.sent_datagrams = 0

    def fileno(self) -> int:
        return self.conn.fd  # mavutil keeps it current (a tcpin: server swaps in the accepted socket)

    def pack(self, *msgs) -> Packet:
        """Frames for msgs, one sequence number each, concatenated (one datagram)."""
        return Packet(msgs, self._frames(msgs))

    def _frames(self, msgs) -> bytes:
        out = bytearray()
        mav = self.mav
        if self.signed:
            signing.catch_up(mav)
        for m in msgs:
            out += m.pack(mav)
            mav.seq = (mav.seq + 1) % 256
        return bytes(out)

    def send(self, *msgs) -> Packet:
        packet = self.pack(*msgs)
        self.write(packet)
        return packet

    def write(self, packet: Packet | bytes) -> None:
        """Send a packet (unsigned: its bytes, the same on a resend; signed: packed now, so its signing
        timestamp is newer than anything sent before it, or the peer drops it as a replay), or raw bytes."""
        if isinstance(packet, Packet):
            if self.signed:
                packet.data = self._frames(packet.msgs)
            packet.sent = True
            data = packet.data
        else:
            data = packet
        self.conn.write(data)
        self.sent_datagrams += 1

    def receive(self, timeout_s: float = 0.0, spin_s: float = 0.0) -> list:
        """Messages from every datagram waiting now, or arriving within timeout_s.

        spin_s > 0 polls without sleeping for that long first: waking a process blocked in select()
        costs about 100 us here, more than a lockstep step's whole computation."""
        fd = self.fileno()
        ready = select.select([fd], [], [], 0.0)[0]
        if not ready and spin_s > 0.0:
            end = time.perf_counter() + min(spin_s, timeout_s)
            while not ready and time.perf_counter() < end:
                ready = select.select([fd], [], [], 0.0)[0]
        if not ready:
            ready = select.select([fd], [], [], max(0.0, timeout_s - spin_s))[0]
        if not ready:
            return []
        msgs = []
        while True:
            try:
                data = self.conn.recv(65536) if self.stream else self.conn.recv()
            except OSError:
                break
            if not data:
                break
            if self.stream:
                try:
                    msgs += self.mav.parse_buffer(data) or []
                except Exception as exc:  # noqa: BLE001 - count, never crash on network input
                    self.parser.stats.note(str(exc))
            else:
                msgs += self.parser.parse(data)
            fd = self.fileno()
            if not select.select([fd], [], [], 0.0)[0]:
                break
        return msgs

    def close(self) -> None:
        try:
            self.conn.close()
        except OSError:
            pass


def heartbeat(mav_type: int, autopilot: int, base_mode: int = 0, custom_mode: int = 0, status: int = MAV.MAV_STATE_ACTIVE):
    return MAV.MAVLink_heartbeat_message(mav_type, autopilot, base_mode, custom_mode, status, 3)


def statustext(text: str, severity: int = MAV.MAV_SEVERITY_INFO):
    return MAV.MAVLink_statustext_message(severity, text.encode()[:50], 0, 0)


class Every:
    """A wall-clock cadence: `due()` is true once per period."""

    def __init__(self, period_s: float):
        self.period_s = period_s
        self._next = 0.0

    def due(self, now: float | None = None) -> bool:
        now = time.monotonic() if now is None else now
        if now >= self._next:
            self._next = now + self.period_s
            return True
        return False
