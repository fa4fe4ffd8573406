"""The ground-station process: listens (QGC's port 14550 by default), heartbeats as a GCS, tracks every
source by (sysid, compid), and records everything it receives to a .tlog.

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

from sitl_iasmc.link.endpoint import Endpoint, Every, heartbeat
from sitl_iasmc.link.health import HealthPort
from sitl_iasmc.link.mavlink import GCS_COMPID, GCS_SYSID, MAV, px4_main_mode

log = logging.getLogger("gcs")

TLOG_FLUSH_S = 0.05
RATE_WINDOW_S = 2.0
LOST_S = 3.0  # a source silent this long is shown as lost
PX4_MODES = {
    1: "MANUAL",
    2: "ALTCTL",
    3: "POSCTL",
    4: "AUTO",
    5: "ACRO",
    6: "OFFBOARD",
    7: "STABILIZED",
    8: "RATTITUDE",
}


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
        if self._flush.due():
            self._f.flush()

    def flush_if_due(self) -> None:
        """Called from the loop too, so records are on disk within 50 ms even when traffic stops."""
        if self._flush.due():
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

    def heard(self, kind: str, msg, now: float) -> None:
        self.last_heard = now
        q = self.arrivals.setdefault(kind, collections.deque())
        q.append(now)
        while q and now - q[0] > RATE_WINDOW_S:
            q.popleft()
        self.latest[kind] = msg
        if kind == "HEARTBEAT":
            self.last_heartbeat = now
            self.mav_type = msg.type
            self.armed = bool(msg.base_mode & MAV.MAV_MODE_FLAG_SAFETY_ARMED)
            self.system_status = msg.system_status
            if msg.base_mode & MAV.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED and msg.autopilot == MAV.MAV_AUTOPILOT_PX4:
                main = px4_main_mode(msg.custom_mode)
                self.mode = PX4_MODES.get(main, str(main)) + (
                    ".LAND" if main == 4 and (msg.custom_mode >> 24) == 6 else ""
                )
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
        return self.system_status == MAV.MAV_STATE_CRITICAL

    @property
    def name(self) -> str:
        kind = {
            MAV.MAV_TYPE_QUADROTOR: "vehicle",
            MAV.MAV_TYPE_ONBOARD_CONTROLLER: "controller",
            MAV.MAV_TYPE_GCS: "gcs",
        }
        return kind.get(self.mav_type, "?")


@dataclasses.dataclass
class StationOptions:
    listen_url: str = "udpin:0.0.0.0:14550"
    tlog: Path | None = None
    headless: bool = False
    duration_s: float = 0.0  # 0: until stopped
    signing_key: bytes | None = None
    health_url: str | None = None  # answers probes' heartbeats (link/health.py)


class GroundStation:
    def __init__(self, opts: StationOptions):
        self.opts = opts
        self.ep = Endpoint(opts.listen_url, GCS_SYSID, GCS_COMPID, opts.signing_key, link_id=5)
        self.tlog = TlogWriter(opts.tlog) if opts.tlog else None
        self.health = HealthPort(opts.health_url, GCS_SYSID, GCS_COMPID) if opts.health_url else None
        self.sources: dict[tuple[int, int], Source] = {}
        self.statustext: collections.deque[tuple[float, int, int, str]] = collections.deque(maxlen=12)
        self.stop = False
        self.started = time.monotonic()
        self.messages = 0

    def on_message(self, m, now: float) -> None:
        kind = m.get_type()
        if self.tlog is not None:
            self.tlog.write(m.get_msgbuf())
        self.messages += 1
        key = (m.get_srcSystem(), m.get_srcComponent())
        src = self.sources.get(key)
        if src is None:
            src = self.sources[key] = Source(*key)
            log.info("new source: system %d component %d (%s)", key[0], key[1], kind)
        src.heard(kind, m, now)
        if kind == "STATUSTEXT":
            text = m.text if isinstance(m.text, str) else m.text.decode(errors="replace")
            self.statustext.append((now - self.started, key[0], key[1], text))
            log.info("[%d:%d] %s", key[0], key[1], text)

    def run(self) -> int:
        signal.signal(signal.SIGTERM, lambda *_: setattr(self, "stop", True))
        log.info(
            "ground station listening on %s%s",
            self.opts.listen_url,
            f", recording {self.opts.tlog}" if self.tlog else "",
        )
        beat, summary = Every(1.0), Every(1.0)
        live = None
        if not self.opts.headless:
            from rich.live import Live

            from groundstation.dashboard import render

            live = Live(render(self), refresh_per_second=4, screen=True)  # alternate screen: no stale frames
            live.start()
        try:
            while not self.stop:
                now = time.monotonic()
                if self.opts.duration_s > 0 and now - self.started >= self.opts.duration_s:
                    break
                for m in self.ep.receive(0.02):
                    self.on_message(m, time.monotonic())
                if self.tlog is not None:
                    self.tlog.flush_if_due()
                if beat.due(now):
                    self.ep.send(heartbeat(MAV.MAV_TYPE_GCS, MAV.MAV_AUTOPILOT_INVALID))
                if self.health:
                    self.health.poll(lambda: heartbeat(MAV.MAV_TYPE_GCS, MAV.MAV_AUTOPILOT_INVALID), now)
                if live is not None:
                    from groundstation.dashboard import render

                    live.update(render(self))
                elif summary.due(now) and self.sources:
                    log.info("%s", self.summary_line(now))
        except KeyboardInterrupt:
            log.info("interrupted")
        finally:
            if live is not None:
                live.stop()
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
