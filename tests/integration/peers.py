"""Helpers for loopback integration tests: real processes on ephemeral ports, a raw pymavlink peer."""

from __future__ import annotations

import contextlib
import signal
import subprocess
import sys
import time

from sitl_iasmc.link.endpoint import Endpoint
from sitl_iasmc.orchestra import free_udp_port
from sitl_iasmc.procutil import die_with_parent


def interruptible() -> None:
    """preexec_fn: SIGINT at its default, as in a terminal. A shell's background job starts with SIGINT
    ignored and a Python child inherits that: a Ctrl-C test would then see a clean exit, not 130."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@contextlib.contextmanager
def processes():
    """Yields a spawn(args) function; every process it started is stopped on exit, pass or fail."""
    started: list[subprocess.Popen] = []

    def spawn(*args: str, log=None, env=None, argv=None) -> subprocess.Popen:
        """`sitl-iasmc ARGS` (or argv as given) as its own process."""
        p = subprocess.Popen(
            argv or [sys.executable, "-m", "sitl_iasmc", *args],
            stdout=log or subprocess.DEVNULL,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            start_new_session=True,
            preexec_fn=die_with_parent,
            env=env,
        )
        started.append(p)
        return p

    try:
        yield spawn
    finally:
        stop_all(started)


def stop_all(started: list[subprocess.Popen], grace_s: float = 5.0) -> None:
    """SIGTERM each process still running, then SIGKILL any that outlive grace_s."""
    for p in started:
        if p.poll() is None:
            p.send_signal(signal.SIGTERM)
    for p in started:
        try:
            p.wait(grace_s)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


def wait_for_line(path, words: str, timeout_s: float = 30.0) -> str:
    """Wait until a process's log holds `words` (it is up, or got that far); its text."""
    deadline = time.monotonic() + timeout_s
    while words not in (text := path.read_text() if path.exists() else ""):
        assert time.monotonic() < deadline, f"{words!r} not in {path.name} within {timeout_s} s:\n{text[-2000:]}"
        time.sleep(0.05)
    return text


class Peer:
    """A listening pymavlink endpoint that collects everything it receives, with arrival times."""

    def __init__(self, sysid: int = 255, compid: int = 190, signing_key: bytes | None = None, link_id: int = 7):
        self.port = free_udp_port()
        self.ep = Endpoint(f"udpin:127.0.0.1:{self.port}", sysid, compid, signing_key, link_id)
        self.log: list[tuple[float, object]] = []

    def pump(self, seconds: float) -> None:
        """Collect for `seconds` (0: what is waiting now)."""
        end = time.monotonic() + seconds
        while True:
            for m in self.ep.receive(min(0.01, max(0.0, end - time.monotonic()))):
                self.log.append((time.monotonic(), m))
            if time.monotonic() >= end:
                break

    def wait_for(self, predicate, timeout_s: float):
        end = time.monotonic() + timeout_s
        seen = len(self.log)
        while time.monotonic() < end:
            self.pump(0.02)
            for t, m in self.log[seen:]:
                if predicate(m):
                    return t, m
            seen = len(self.log)
        raise AssertionError(f"no matching message within {timeout_s} s")

    def of(self, kind: str) -> list:
        return [m for _, m in self.log if m.get_type() == kind]

    def texts(self) -> list[str]:
        return [m.text for m in self.of("STATUSTEXT")]


def udp_sockets(port: int) -> list[list[str]]:
    """The rows of /proc/net/udp (Linux) of the sockets bound to this local port, split into fields."""
    with open("/proc/net/udp") as f:
        next(f)
        rows = [line.split() for line in f]
    return [r for r in rows if int(r[1].split(":")[1], 16) == port]


def udp_bound(port: int) -> bool:
    """Whether a UDP socket on this machine is bound to the local port."""
    return bool(udp_sockets(port))


def wait_udp_bound(port: int, proc: subprocess.Popen, timeout_s: float = 60.0) -> None:
    """Until `proc` has bound its UDP port (a fixed sleep lost the first datagram on a busy machine)."""
    deadline = time.monotonic() + timeout_s
    while not udp_bound(port):
        assert proc.poll() is None, f"it exited (code {proc.returncode}) before binding UDP {port}"
        assert time.monotonic() < deadline, f"UDP {port} not bound within {timeout_s:g} s"
        time.sleep(0.05)
