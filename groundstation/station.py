"""The ground-station process: listens (QGC's port 14550 by default), heartbeats as a GCS, tracks every
source by (sysid, compid), and records everything it receives to a .tlog.

It also serves local clients, as MAVProxy's --out does: on loopback, at the listen port + 1 (14551) by
default, it relays every frame between them and what it listens to, unchanged (signatures included). So
`sitl-iasmc param` tunes through a running ground station, which keeps recording (the clients' own
messages go into the tlog too).

A STATUSTEXT that repeats its source's previous one is not a new event: the dashboard shows it once with
a count ("(x3)") and moves it to the bottom, and the log has its first time only (the tlog keeps every
copy).

A .tlog is the standard MAVProxy/QGC telemetry log: per message an 8-byte big-endian timestamp
(microseconds since the Unix epoch) and the raw MAVLink frame. It is flushed at least every 50 ms, so
a SIGKILL loses at most that much, and a cut file still parses up to its last whole record.
"""

from __future__ import annotations

import collections
import dataclasses
import logging
import signal
import struct
import time
from pathlib import Path

from sitl_iasmc.cadence import Every
from sitl_iasmc.link import ports
from sitl_iasmc.link.endpoint import CLIENT_EXPIRY_S, Endpoint, EndpointError, check_listen_url
from sitl_iasmc.link.health import HealthPort
from sitl_iasmc.mavconst import (
    GCS_COMPID,
    GCS_SYSID,
    MAV_AUTOPILOT_INVALID,
    MAV_AUTOPILOT_PX4,
    MAV_STATE_CRITICAL,
    MAV_TYPE_GCS,
    MAV_TYPE_ONBOARD_CONTROLLER,
    MAV_TYPE_QUADROTOR,
    PX4_AUTO_SUB_MODE_LAND,
    PX4_MAIN_MODE_AUTO,
    PX4_MAIN_MODES,
)
from sitl_iasmc.messages import Heartbeat, StatusText

log = logging.getLogger("gcs")

TLOG_FLUSH_S = 0.05
RATE_WINDOW_S = 2.0
LOST_S = 3.0  # a source silent this long is shown as lost
RELAY_CHUNK_BYTES = 8192  # frames relayed to a client, packed into loopback datagrams of at most this size
HEARTBEAT = Heartbeat(MAV_TYPE_GCS, MAV_AUTOPILOT_INVALID)
AUTO = "auto"  # StationOptions.clients_url: derived from the listen URL (link/ports.py)


class TlogWriter:
    def __init__(self, path: Path):
        self.path = path
        path.parent.mkdir(parents=True, exist_ok=True)
        self._f = open(path, "ab")  # noqa: SIM115 - flushed on a cadence, closed in close()
        self._flush = Every(TLOG_FLUSH_S)
        self.records = 0

    def write(self, frame: bytes) -> None:
        self._f.write(struct.pack(">Q", int(time.time() * 1e6)) + frame)
        self.records += 1
        self.flush_if_due()

    def flush_if_due(self) -> None:
        """Called from the loop too, so records are on disk within 50 ms even when traffic stops."""
        if self._flush.due(time.monotonic()):
            self._f.flush()

    def close(self) -> None:
        self._f.flush()
        self._f.close()


