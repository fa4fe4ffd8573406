"""`sitl-iasmc faults`: a real UDP relay between two MAVLink endpoints, with seeded faults each way.

    vehicle --udpout--> [listen] relay [forward] --udpout--> controller (udpin)

The relay binds the listen address, remembers who sends to it (the listen-side peer), and forwards
every datagram to the forward address from a socket of its own; what comes back from the forward
address goes to the listen-side peer from the listen socket, so each side sees its peer's address
where it expects it. Datagrams from any other address are counted and dropped. Faults are applied
per datagram by `link/faults.py`; the relay never parses MAVLink (a corrupted frame stays corrupted).
"""

from __future__ import annotations

import heapq
import json
import logging
import select
import signal
import socket
import time
from pathlib import Path

from sitl_iasmc.link.endpoint import EndpointError, check_url, lookup
from sitl_iasmc.link.faults import DIRECTIONS, FaultPlan, models

log = logging.getLogger("faults")

SUMMARY_S = 5.0


class RelayError(RuntimeError):
    """A listen or forward URL the relay cannot use; the message names it."""


def _address(url: str, scheme: str, flag: str) -> tuple[str, int]:
    if not url.startswith(scheme):
        raise RelayError(f"{flag} {url!r}: the relay takes {scheme}HOST:PORT here")
    try:
        check_url(url)
    except EndpointError as exc:
        raise RelayError(f"{flag} {exc}") from None
    host, _, port = url[len(scheme) :].rpartition(":")
    if (ip := lookup(host)) is None:
        raise RelayError(f"{flag} {url!r}: cannot resolve {host!r}")
    return ip, int(port)


class Relay:
    def __init__(self, listen_url: str, forward_url: str, plan: FaultPlan, stats_path: Path | None = None):
        self.listen_addr = _address(listen_url, "udpin:", "--listen")
        self.forward_addr = _address(forward_url, "udpout:", "--forward")
        self.plan, self.stats_path = plan, stats_path
        self.listen = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.forward = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.listen.bind(self.listen_addr)
        except OSError as exc:
            raise RelayError(f"--listen {listen_url!r}: cannot bind ({exc.strerror})") from None
        self.forward.bind(("0.0.0.0", 0))
        for s in (self.listen, self.forward):
            s.setblocking(False)
            s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
        self.models = models(plan)
        self.peer: tuple[str, int] | None = None  # the listen side's sender
        self.foreign = 0
        self.unroutable = 0  # back-direction datagrams before the listen side has sent anything
        self._queue: list[tuple[float, int, str, bytes]] = []  # (release time, order, direction, bytes)
        self._order = 0
        self.stop = False

    def _push(self, direction: str, releases) -> None:
        for at, data in releases:
            heapq.heappush(self._queue, (at, self._order, direction, data))
            self._order += 1

    def _send(self, direction: str, data: bytes) -> None:
        try:
            if direction == "fwd":
                self.forward.sendto(data, self.forward_addr)
            elif self.peer is not None:
                self.listen.sendto(data, self.peer)
            else:
                self.unroutable += 1
                return
        except OSError:  # the other side is not listening (yet): like a lost datagram
            pass
        self.models[direction].counts.sent += 1

    def _receive(self, sock: socket.socket, now: float) -> None:
        while True:
            try:
                data, addr = sock.recvfrom(65536)
            except OSError:
                return
            if sock is self.listen:
                if self.peer != addr:
                    if self.peer is not None:
                        log.info("listen side now %s:%d (was %s:%d)", *addr, *self.peer)
                    self.peer = addr
                direction = "fwd"
            elif addr == self.forward_addr:
                direction = "back"
            else:
                self.foreign += 1
                continue
            model = self.models[direction]
            if model.spec.clean:
                model.counts.received += 1
                self._send(direction, data)
            else:
                self._push(direction, model.admit(data, now))

    def stats(self) -> dict:
        return {
            "plan": {"fwd": vars(self.plan.fwd), "back": vars(self.plan.back), "seed": self.plan.seed},
            **{d: vars(self.models[d].counts) for d in DIRECTIONS},
            "foreign_datagrams": self.foreign,
            "unroutable": self.unroutable,
            "undelivered": len(self._queue) + sum(m.holding for m in self.models.values()),  # delayed when it stopped
        }

    def summary(self) -> str:
        parts = []
        for d in DIRECTIONS:
            c = self.models[d].counts
            parts.append(
                f"{d}: {c.received} in, {c.sent} out, {c.dropped} lost, {c.duplicated} dup, {c.reordered} reordered, "
                f"{c.corrupted} corrupted, {c.delayed} delayed"
            )
        pending = len(self._queue) + sum(m.holding for m in self.models.values())
        return (
            "; ".join(parts)
            + (f"; {self.foreign} foreign" if self.foreign else "")
            + (f"; {pending} still delayed (not sent)" if pending else "")
        )

    def _on_sigterm(self, *_) -> None:
        log.info("SIGTERM: stopping")
        self.stop = True

    def run(self, duration_s: float = 0.0) -> int:
        signal.signal(signal.SIGTERM, self._on_sigterm)
        log.info("relay %s:%d -> %s:%d, %s", *self.listen_addr, *self.forward_addr, self.plan.describe())
        started = last_summary = time.monotonic()
        last_line = ""
        try:
            while not self.stop:
                now = time.monotonic()
                if duration_s > 0 and now - started >= duration_s:
                    break
                while self._queue and self._queue[0][0] <= now:
                    _, _, direction, data = heapq.heappop(self._queue)
                    self._send(direction, data)
                for d in DIRECTIONS:
                    self._push(d, self.models[d].release_held(now, force=False))
                holding = any(m.holding for m in self.models.values())
                wait = 0.1 if not self._queue else max(0.0, self._queue[0][0] - now)
                if holding:
                    wait = min(wait, 0.01)
                ready = select.select([self.listen, self.forward], [], [], wait)[0]
                now = time.monotonic()
                for sock in ready:
                    self._receive(sock, now)
                if now - last_summary >= SUMMARY_S:
                    last_summary = now
                    line = self.summary()
                    if line != last_line:  # an idle relay says nothing new
                        log.info("%s", line)
                        last_line = line
        except KeyboardInterrupt:
            log.info("interrupted")
        finally:
            log.info("done: %s", self.summary())
            if self.stats_path is not None:
                self.stats_path.parent.mkdir(parents=True, exist_ok=True)
                self.stats_path.write_text(json.dumps(self.stats(), indent=2) + "\n")
            self.listen.close()
            self.forward.close()
        return 0
