"""The lockstep poll (link/spin.py): it returns what arrives, and stops polling where the cores are busy."""

import os
import socket
import subprocess
import sys
import threading
import time

import pytest

from sitl_iasmc.link import spin
from sitl_iasmc.link.spin import Spinner


class FakeClocks:
    """Wall time advancing 50 us a read; this thread's CPU time advancing `share` of it."""

    def __init__(self, share: float):
        self.wall, self.share = 0.0, share

    def clock(self) -> float:
        self.wall += 50e-6
        return self.wall

    def ran(self) -> float:
        return self.wall * self.share


@pytest.fixture
def pair():
    a, b = socket.socketpair(socket.AF_UNIX, socket.SOCK_DGRAM)
    yield a, b
    a.close()
    b.close()


def test_a_datagram_sent_while_it_polls_is_seen(pair):
    a, b = pair
    sender = threading.Timer(0.002, lambda: b.send(b"x"))
    sender.start()
    assert Spinner().poll(a.fileno(), 2.0)
    sender.join()


def test_nothing_arriving_returns_false_after_the_poll(pair):
    a, _ = pair
    s = Spinner()
    start = time.perf_counter()
    assert not s.poll(a.fileno(), 0.003)
    assert time.perf_counter() - start >= 0.003


def test_a_poll_that_ran_its_whole_time_keeps_polling(pair):
    a, _ = pair
    c = FakeClocks(share=1.0)
    s = Spinner(c.clock, c.ran)
    assert not s.poll(a.fileno(), 0.002)
    assert (s.contended, s.skip) == (0, 0)


def test_a_poll_kept_waiting_backs_off_then_polls_again(pair):
    a, b = pair
    c = FakeClocks(share=0.3)  # ran 30 % of the wall time: another task had the core
    s = Spinner(c.clock, c.ran)
    assert not s.poll(a.fileno(), 0.002)
    assert (s.contended, s.skip) == (1, spin.BACK_OFF_POLLS)
    b.send(b"x")  # readable, but while backing off the poll does not look: the caller's select() will
    reads = c.wall
    for _ in range(spin.BACK_OFF_POLLS):
        assert not s.poll(a.fileno(), 0.002)
    assert c.wall == reads  # no clock read, no poll
    assert s.poll(a.fileno(), 0.002)  # polling again


def test_a_busy_task_on_the_same_core_is_found(pair):
    """Pinned to one core beside a busy loop: the yield hands the core over, so the poll ran for a
    fraction of its wall time, and the spinner backs off."""
    a, _ = pair
    cpu = min(os.sched_getaffinity(0))
    busy = subprocess.Popen([sys.executable, "-c", f"import os; os.sched_setaffinity(0, {{{cpu}}})\nwhile True: pass"])
    mask = os.sched_getaffinity(0)
    try:
        os.sched_setaffinity(0, {cpu})
        time.sleep(0.2)  # the loop is running
        s = Spinner()
        for _ in range(20):
            if s.poll(a.fileno(), 0.005) or s.contended:
                break
        assert s.contended == 1
    finally:
        os.sched_setaffinity(0, mask)
        busy.kill()
        busy.wait()
