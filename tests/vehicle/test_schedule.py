"""The vehicle's schedule (pre-flight hold, lockstep, real time) against a fake vehicle on a fake clock:
the answers' round trip, losses and the failsafe are chosen by the test, no sockets, no waiting."""

from dataclasses import dataclass

import pytest

from vehicle.schedule import (
    LOCKSTEP_RESEND_BOUNDS_S,
    LOCKSTEP_RESEND_S,
    PREFLIGHT_REPEAT_S,
    ResendTimer,
    Schedule,
)

DT_S, DT_US = 0.005, 5000


@dataclass(frozen=True)
class Cmd:
    time_usec: int


class FakeVehicle:
    """A vehicle whose controller answers each sample written after `rtt_s`, unless `lose(n)` says the
    n-th written sample (or its answer) is lost; steps_total control periods make a flight."""

    def __init__(self, steps_total=20, rtt_s=0.001, lose=lambda _n: False, flying=True, failsafe_from=None):
        self.now = 100.0
        self.time_usec = 0
        self.steps, self.steps_total = 0, steps_total
        self.rtt_s, self.lose = rtt_s, lose
        self.stop = False
        self._flying = flying
        self.failsafe_from = failsafe_from  # step from which the failsafe holds
        self.events: list[tuple] = []
        self.answers: list[tuple[float, Cmd]] = []  # (arrival time, command)
        self.written = 0
        self.retransmits = 0
        self.slept = 0.0

    # the port
    @property
    def failsafe(self):
        return self.failsafe_from is not None and self.steps >= self.failsafe_from

    @property
    def flying_offboard(self):
        return self._flying and not self.failsafe

    def done(self):
        return self.stop or self.steps >= self.steps_total

    def current(self):
        return self.time_usec, ("gyro", self.time_usec), ("sample", self.time_usec)

    def write(self, sample):
        self.events.append(("write", sample[1], round(self.now, 6)))
        n = self.written
        self.written += 1
        if not self.lose(n):
            self.answers.append((self.now + self.rtt_s, Cmd(sample[1])))

    def receive(self, timeout_s, spin_s=0.0):  # noqa: ARG002 - the port's signature
        due = [a for a in self.answers if a[0] <= self.now + timeout_s]
        if not due:
            self.now += max(timeout_s, 1e-6)  # a real wait always takes some time
            return None
        first = min(due, key=lambda a: a[0])
        self.answers.remove(first)
        self.now = max(self.now, first[0])
        return first[1]

    def service(self, now):
        self.events.append(("service", now))

    def apply(self, cmd, at_usec, gyro):
        self.events.append(("apply", None if cmd is None else cmd.time_usec, at_usec, gyro[1]))

    def advance(self):
        self.events.append(("advance", self.time_usec))
        self.time_usec += DT_US
        self.steps += 1

    def failsafe_step(self):
        self.events.append(("failsafe", self.time_usec))
        self.apply(Cmd(-1), self.time_usec, ("gyro", self.time_usec))
        self.advance()

    def retransmitted(self):
        self.retransmits += 1

    def sleep(self, seconds):
        self.slept += seconds
        self.now += seconds

    def clock(self):
        return self.now

    def of(self, kind):
        return [e for e in self.events if e[0] == kind]


def fly(vehicle, speculate=False, mode="lockstep"):
    s = Schedule(vehicle, vehicle.clock, DT_S, speculate)
    getattr(s, mode)()
    return s


def test_lockstep_advances_once_per_answer_and_applies_each_answer_at_its_own_time():
    v = FakeVehicle()
    fly(v)
    assert v.steps == 20 and v.retransmits == 0
    applied = v.of("apply")
    assert [(a[1], a[2], a[3]) for a in applied] == [(t, t, t) for t in range(0, 20 * DT_US, DT_US)]
    # serially: each command is applied before the period it answers is integrated
    order = [e[0] for e in v.events if e[0] in ("apply", "advance")]
    assert order == ["apply", "advance"] * 20


def test_speculation_integrates_the_next_period_while_the_answer_is_computed_and_applies_the_same():
    serial, ahead = FakeVehicle(), FakeVehicle()
    fly(serial)
    fly(ahead, speculate=True)
    assert ahead.of("apply") == serial.of("apply")  # the same commands, given at the same sample times
    assert ahead.of("advance") == serial.of("advance")
    order = [e[0] for e in ahead.events if e[0] in ("apply", "advance")]
    assert order == ["advance", "apply"] * 20  # [t, t + dt] integrated before the answer to t arrived


