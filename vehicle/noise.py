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

    def __init__(self, seed_sequence: np.random.SeedSequence, first_block: int = _BLOCK):
        self._rng = np.random.Generator(np.random.PCG64(seed_sequence))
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


def streams(seed: int) -> dict[str, GaussianStream]:
    children = np.random.SeedSequence(seed).spawn(len(SOURCES))
    return {name: GaussianStream(child, _BLOCK // 2 + 37 * i) for i, (name, child) in enumerate(zip(SOURCES, children))}
