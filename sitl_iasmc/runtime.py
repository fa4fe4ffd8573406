"""What the vehicle and the controller processes share: how a flight ends on the wire, when to spin
instead of sleeping, no garbage collector in flight, how many handler tracebacks a flood may cause,
what each logs about its links when it stops, how each says it waits for its peer, and when a ground
station is new (to tell it again what flies).
"""

from __future__ import annotations

import gc
import logging

from sitl_iasmc.cadence import Budget, Every
from sitl_iasmc.mavconst import MAV_SEVERITY_WARNING
from sitl_iasmc.messages import StatusText

# The vehicle's last STATUSTEXT: the scenario flown to its end, or stopped early ("SIM STOPPED at 3.20s").
SIM_COMPLETE = "SIM COMPLETE"
SIM_STOPPED = "SIM STOPPED"


def end_text(completed: bool, simulated_s: float) -> str:
    return SIM_COMPLETE if completed else f"{SIM_STOPPED} at {simulated_s:.2f}s"


def is_end_text(text: str) -> bool:
    return text.startswith((SIM_COMPLETE, SIM_STOPPED))


# Spin or sleep: waking a process blocked in select() costs about 100 us here, more than a lockstep
# step's whole computation, so where the next datagram is due within a fraction of a millisecond a
# process polls for SPIN_S before it blocks (see Endpoint.receive). At 200 Hz real time that would
# waste a core, so the controller spins only where samples follow its replies within SPIN_GAP_S.
SPIN_S = 0.002
SPIN_GAP_S = 0.0005


class SpinPolicy:
    """The controller's: an EWMA of the gap between its reply and the next sample."""

    def __init__(self):
        self.gap_ewma_s = 1.0

    def note_gap(self, gap_s: float) -> None:
        self.gap_ewma_s = 0.9 * self.gap_ewma_s + 0.1 * gap_s

    def spin_s(self) -> float:
        return SPIN_S if self.gap_ewma_s < SPIN_GAP_S else 0.0


# No collector pauses in flight: start-up objects frozen, automatic collection off, the young
# generations collected once a minute. Passes over the growing flight record stalled the 1 kHz loop by
# about a millisecond each time; reference counting frees the rest.
COLLECT_EVERY_S = 60.0


class FlightGc:
    def __init__(self):
        self._every = Every(COLLECT_EVERY_S)

    @staticmethod
    def start() -> None:
        gc.freeze()
        gc.disable()

    def poll(self, now: float) -> None:
        if self._every.due(now):
            gc.collect(1)


TRACEBACKS_PER_S = 5


class HandlerErrors:
    """A handler that raised on network input: counted always, its traceback logged at most
    TRACEBACKS_PER_S times a second (a flood of bad messages must not flood the log)."""

    def __init__(self, log: logging.Logger):
        self.log = log
        self.count = 0
        self._told = Budget(TRACEBACKS_PER_S, 1.0)

    def note(self, kind: str, now: float) -> None:
        """Call from the except block (the traceback is the current exception's)."""
        self.count += 1
        if self._told.allow(now):
            self.log.exception("could not handle %s (%d so far)", kind, self.count)


def signing_announcements(log: logging.Logger, endpoints) -> list[StatusText]:
    """The signing rejects not yet told (once per source, codec.ParseStats.note_signing), logged, as
    STATUSTEXTs for the ground station."""
    texts = []
    for ep in endpoints:
        if ep is None:
            continue
        for text in ep.parser.stats.take_announcements():
            log.warning("%s (on %s)", text, ep.url)
            texts.append(StatusText(text, MAV_SEVERITY_WARNING))
    return texts


def log_link_summary(log: logging.Logger, counters: dict[str, int], endpoints) -> None:
    """The 'link counters: ...' line every process logs when it stops, and its signing rejects by source."""
    log.info("link counters: %s", ", ".join(f"{k} {v}" for k, v in counters.items()))
    for ep in endpoints:
        if ep is not None and ep.parser.stats.signing_rejects:
            log.info("signing rejects on %s: %s", ep.url, ep.parser.stats.signing_summary())


# Waiting for the peer: said at start, reminded every WAIT_REMIND_S (not a flood), and its end said once.
WAIT_REMIND_S = 5.0


class PeerWait:
    """'waiting for a vehicle on URL (Ctrl-C to stop)' at the first poll, 'still waiting ...' every
    remind_s after it, until found() (which logs `found_text` once)."""

    def __init__(self, log: logging.Logger, what: str, where: str, remind_s: float = WAIT_REMIND_S):
        self.log, self.what, self.where = log, what, where
        self.remind_s = remind_s
        self.done = False
        self._since: float | None = None
        self._next = 0.0

    def poll(self, now: float) -> None:
        if self.done:
            return
        if self._since is None:
            self._since, self._next = now, now + self.remind_s
            self.log.info("waiting for a %s %s (Ctrl-C to stop)", self.what, self.where)
        elif now >= self._next:
            self._next = now + self.remind_s
            self.log.info(
                "still waiting for a %s %s (%.0f s so far; Ctrl-C to stop)", self.what, self.where, now - self._since
            )

    def found(self, found_text: str = "") -> bool:
        """True the first time (and logs found_text, if any); False after."""
        if self.done:
            return False
        self.done = True
        if found_text:
            self.log.info("%s", found_text)
        return True


STATION_LOST_S = 3.0  # a ground station's heartbeat (1 Hz) silent this long: when it beats again, it is new


class GroundStations:
    """Which ground stations (MAV_TYPE_GCS heartbeat sources) are listening: `heard` says when one
    appears, the first heartbeat of a (sysid, compid), or its first after STATION_LOST_S of silence (a
    restarted ground station). What is said once per flight (the scenario line) is said again then."""

    def __init__(self, lost_s: float = STATION_LOST_S):
        self.lost_s = lost_s
        self._last: dict[tuple[int, int], float] = {}

    def heard(self, source: tuple[int, int], now: float) -> bool:
        last = self._last.get(source)
        self._last[source] = now
        return last is None or now - last > self.lost_s