@dataclasses.dataclass
class Source:
    """What the ground station knows about one (sysid, compid)."""

    sysid: int
    compid: int
    mav_type: int | None = None
    last_heard: float = 0.0
    last_heartbeat: float = 0.0
    armed: bool = False
    mode: str = "?"
    system_status: int = 0
    arrivals: dict[str, collections.deque] = dataclasses.field(default_factory=dict)
    latest: dict[str, object] = dataclasses.field(default_factory=dict)

    def heard(self, msg, now: float) -> None:
        """msg: a typed message (sitl_iasmc/messages.py)."""
        kind = msg.kind
        self.last_heard = now
        q = self.arrivals.setdefault(kind, collections.deque())
        q.append(now)
        while q and now - q[0] > RATE_WINDOW_S:
            q.popleft()
        self.latest[kind] = msg
        if isinstance(msg, Heartbeat):
            self.last_heartbeat = now
            self.mav_type = msg.mav_type
            self.armed = msg.armed
            self.system_status = msg.system_status
            if msg.custom_mode_enabled and msg.autopilot == MAV_AUTOPILOT_PX4:
                main = msg.px4_main_mode
                land = main == PX4_MAIN_MODE_AUTO and msg.px4_sub_mode == PX4_AUTO_SUB_MODE_LAND
                self.mode = PX4_MAIN_MODES.get(main, str(main)) + (".LAND" if land else "")
            else:
                self.mode = "-"

    def rate_hz(self, kind: str, now: float) -> float:
        q = self.arrivals.get(kind)
        if not q:
            return 0.0
        while q and now - q[0] > RATE_WINDOW_S:
            q.popleft()
        return len(q) / RATE_WINDOW_S

    @property
    def failsafe(self) -> bool:
        return self.system_status == MAV_STATE_CRITICAL

    @property
    def name(self) -> str:
        kind = {MAV_TYPE_QUADROTOR: "vehicle", MAV_TYPE_ONBOARD_CONTROLLER: "controller", MAV_TYPE_GCS: "gcs"}
        return kind.get(self.mav_type, "?")


@dataclasses.dataclass
class StationOptions:
    listen_url: str = ports.GCS_LISTEN_URL
    tlog: Path | None = None
    headless: bool = False
    duration_s: float = 0.0  # 0: until stopped
    signing_key: bytes | None = None
    health_url: str | None = None  # answers probes' heartbeats (link/health.py)
    # where local clients connect (link/ports.py); AUTO: the listen port + 1 if free (if taken, said and
    # skipped); None: nowhere; a URL: there, or an error
    clients_url: str | None = AUTO


