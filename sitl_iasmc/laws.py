"""The laws: the project's pure scalar functions, written once and run by two engines.

A law takes and returns floats, ints, bools and tuples of them, and uses only arithmetic, comparisons
and the `math` module. The scalar engine (`sim --engine scalar`, the vehicle and controller processes)
calls laws as plain Python. The fleet engine compiles the very same functions with numba (see
sitl_iasmc/fleet/) and calls them for thousands of vehicles at once. IEEE arithmetic and the C library's
math functions give the same bits either way, so a fleet vehicle flies exactly its scalar flight.

Rules for a law: no numpy, no objects or dataclasses, no generator expressions, no global state; call
other laws by their plain name (imported with `from module import name`).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TypeVar

F = TypeVar("F", bound=Callable)

REGISTRY: list[Callable] = []


def law(fn: F) -> F:
    """Mark fn as a law: unchanged for Python callers, compiled for the fleet engine."""
    REGISTRY.append(fn)
    return fn
