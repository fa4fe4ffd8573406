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

import ipaddress
import logging
import select
import socket
import time

from sitl_iasmc.link import signing
from sitl_iasmc.link.codec import DatagramParser, decode, encode
from sitl_iasmc.link.mavlink import mavutil
from sitl_iasmc.link.spin import Spinner

log = logging.getLogger("link")


class Packet:
    """Frames packed for one datagram, with the messages they came from: a signed resend must be packed
    anew (a fresh signing timestamp), or the peer rightly rejects it as a replay."""

    __slots__ = ("msgs", "data")

    def __init__(self, msgs: tuple, data: bytes):
        self.msgs, self.data = msgs, data


PEER_SILENT_S = 1.0
CLIENT_EXPIRY_S = 10.0  # a multi-peer udpin: stop answering an address silent this long (one stays)


class EndpointError(RuntimeError):
    """An endpoint URL that cannot be opened; the message names the URL."""


class PortInUse(EndpointError):
    """A udpin: port another process holds."""


NETWORK_SCHEMES = ("udpin:", "udpout:", "udp:", "udpbcast:", "tcpin:", "tcp:")
URL_EXAMPLES = "e.g. udpin:0.0.0.0:14540, udpout:127.0.0.1:14550, tcp:HOST:5760, or a serial device /dev/ttyACM0"


def check_url(url: str) -> None:
    """Refuse what is not a MAVLink URL, or a network URL whose host:port is malformed, before pymavlink
    fails obscurely on it (`foo://bar` made it say `invalid literal for int()`)."""
    scheme = next((s for s in NETWORK_SCHEMES if url.startswith(s)), None)
    if scheme is None:
        if not _serial_device(url):
            raise EndpointError(f"{url!r} is not a MAVLink URL ({URL_EXAMPLES})")
        return
    host, _, port = url[len(scheme) :].rpartition(":")
    if not host or not port.isdigit() or not 0 < int(port) < 65536 or "/" in host:
        raise EndpointError(f"{url!r}: expected {scheme}HOST:PORT with a port from 1 to 65535")


def _serial_device(url: str) -> bool:
    """A serial port as pymavlink opens one (/dev/ttyACM0, COM3; with a ':' it would take it for UDP)."""
    if ":" in url:
        return False
    return url.startswith("/dev/") or (url.upper().startswith("COM") and url[3:].isdigit())


def check_listen_url(url: str, flag: str, example: str) -> None:
    """A process that listens (the ground station): refuse udpout:, which would hear only the one address
    it sends to."""
    check_url(url)
    if url.startswith(("udpout:", "udpbcast:")):
        raise EndpointError(f"{flag} {url!r}: this process listens: udpin:HOST:PORT (e.g. {example})")


RESOLVE_WAIT_S = 2.0  # a host name that does not resolve within this long is refused ...
RESOLVE_RETRY_S = 1.0  # ... unless a container start makes that normal: then retried this often
RESOLVE_WARN_S = 30.0


def _may_resolve_later(host: str) -> bool:
    """A bare name (`controller`) is what containers on one network call each other, and it resolves only
    once that container runs; a dotted name that does not resolve is a mistake."""
    return "." not in host and host != "localhost"


