"""numba for the fleet engine, set before anything compiles: the C library's math (not SVML) and the
cache folder of the kernel being imported (fleet/cache.py). The laws are registered with numba by
fleet/dispatch.py as the kernel is built: Python callers keep the plain functions.
"""

from __future__ import annotations

import os

# Intel's SVML would vectorise sin/cos differently from the C library the scalar engine uses.
os.environ.setdefault("NUMBA_DISABLE_INTEL_SVML", "1")

import numba  # noqa: E402

from sitl_iasmc.fleet import dispatch  # noqa: E402
from sitl_iasmc.fleet.cache import cache_dir  # noqa: E402


def use_cache_of(kinds: tuple[tuple[str, ...], tuple[str, ...]]) -> str:
    """Point numba's cache at the folder of the kernel of `kinds`; read as its dispatchers are created."""
    folder = str(cache_dir(*kinds))
    numba.config.CACHE_DIR = folder
    return folder


CACHE_DIR = use_cache_of(dispatch.composing())
