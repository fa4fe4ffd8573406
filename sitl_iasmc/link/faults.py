"""What a bad link does to datagrams: seeded loss, delay, jitter, duplication, reordering, corruption.

Pure: no sockets and no clock. `FaultModel.admit` takes a datagram and the time it arrived and says
which bytes leave when; `link/relay.py` (the `sitl-iasmc faults` process) owns the sockets. One model
per direction, each with its own random stream from the seed, so the same datagrams in the same order
meet the same faults.

The spec (`run --faults`, `faults --spec`): comma-separated KEY=VALUE, e.g.
`loss=0.2,dup=0.01,reorder=0.01,delay_ms=10,jitter_ms=5,seed=1`. A key applies to both directions;
`fwd.KEY` (listen side -> forward side, e.g. vehicle -> controller) or `back.KEY` to one. Items apply
left to right, so a later key overrides an earlier one (`loss=0.1,back.loss=0.3`, not the reverse).
`reordered` counts the reorder fault only; jitter reorders too, uncounted (the receivers count stale
datagrams).
- loss, dup, reorder, corrupt: probabilities per datagram, 0..1
- delay_ms: fixed one-way delay; jitter_ms: plus uniform -J..+J (never below 0), so jitter larger
  than the gap between datagrams also reorders them, as a real queueing link can
- reorder: the datagram is held back and sent right after the next one in its direction (or after
  REORDER_MAX_S if none comes)
- corrupt: one byte of the datagram replaced by another value (a single-byte error, which MAVLink's
  CRC-16 always detects unless it hits a length byte and re-frames the datagram)
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

PROBABILITIES = ("loss", "dup", "reorder", "corrupt")
DURATIONS = ("delay_ms", "jitter_ms")
REORDER_MAX_S = 0.05
DIRECTIONS = ("fwd", "back")


class FaultSpecError(ValueError):
    """A fault spec that cannot be used; the message names the key and what is wrong."""


@dataclass(frozen=True)
class FaultSpec:
    """The faults of one direction."""

    loss: float = 0.0
    dup: float = 0.0
    reorder: float = 0.0
    corrupt: float = 0.0
    delay_ms: float = 0.0
    jitter_ms: float = 0.0

    @property
    def clean(self) -> bool:
        return self == FaultSpec()

    def describe(self) -> str:
        parts = [f"{k}={getattr(self, k):g}" for k in PROBABILITIES + DURATIONS if getattr(self, k)]
        return ",".join(parts) or "clean"


@dataclass(frozen=True)
class FaultPlan:
    fwd: FaultSpec = FaultSpec()
    back: FaultSpec = FaultSpec()
    seed: int = 0

    def describe(self) -> str:
        if self.fwd == self.back:
            return f"both ways {self.fwd.describe()}, seed {self.seed}"
        return f"fwd {self.fwd.describe()}; back {self.back.describe()}; seed {self.seed}"


def parse_plan(text: str, base: FaultPlan | None = None) -> FaultPlan:
    """A FaultPlan from a spec string, layered over base (module docstring)."""
    plan = base or FaultPlan()
    fwd, back, seed = dataclasses.asdict(plan.fwd), dataclasses.asdict(plan.back), plan.seed
    for item in filter(None, (part.strip() for part in text.split(","))):
        key, eq, value = item.partition("=")
        key = key.strip()
        if not eq:
            raise FaultSpecError(f"fault spec item {item!r}: expected KEY=VALUE (e.g. loss=0.2)")
        if key == "seed":
            try:
                seed = int(value)
            except ValueError:
                raise FaultSpecError(f"fault spec seed={value!r}: expected an integer") from None
            continue
        direction, _, name = key.rpartition(".")
        if direction not in ("", *DIRECTIONS) or name not in PROBABILITIES + DURATIONS:
            known = ", ".join(PROBABILITIES + DURATIONS + ("seed",))
            raise FaultSpecError(
                f"fault spec key {key!r} is unknown (known: {known}; prefix fwd. or back. for one direction)"
            )
        try:
            v = float(value)
        except ValueError:
            raise FaultSpecError(f"fault spec {key}={value!r}: expected a number") from None
        if name in PROBABILITIES and not 0.0 <= v <= 1.0:
            raise FaultSpecError(f"fault spec {key}={v:g}: a probability must be within 0..1")
        if name in DURATIONS and not 0.0 <= v <= 10_000.0:
            raise FaultSpecError(f"fault spec {key}={v:g}: milliseconds must be within 0..10000")
        for side in (fwd, back) if not direction else ((fwd,) if direction == "fwd" else (back,)):
            side[name] = v
    return FaultPlan(FaultSpec(**fwd), FaultSpec(**back), seed)


@dataclass
class FaultCounts:
    received: int = 0
    sent: int = 0
    dropped: int = 0
    duplicated: int = 0
    reordered: int = 0
    corrupted: int = 0
    delayed: int = 0


@dataclass
class FaultModel:
    """One direction's faults. admit() -> [(release time s, bytes)], in release order."""

    spec: FaultSpec
    rng: np.random.Generator
    counts: FaultCounts = field(default_factory=FaultCounts)
    _held: tuple[float, bytes] | None = None  # a datagram held back to be reordered

    def admit(self, data: bytes, now_s: float) -> list[tuple[float, bytes]]:
        s, c = self.spec, self.counts
        c.received += 1
        out: list[tuple[float, bytes]] = []
        if s.loss and self.rng.random() < s.loss:
            c.dropped += 1
            return self.release_held(now_s, force=False)
        if s.corrupt and self.rng.random() < s.corrupt and data:
            buf = bytearray(data)
            i = int(self.rng.integers(len(buf)))
            buf[i] ^= int(self.rng.integers(1, 256))
            data = bytes(buf)
            c.corrupted += 1
        at = now_s
        if s.delay_ms or s.jitter_ms:
            at += max(0.0, s.delay_ms + (self.rng.uniform(-s.jitter_ms, s.jitter_ms) if s.jitter_ms else 0.0)) / 1000.0
            c.delayed += 1
        copies = [(at, data)]
        if s.dup and self.rng.random() < s.dup:
            copies.append((at, data))
            c.duplicated += 1
        if s.reorder and self._held is None and self.rng.random() < s.reorder:
            self._held = copies[0]  # goes out after the next datagram
            c.reordered += 1
            copies = copies[1:]
            return copies
        out += copies
        if self._held is not None:  # the one held back follows this one
            out.append((max(at, self._held[0]), self._held[1]))
            self._held = None
        return out

    def release_held(self, now_s: float, force: bool = True) -> list[tuple[float, bytes]]:
        """The held datagram, once it has waited REORDER_MAX_S (or at once with force)."""
        if self._held is None or (not force and now_s - self._held[0] < REORDER_MAX_S):
            return []
        held, self._held = self._held, None
        return [(max(now_s, held[0]), held[1])]

    @property
    def holding(self) -> bool:
        return self._held is not None


def models(plan: FaultPlan) -> dict[str, FaultModel]:
    """One FaultModel per direction, each on its own stream spawned from the seed."""
    streams = np.random.SeedSequence(plan.seed).spawn(len(DIRECTIONS))
    specs = {"fwd": plan.fwd, "back": plan.back}
    return {d: FaultModel(specs[d], np.random.default_rng(ss)) for d, ss in zip(DIRECTIONS, streams)}
