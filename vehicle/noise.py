"""Seeded noise streams: one SeedSequence per run spawns an independent stream per noise source.

The order of SOURCES is part of the contract: adding a source appends to it, so existing streams keep
their realisation. Draws come in blocks (one numpy call per block, not per sample) for speed.
"""

from __future__ import annotations

import numpy as np

SOURCES = ("disturbance", "gyro_noise", "gyro_bias_walk", "attitude_noise", "accel_noise", "mag_noise")
_BLOCK = 256  # small: a refill costs ~0.1 ms, not a missed 1 kHz deadline; the sequence does not depend on it


class GaussianStream:
    """Standard-normal 3-vectors from one generator, served one at a time.

    `first_block` staggers the refills of streams drawn at the same rate, so they do not all refill on
    the same step; the sequence drawn is the same whatever the block sizes."""

    def __init__(self, rng: np.random.Generator, first_block: int = _BLOCK):
        self._rng = rng
        self._block: list[list[float]] = []
        self._i = 0
        self._next_size = first_block

    def next3(self) -> tuple[float, float, float]:
        if self._i >= len(self._block):
            self._block = self._rng.standard_normal((self._next_size, 3)).tolist()
            self._next_size = _BLOCK
            self._i = 0
        a, b, c = self._block[self._i]
        self._i += 1
        return (a, b, c)


def generators(seed: int) -> dict[str, np.random.Generator]:
    """Each source's generator for this seed: the one derivation of every noise stream (the scalar
    engine's streams below, and the fleet engine's block draws)."""
    children = np.random.SeedSequence(seed).spawn(len(SOURCES))
    return {name: np.random.Generator(np.random.PCG64(child)) for name, child in zip(SOURCES, children)}


def streams(seed: int) -> dict[str, GaussianStream]:
    return {name: GaussianStream(rng, _BLOCK // 2 + 37 * i) for i, (name, rng) in enumerate(generators(seed).items())}