def lookup(host: str) -> str | None:
    """host's IPv4 address, or None when it does not resolve (a label over 63 characters is refused by
    the IDNA codec before any lookup: a UnicodeError, not an OSError)."""
    try:
        return socket.gethostbyname(host)
    except (OSError, UnicodeError):
        return None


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
        self.spinner = Spinner()
        self.stream = url.startswith("tcp")  # a byte stream: keep the parser's state across reads
        check_url(url)
        if url.startswith("udpin:"):
            _refuse_if_bound(url)
        if url.startswith("tcp:"):
            _refuse_if_unresolvable(url)
        try:
            self.conn = mavutil.mavlink_connection(url, source_system=sysid, source_component=compid, dialect="common")
        except Exception as exc:  # noqa: BLE001 - pymavlink raises many kinds for a bad URL
            raise EndpointError(f"cannot open {url!r}: {exc}") from None
        self.mav = self.conn.mav
        self.signed = signing_key is not None
        if signing_key is not None:
            try:
                signing.enable(self.conn, signing_key, link_id)
            except ValueError as exc:  # the lag knob (link/signing.py)
                self.close()
                raise EndpointError(str(exc)) from None
        self.parser = DatagramParser(self.mav, signing_key)
        self.sent_datagrams = 0
        self.foreign_datagrams = 0
        conn = self.conn
        self.udp = isinstance(conn, mavutil.mavudp) and not conn.broadcast
        self.server = self.udp and conn.udp_server
        self.single_peer = single_peer
        self._clients: dict[tuple, float] = {}  # udpin: address -> when it last sent MAVLink
        self._expected: tuple | None = None  # udpout: the resolved address we send to
        self.unsent_datagrams = 0  # udpout to a host that does not resolve yet
        self._unresolved_since: float | None = None
        self._next_lookup = self._next_warning = 0.0
        if self.udp:
            _big_receive_buffer(conn.port)
            if not self.server:
                self._resolve_destination()

    def _resolve_destination(self) -> None:
        """Resolve a udpout host once, now: pymavlink would look it up on every send and, when that fails,
        drop every datagram without a word."""
        host, port = self.conn.destination_addr
        try:
            ipaddress.ip_address(host)
            self._expected = (host, int(port))
            return
        except ValueError:
            pass
        deadline = time.monotonic() + RESOLVE_WAIT_S
        while (ip := lookup(host)) is None and time.monotonic() < deadline and not _may_resolve_later(host):
            time.sleep(0.25)
        if ip is not None:
            self._use_address(ip, int(port))
            return
        if not _may_resolve_later(host):
            self.close()
            raise EndpointError(f"{self.url!r}: host {host!r} does not resolve (no such name?)")
        now = time.monotonic()
        self._unresolved_since, self._next_lookup, self._next_warning = now, now + RESOLVE_RETRY_S, now + RESOLVE_WARN_S
        log.warning(
            "%s: host %r does not resolve yet: nothing is sent there until it does; retrying every %g s "
            "(normal while the container of that name starts)",
            self.url,
            host,
            RESOLVE_RETRY_S,
        )

    def _use_address(self, ip: str, port: int) -> None:
        self.conn.destination_addr = (ip, port)
        self.conn.resolved_destination_addr = ip  # pymavlink's own lookup then never runs
        self._expected = (ip, port)

    def _still_unresolved(self) -> bool:
        """Retry the lookup on its cadence; True while there is still no address to send to."""
        now = time.monotonic()
        if now < self._next_lookup:
            return True
        self._next_lookup = now + RESOLVE_RETRY_S
        host, port = self.conn.destination_addr
        ip = lookup(host)
        if ip is None:
            if now >= self._next_warning:
                self._next_warning = now + RESOLVE_WARN_S
                log.warning(
                    "%s: host %r still does not resolve after %.0f s", self.url, host, now - self._unresolved_since
                )
            return True
        log.info("%s: %r resolved to %s after %.1f s", self.url, host, ip, now - self._unresolved_since)
        self._use_address(ip, int(port))
        self._unresolved_since = None
        return False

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

    def pack(self, *items) -> Packet:
        """Frames for items (typed messages, sitl_iasmc/messages.py, or MAVLink messages), one sequence
        number each, concatenated (one datagram)."""
        msgs = tuple(encode(i) for i in items)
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

    def send(self, *items) -> Packet:
        packet = self.pack(*items)
        self.write(packet)
        return packet

    def write(self, packet: Packet | bytes) -> None:
        """Send a packet (unsigned: its bytes, the same on a resend; signed: packed now, so its signing
        timestamp is newer than anything sent before it, or the peer drops it as a replay), or raw bytes."""
        if isinstance(packet, Packet):
            if self.signed:
                packet.data = self._frames(packet.msgs)
            data = packet.data
        else:
            data = packet
        if self._unresolved_since is not None and self._still_unresolved():
            self.unsent_datagrams += 1
            return
        self.conn.write(data)
        self.sent_datagrams += 1

    def receive(self, timeout_s: float = 0.0, spin_s: float = 0.0) -> list:
        """Messages from every datagram waiting now, or arriving within timeout_s.

        spin_s > 0 polls for that long first, where the cores are free (link/spin.py)."""
        fd = self.fileno()
        ready = select.select([fd], [], [], 0.0)[0]
        waited = 0.0
        if not ready and spin_s > 0.0:
            start = time.perf_counter()
            ready = self.spinner.poll(fd, min(spin_s, timeout_s))
            waited = time.perf_counter() - start
        if not ready:
            ready = select.select([fd], [], [], max(0.0, timeout_s - waited))[0]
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

    def receive_typed(self, timeout_s: float = 0.0, spin_s: float = 0.0) -> list:
        """receive(), each message as its typed dataclass (link/codec.decode)."""
        return [decode(m) for m in self.receive(timeout_s, spin_s)]

    def receive_frames(self, timeout_s: float = 0.0) -> list[tuple[object, bytes]]:
        """receive(), each message as (typed dataclass, its raw frame): for recorders and relays."""
        return [(decode(m), bytes(m.get_msgbuf())) for m in self.receive(timeout_s)]

    def _receive_datagram(self, msgs: list) -> bool:
        """One UDP datagram, filtered by who sent it (module docstring); False when none is waiting."""
        conn = self.conn
        try:
            data, addr = conn.port.recvfrom(65536)
        except OSError:  # nothing waiting, or an ICMP "port unreachable" from our last send
            return False
        if not self.server:
            if self._expected is None or addr != self._expected:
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


def _refuse_if_unresolvable(url: str) -> None:
    """tcp: to a dotted name that does not resolve: say so at once (pymavlink retries, then says less)."""
    host = url[len("tcp:") :].rpartition(":")[0]
    try:
        ipaddress.ip_address(host)
        return
    except ValueError:
        pass
    if lookup(host) is None and not _may_resolve_later(host):
        raise EndpointError(f"{url!r}: host {host!r} does not resolve (no such name?)")


def _refuse_if_bound(url: str) -> None:
    """pymavlink binds udpin: with SO_REUSEADDR, so a second process on the same port would bind too and
    the two would silently split the traffic: try the port without it first."""
    host, _, port = url[len("udpin:") :].rpartition(":")
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        try:
            s.bind((host, int(port)))
        except OSError as exc:
            if exc.errno == 98:  # EADDRINUSE
                raise PortInUse(f"{url!r}: port {port} is already in use by another process") from None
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
