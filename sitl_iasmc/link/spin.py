"""Polling a socket before blocking on it, but not where the poll takes a core another task needs.

In lockstep each process waits on the other's answer, which comes within tens of microseconds; waking a
process blocked in select() costs about 100 us here, more than a step's whole computation, so the waiting
side polls first. Where every core is busy (a test suite, a sweep beside the flight) that poll takes the
peer's core instead. So each poll yields to any task waiting for the core, and a poll during which this
thread ran for less than RAN_FRACTION of the wall time (it was made to wait: the cores are contended)
turns polling off for the next BACK_OFF_POLLS waits.

Measured (a 40 s lockstep flight, vehicle and controller, 2 cores; the same hour, interleaved): idle, 3.9-4.2 s
wall and 5.0-5.7 CPU-s polling this way, 3.9-4.5 s and 5.3-6.4 CPU-s polling as before (no yield, no back-off),
4.2-4.9 s and 4.6-5.5 CPU-s never polling; beside two busy loops, 5.0-5.8 CPU-s this way, 6.9-8.6 as before,
4.9-5.8 never polling.
"""

from __future__ import annotations

import os
import select
import time

MIN_MEASURED_S = 100e-6  # a poll shorter than this says nothing of contention
RAN_FRACTION = 0.7  # a poll that ran less than this share of its wall time was kept waiting
BACK_OFF_POLLS = 2000  # then block instead, this many times (~0.5 s of lockstep steps), before polling again


class Spinner:
    def __init__(self, clock=time.perf_counter, ran=time.thread_time):
        self.clock, self.ran = clock, ran  # wall time, and this thread's CPU time
        self.skip = 0  # polls still to skip after a contended one
        self.contended = 0  # polls that found the cores contended

    def poll(self, fd: int, spin_s: float) -> bool:
        """True if fd became readable within spin_s of polling; False at once while backing off."""
        if self.skip:
            self.skip -= 1
            return False
        clock = self.clock
        start, ran_at_start = clock(), self.ran()
        end = start + spin_s
        ready = False
        while not ready and clock() < end:
            os.sched_yield()  # a task waiting for this core (the peer, maybe) runs first
            ready = bool(select.select([fd], [], [], 0.0)[0])
        wall = clock() - start
        if wall > MIN_MEASURED_S and self.ran() - ran_at_start < RAN_FRACTION * wall:
            self.contended += 1
            self.skip = BACK_OFF_POLLS
        return ready
