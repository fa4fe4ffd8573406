"""When the vehicle advances, sends and waits: the pre-flight hold, lockstep and real time. Pure: the
vehicle (its core, its links) is a port the runner implements, and the clock is passed in, so the
schedule is tested with a fake vehicle and a fake clock (tests/vehicle/test_schedule.py).

Pre-flight hold: until armed in OFFBOARD the clock stays at t = 0 and the first sample is repeated at
50 Hz, so the controller can stream setpoints, switch to OFFBOARD and arm by the PX4 rules; the flight
then starts from t = 0 exactly as `sitl-iasmc sim` does.

Lockstep: the sample for time t goes out; the vehicle advances one control period only once the answer
echoing t arrives; a sample with no answer is resent, after 3 x the round trip (an EWMA of first-try
answers) + 1 ms, within 5..200 ms (at least a control period: a slow answer is not a lost one). While
the controller computes the answer to t, the vehicle already integrates [t, t + dt]: a command given at
t acts only after the actuator delay, so when delay >= dt it cannot touch that period, and the result is
bit for bit the serial one. With a shorter delay it waits, serially. In failsafe it flies itself at the
wall-clock pace, still streaming samples: a restarted controller answers them, and once its setpoints
have streamed long enough it may ask for OFFBOARD again.

Real time: physics advances one control period per control period of wall clock, with the latest
accepted command held; a deadline miss is a step whose answer had not arrived when the next was due.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol

from sitl_iasmc.runtime import SPIN_S

PREFLIGHT_REPEAT_S = 0.02
LOCKSTEP_RESEND_S = 0.02  # the first resend wait
LOCKSTEP_RESEND_BOUNDS_S = (0.005, 0.2)
MISS_STEPS_KEPT = 50


class Vehicle(Protocol):
    """What the schedule needs of the vehicle process (vehicle/runner.py)."""

    stop: bool
    time_usec: int  # the model's time: the sample about to go out, or already out

    @property
    def failsafe(self) -> bool: ...
    @property
    def flying_offboard(self) -> bool: ...
    def done(self) -> bool: ...
    def current(self) -> tuple[int, object, object]: ...  # (time, gyro, sample packet) of the latest sample
    def write(self, sample) -> None: ...
    def receive(self, timeout_s: float, spin_s: float = 0.0): ...  # the newest accepted setpoint, or None
    def service(self, now: float) -> None: ...  # heartbeats, status, offboard-loss check, GCS requests
    def apply(self, cmd, at_usec: int, gyro) -> None: ...
    def advance(self) -> None: ...  # one control period of physics, its record row, the next sample
    def failsafe_step(self) -> None: ...
    def retransmitted(self) -> None: ...
    def sleep(self, seconds: float) -> None: ...


class ResendTimer:
    """The lockstep resend wait: 3 x the EWMA of first-try round trips + 1 ms, within the bounds."""

    def __init__(self, first_s: float = LOCKSTEP_RESEND_S, bounds_s: tuple[float, float] = LOCKSTEP_RESEND_BOUNDS_S):
        self.rtt_s = first_s / 3
        self.wait_s = first_s
        self.lo, self.hi = bounds_s

    def answered(self, round_trip_s: float) -> None:
        """A first-try answer (a resent sample's says nothing about the link's round trip)."""
        self.rtt_s = 0.9 * self.rtt_s + 0.1 * round_trip_s
        self.wait_s = min(self.hi, max(self.lo, 3.0 * self.rtt_s + 0.001))


class Schedule:
    def __init__(self, vehicle: Vehicle, clock: Callable[[], float], dt_s: float, speculate: bool):
        self.v, self.clock, self.dt_s, self.speculate = vehicle, clock, dt_s, speculate
        self.resend = ResendTimer()
        self.deadline_misses = 0
        self.miss_steps: list[int] = []
        self.pending = None  # a setpoint accepted during the hold (it may answer the first sample)

    def preflight(self) -> None:
        """Hold t = 0, repeat the first sample, until armed in OFFBOARD (or stopped)."""
        v = self.v
        last_sent = float("-inf")
        while not v.stop and not v.flying_offboard:
            now = self.clock()
            if now - last_sent >= PREFLIGHT_REPEAT_S:
                v.write(v.current()[2])
                last_sent = now
            v.service(now)
            got = v.receive(PREFLIGHT_REPEAT_S / 2)
            self.pending = got if got is not None else self.pending

    def lockstep(self) -> None:
        """Sample t out; its answer in; then sample t + dt out. A sample with no answer is resent."""
        v, clock = self.v, self.clock
        t_usec, gyro, sample = v.current()
        p = self.pending
        cmd = p if (p is not None and p.time_usec == t_usec) else None
        if cmd is None:
            v.write(sample)
        sent_at = clock()
        ahead = resent = False
        while not v.done() or ahead:
            if self.speculate and not ahead and cmd is None and not v.failsafe:
                v.advance()
                ahead = True
            if cmd is not None:
                v.apply(cmd, t_usec, gyro)
                if not ahead:
                    v.advance()
                ahead, cmd = False, None
                t_usec, gyro, sample = v.current()
                if v.done():
                    break
                v.write(sample)
                sent_at = clock()
                resent = False
                continue
            if v.failsafe:
                ahead = False
                v.failsafe_step()
                t_usec, gyro, sample = v.current()
                v.write(sample)
                sent_at = clock()
                v.sleep(self.dt_s)
                v.receive(0.0)
                v.service(clock())
                continue
            got = v.receive(max(0.0, sent_at + self.resend.wait_s - clock()), SPIN_S)
            now = clock()
            if got is not None and got.time_usec == t_usec:
                cmd = got
                if not resent:  # a lossy link's resend waits track the link's own round trip
                    self.resend.answered(now - sent_at)
            elif now - sent_at >= self.resend.wait_s:
                v.write(sample)
                v.retransmitted()
                sent_at, resent = now, True
            v.service(now)

    def realtime(self) -> None:
        v, clock = self.v, self.clock
        latest = self.pending
        if latest is None or latest.time_usec != v.time_usec:
            v.write(v.current()[2])  # the hold's answers were not yet accepted: ask again
        start = clock()
        k = 0
        while not v.done():
            k += 1
            deadline = start + k * self.dt_s
            awaited = v.time_usec
            answered = latest is not None and latest.time_usec == awaited  # e.g. answered during the hold
            while True:
                got = v.receive(max(0.0, deadline - clock()))
                if got is not None:
                    latest = got
                    answered = answered or got.time_usec == awaited
                if clock() >= deadline:
                    break
            if not answered and v.flying_offboard:
                self.deadline_misses += 1
                if len(self.miss_steps) < MISS_STEPS_KEPT:
                    self.miss_steps.append(k)
            v.service(clock())
            if v.failsafe:
                v.failsafe_step()
            else:
                v.apply(latest, v.time_usec, v.current()[1])
                v.advance()
                latest = None  # held by the rotors until a new one arrives
            v.write(v.current()[2])
