"""Seeded noise streams: one SeedSequence per run spawns an independent stream per noise source.

The order of SOURCES is part of the contract: adding a source appends to it, so existing streams keep
their realisation. Draws come in blocks (one numpy call per block, not per sample) for speed.
"""

from __future__ import annotations

import numpy as np

SOURCES = ("disturbance", "gyro_noise", "gyro_bias_walk", "attitude_noise", "accel_noise", "mag_noise")
_BLOCK = 4096


class GaussianStream:
    """Standard-normal 3-vectors from one generator, served one at a time."""

    def __init__(self, seed_sequence: np.random.SeedSequence):
        self._rng = np.random.Generator(np.random.PCG64(seed_sequence))
        self._block: list[list[float]] = []
        self._i = 0

    def next3(self) -> tuple[float, float, float]:
        if self._i >= len(self._block):
            self._block = self._rng.standard_normal((_BLOCK, 3)).tolist()
            self._i = 0
        a, b, c = self._block[self._i]
        self._i += 1
        return (a, b, c)


def streams(seed: int) -> dict[str, GaussianStream]:
    children = np.random.SeedSequence(seed).spawn(len(SOURCES))
    return {name: GaussianStream(child) for name, child in zip(SOURCES, children)}