class GroundStation:
    def __init__(self, opts: StationOptions):
        self.opts = opts
        check_listen_url(opts.listen_url, "--listen", ports.GCS_LISTEN_URL)
        self.ep = Endpoint(opts.listen_url, GCS_SYSID, GCS_COMPID, opts.signing_key, link_id=5)
        self.clients = self._open_clients(opts)
        self.tlog = TlogWriter(opts.tlog) if opts.tlog else None
        self.health = HealthPort(opts.health_url, GCS_SYSID, GCS_COMPID) if opts.health_url else None
        self.sources: dict[tuple[int, int], Source] = {}
        # [t since start, sysid, compid, text, times heard in a row], the latest last
        self.statustext: collections.deque[list] = collections.deque(maxlen=12)
        self._last_text: dict[tuple[int, int], list] = {}  # each source's latest entry
        self.stop = False
        self.started = time.monotonic()
        self.messages = 0
        self.relayed_to_clients = self.relayed_from_clients = 0
        self._client_heard_at = float("-inf")

    def _open_clients(self, opts: StationOptions) -> Endpoint | None:
        url = ports.clients_url(opts.listen_url) if opts.clients_url == AUTO else opts.clients_url
        if url is None:
            return None
        if opts.clients_url != AUTO:
            check_listen_url(url, "--clients", ports.clients_url(ports.GCS_LISTEN_URL) or "")
        try:
            return Endpoint(url, GCS_SYSID, GCS_COMPID, opts.signing_key, link_id=6)
        except EndpointError as exc:
            if opts.clients_url != AUTO:
                raise
            log.warning("not serving local clients: %s", exc)
            return None

    def on_message(self, m, now: float, frame: bytes | None = None) -> None:
        """One typed message (sitl_iasmc/messages.py) heard, with its raw frame for the tlog."""
        if self.tlog is not None and frame is not None:
            self.tlog.write(frame)
        self.messages += 1
        key = m.source
        src = self.sources.get(key)
        if src is None:
            src = self.sources[key] = Source(*key)
            log.info("new source: system %d component %d (%s)", key[0], key[1], m.kind)
        src.heard(m, now)
        if isinstance(m, StatusText):
            self._statustext(key, m.text, now)

    def _statustext(self, key: tuple[int, int], text: str, now: float) -> None:
        last = self._last_text.get(key)
        if last is not None and last[3] == text:  # the same again: counted, not a new line
            last[0], last[4] = now - self.started, last[4] + 1
            if last in self.statustext:
                self.statustext.remove(last)
            self.statustext.append(last)
            return
        entry = [now - self.started, key[0], key[1], text, 1]
        self._last_text[key] = entry
        self.statustext.append(entry)
        log.info("[%d:%d] %s", key[0], key[1], text)

    def _serving(self, now: float) -> bool:
        """A client spoke within CLIENT_EXPIRY_S: relay to it (else nobody listens there any more)."""
        return self.clients is not None and now - self._client_heard_at < CLIENT_EXPIRY_S

    def _pump(self) -> None:
        got = self.ep.receive_frames(0.02)
        now = time.monotonic()
        for m, frame in got:
            self.on_message(m, now, frame)
        if got and self._serving(now):
            for chunk in _chunks([frame for _, frame in got]):
                self.clients.write(chunk)
            self.relayed_to_clients += len(got)
        if self.clients is None:
            return
        from_clients = self.clients.receive_frames(0.0)
        if from_clients:
            self._client_heard_at = now
            for m, frame in from_clients:
                self.on_message(m, now, frame)
            for chunk in _chunks([frame for _, frame in from_clients]):
                self.ep.write(chunk)
            self.relayed_from_clients += len(from_clients)

    def run(self) -> int:
        signal.signal(signal.SIGTERM, lambda *_: setattr(self, "stop", True))
        log.info(
            "ground station listening on %s%s%s",
            self.opts.listen_url,
            f", serving local clients on {self.clients.url}" if self.clients else "",
            f", recording {self.opts.tlog}" if self.tlog else "",
        )
        beat, summary = Every(1.0), Every(1.0)
        live = None
        if not self.opts.headless:
            from rich.live import Live

            from groundstation.dashboard import render

            live = Live(render(self), refresh_per_second=4, screen=True)  # alternate screen: no stale frames
            live.start()
            console = live.console
        try:
            while not self.stop:
                now = time.monotonic()
                if self.opts.duration_s > 0 and now - self.started >= self.opts.duration_s:
                    break
                self._pump()
                if self.tlog is not None:
                    self.tlog.flush_if_due()
                if beat.due(now):
                    self.ep.send(HEARTBEAT)
                if self.health:
                    self.health.poll(lambda: HEARTBEAT, now)
                if live is not None:
                    from groundstation.dashboard import render

                    live.update(render(self, console.width))
                elif summary.due(now) and self.sources:
                    log.info("%s", self.summary_line(now))
        except KeyboardInterrupt:
            log.info("interrupted")
        finally:
            if live is not None:
                live.stop()
            if self.relayed_from_clients:
                log.info(
                    "relayed %d messages from local clients, %d to them",
                    self.relayed_from_clients,
                    self.relayed_to_clients,
                )
            if self.tlog is not None:
                self.tlog.close()
                log.info("wrote %s (%d records)", self.opts.tlog, self.tlog.records)
        return 0

    def summary_line(self, now: float) -> str:
        parts = []
        for (sysid, compid), s in sorted(self.sources.items()):
            total = sum(s.rate_hz(k, now) for k in s.arrivals)
            lost = now - s.last_heard > LOST_S
            parts.append(
                f"{s.name}[{sysid}:{compid}] {total:.0f} msg/s {s.mode}{' ARMED' if s.armed else ''}"
                f"{' FAILSAFE' if s.failsafe else ''}{f' LOST ({now - s.last_heard:.0f} s)' if lost else ''}"
            )
        bad = self.ep.parser.stats.bad_datagrams
        return "; ".join(parts) + (f"; {bad} bad datagrams" if bad else "")


def _chunks(frames: list[bytes]):
    """Whole frames packed into datagrams of at most RELAY_CHUNK_BYTES (a frame is at most 280)."""
    chunk = bytearray()
    for f in frames:
        if chunk and len(chunk) + len(f) > RELAY_CHUNK_BYTES:
            yield bytes(chunk)
            chunk = bytearray()
        chunk += f
    if chunk:
        yield bytes(chunk)
