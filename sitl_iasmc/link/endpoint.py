"""A MAVLink endpoint from any pymavlink URL (`udpin:`, `udpout:`, `udp:`, `tcp:`, `tcpin:`).

pymavlink's mavutil is the transport and nothing more: we send packed frames (several per datagram when
they belong together) and parse each received datagram whole with `DatagramParser`, never relying on
`recv_match` timeouts for simulation time.

Who may talk to a UDP endpoint (pymavlink would answer every address that ever sent it a byte):
- `udpout:` takes datagrams only from the address it sends to (a peer listening there answers from
  it); anything else is a foreign datagram: counted, dropped, never parsed.
- `udpin:` answers the senders of datagrams that decoded to MAVLink; bytes that do not decode never
  make an address a peer. With `single_peer` (the controller's link to its autopilot) one address is
  the peer; another takes over only after the peer has been silent for PEER_SILENT_S (a rebooted
  vehicle on a new port), and until then its datagrams are foreign.
Without signing, a sender that forges the peer's address can still be heard; signing is the defence.
"""

from __future__ import annotations

import select
import socket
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


PEER_SILENT_S = 1.0
CLIENT_EXPIRY_S = 10.0  # a multi-peer udpin: stop answering an address silent this long (one stays)


class EndpointError(RuntimeError):
    """An endpoint URL that cannot be opened; the message names the URL."""


NETWORK_SCHEMES = ("udpin:", "udpout:", "udp:", "udpbcast:", "tcpin:", "tcp:")


def check_url(url: str) -> None:
    """Refuse a network URL whose host:port is malformed, before pymavlink fails obscurely on it."""
    scheme = next((s for s in NETWORK_SCHEMES if url.startswith(s)), None)
    if scheme is None:
        if ":" not in url and not url.startswith("/dev/"):
            raise EndpointError(
                f"{url!r} is not a MAVLink URL (e.g. udpin:0.0.0.0:14540, udpout:127.0.0.1:14550, tcp:host:5760)"
            )
        return  # serial devices and the rest: pymavlink decides
    host, _, port = url[len(scheme) :].rpartition(":")
    if not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise EndpointError(f"{url!r}: expected {scheme}HOST:PORT with a port from 1 to 65535")


class Endpoint:
    def __init__(
        self,
        url: str,
        sysid: int,
        compid: int,
        signing_key: bytes | None = None,
        link_id: int = 0,
        single_peer: bool = False,
    ):
        self.url = url
        self.stream = url.startswith("tcp")  # a byte stream: keep the parser's state across reads
        check_url(url)
        if url.startswith("udpin:"):
            _refuse_if_bound(url)
        try:
            self.conn = mavutil.mavlink_connection(url, source_system=sysid, source_component=compid, dialect="common")
        except Exception as exc:  # noqa: BLE001 - pymavlink raises many kinds for a bad URL
            raise EndpointError(f"cannot open {url!r}: {exc}") from None
        self.mav = self.conn.mav
        self.signed = signing_key is not None
        if signing_key is not None:
            signing.enable(self.conn, signing_key, link_id)
        self.parser = DatagramParser(self.mav, signing_key)
        self.sent_datagrams = 0
        self.foreign_datagrams = 0
        conn = self.conn
        self.udp = isinstance(conn, mavutil.mavudp) and not conn.broadcast
        self.server = self.udp and conn.udp_server
        self.single_peer = single_peer
        self._clients: dict[tuple, float] = {}  # udpin: address -> when it last sent MAVLink
        self._expected: tuple | None = None  # udpout: the resolved address we send to
        if self.udp:
            _big_receive_buffer(conn.port)

    @property
    def local_address(self) -> str:
        """host:port this endpoint's socket is bound to (udpout: the ephemeral port peers answer to)."""
        try:
            host, port = (self.conn.port.getsockname() if self.udp else ("?", 0))[:2]
        except OSError:
            return "?"
        return f"{host}:{port}"

    @property
    def peer(self) -> tuple | None:
        """The address answered (udpin) or sent to (udpout), if known."""
        if self.server:
            return max(self._clients, key=self._clients.get) if self._clients else None
        return self._expected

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
            if self.udp:
                if not self._receive_datagram(msgs):
                    break
                fd = self.fileno()
                if not select.select([fd], [], [], 0.0)[0]:
                    break
                continue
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

    def _receive_datagram(self, msgs: list) -> bool:
        """One UDP datagram, filtered by who sent it (module docstring); False when none is waiting."""
        conn = self.conn
        try:
            data, addr = conn.port.recvfrom(65536)
        except OSError:  # nothing waiting, or an ICMP "port unreachable" from our last send
            return False
        if not self.server:
            if self._expected is None:
                self._expected = _resolve(conn.destination_addr)
            if self._expected is not None and addr != self._expected:
                self.foreign_datagrams += 1
                return True
            msgs += self.parser.parse(data)
            return True
        got = self.parser.parse(data)
        if not got:
            return True  # undecodable (counted by the parser): never a peer
        now = time.monotonic()
        clients = self._clients
        if addr not in clients:
            if self.single_peer and clients:
                if now - max(clients.values()) < PEER_SILENT_S:
                    self.foreign_datagrams += 1
                    return True
                clients.clear()  # the peer went silent: the newcomer takes over
            clients[addr] = now
            self._expire(now)
            conn.clients = set(clients)
        else:
            clients[addr] = now
        msgs += got
        return True

    def _expire(self, now: float) -> None:
        stale = [a for a, t in self._clients.items() if now - t > CLIENT_EXPIRY_S]
        for a in stale[: len(self._clients) - 1]:
            del self._clients[a]

    def close(self) -> None:
        try:
            self.conn.close()
        except OSError:
            pass


def _refuse_if_bound(url: str) -> None:
    """pymavlink binds udpin: with SO_REUSEADDR, so a second process on the same port would bind too and
    the two would silently split the traffic: try the port without it first."""
    host, _, port = url[len("udpin:") :].rpartition(":")
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        try:
            s.bind((host, int(port)))
        except OSError as exc:
            if exc.errno == 98:  # EADDRINUSE
                raise EndpointError(f"{url!r}: port {port} is already in use by another process") from None
            # other errors (a bad address, say) are pymavlink's to report


RCVBUF_BYTES = 4 << 20


def _big_receive_buffer(sock: socket.socket) -> None:
    """Room for a burst (a flood, a stalled loop) before the kernel drops datagrams: 4 MiB where
    allowed (SO_RCVBUFFORCE needs CAP_NET_ADMIN), else as much as net.core.rmem_max lets us."""
    try:
        sock.setsockopt(socket.SOL_SOCKET, 33, RCVBUF_BYTES)  # SO_RCVBUFFORCE (Linux)
    except OSError:
        try:
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RCVBUF_BYTES)
        except OSError:
            pass


def _resolve(addr: tuple) -> tuple | None:
    try:
        return (socket.gethostbyname(addr[0]), int(addr[1]))
    except OSError:
        return None  # not resolvable yet (a container still starting): try on the next datagram


def heartbeat(
    mav_type: int, autopilot: int, base_mode: int = 0, custom_mode: int = 0, status: int = MAV.MAV_STATE_ACTIVE
):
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


class Budget:
    """At most `count` events per `period_s` of wall clock: bounds what a flood can make a process say."""

    def __init__(self, count: int, period_s: float):
        self.count, self.period_s = count, period_s
        self._start, self._used = -period_s, 0

    def allow(self, now: float | None = None) -> bool:
        now = time.monotonic() if now is None else now
        if now - self._start >= self.period_s:
            self._start, self._used = now, 0
        self._used += 1
        return self._used <= self.count