def test_a_lost_sample_is_resent_after_the_wait_and_the_trajectory_is_the_same():
    v = FakeVehicle(lose=lambda n: n in (3, 4, 9))  # the 4th and its resend, and the 10th datagram
    fly(v)
    assert v.retransmits == 3 and v.steps == 20
    assert [(a[1], a[2]) for a in v.of("apply")] == [(t, t) for t in range(0, 20 * DT_US, DT_US)]
    writes = v.of("write")
    resent = [w for w, prev in zip(writes[1:], writes) if w[1] == prev[1]]
    assert len(resent) == 3
    # the wait before the first resend: three first-try answers of 1 ms have pulled it down from 20 ms
    first = next(w for w, prev in zip(writes[1:], writes) if w[1] == prev[1])
    before = next(prev for w, prev in zip(writes[1:], writes) if w is first)
    expect = ResendTimer()
    for _ in range(3):
        expect.answered(0.001)
    assert first[2] - before[2] == pytest.approx(expect.wait_s, abs=2e-6)
    assert LOCKSTEP_RESEND_BOUNDS_S[0] < expect.wait_s < LOCKSTEP_RESEND_S


def test_the_resend_wait_tracks_three_round_trips_plus_a_millisecond_within_its_bounds():
    t = ResendTimer()
    assert t.wait_s == LOCKSTEP_RESEND_S
    for rtt, expect in ((0.010, 0.031), (0.0005, LOCKSTEP_RESEND_BOUNDS_S[0]), (0.5, LOCKSTEP_RESEND_BOUNDS_S[1])):
        for _ in range(200):
            t.answered(rtt)
        assert t.wait_s == pytest.approx(expect, rel=1e-6)
        assert t.rtt_s == pytest.approx(rtt, rel=1e-6)


def test_a_resent_samples_answer_does_not_move_the_round_trip_estimate():
    v = FakeVehicle(rtt_s=0.001, lose=lambda n: n % 2 == 1)  # from the 2nd sample on, every first copy lost
    s = fly(v)
    assert v.retransmits == 19
    one_answer = ResendTimer()
    one_answer.answered(0.001)  # the first sample's: the only one answered at the first try
    assert s.resend.rtt_s == pytest.approx(one_answer.rtt_s, rel=1e-9)


def test_in_failsafe_it_flies_itself_at_the_wall_pace_and_keeps_streaming_samples():
    v = FakeVehicle(steps_total=30, failsafe_from=10)
    fly(v, speculate=True)
    fs = v.of("failsafe")
    assert len(fs) == 20 and v.steps == 30
    assert v.slept == pytest.approx(20 * DT_S)  # one control period of wall clock per failsafe step
    # it engaged while the vehicle was ahead (speculating): [45, 50] ms stands, the failsafe flies on from
    # 50 ms, and every failsafe step's sample goes out
    assert [f[1] for f in fs] == list(range(10 * DT_US, 30 * DT_US, DT_US))
    written_after = [w[1] for w in v.of("write") if w[1] > 10 * DT_US]
    assert written_after == list(range(11 * DT_US, 31 * DT_US, DT_US))


def test_the_preflight_hold_repeats_the_first_sample_at_50_hz_until_flying_and_keeps_a_setpoint():
    v = FakeVehicle(flying=False)
    start = v.now
    s = Schedule(v, v.clock, DT_S, False)

    calls = {"n": 0}

    def service(now):
        calls["n"] += 1
        if now - start >= 1.0:
            v._flying = True  # armed in OFFBOARD after a second

    v.service = service
    s.preflight()
    writes = v.of("write")
    assert all(w[1] == 0 for w in writes) and v.steps == 0  # the clock held at t = 0
    gaps = [b[2] - a[2] for a, b in zip(writes, writes[1:])]
    assert all(g == pytest.approx(PREFLIGHT_REPEAT_S, abs=0.011) for g in gaps) and 40 <= len(writes) <= 55
    assert s.pending == Cmd(0)  # the answer to the held sample: it may answer the first step at once


def test_real_time_steps_on_the_clock_holds_the_latest_command_and_counts_misses():
    v = FakeVehicle(steps_total=40, rtt_s=0.001, lose=lambda n: 10 <= n < 15)
    s = fly(v, mode="realtime")
    assert v.steps == 40
    assert v.now == pytest.approx(100.0 + 40 * DT_S, abs=DT_S)  # one period of clock per step
    assert s.deadline_misses == 5 and s.miss_steps == [11, 12, 13, 14, 15]
    held = [a for a in v.of("apply") if a[1] is None]
    assert len(held) == 5  # the rotors hold the last command where no answer came


def test_a_stopped_vehicle_ends_every_loop():
    v = FakeVehicle(steps_total=10**6)
    v.stop = True
    for mode in ("preflight", "lockstep", "realtime"):
        fly(v, mode=mode)
    assert v.steps == 0
