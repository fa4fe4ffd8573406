"""numba for the fleet engine: every law registered for compilation, and the cache set (fleet/cache.py).

Every law (sitl_iasmc/laws.py) is registered with numba's `register_jitable`: Python callers keep the
plain function, and the kernel compiles the same source.
"""

from __future__ import annotations

import importlib
import os

# Intel's SVML would vectorise sin/cos differently from the C library the scalar engine uses.
os.environ.setdefault("NUMBA_DISABLE_INTEL_SVML", "1")

import numba  # noqa: E402
from numba.extending import register_jitable  # noqa: E402

from sitl_iasmc import laws  # noqa: E402
from sitl_iasmc.fleet.cache import LAW_MODULES, cache_dir  # noqa: E402

for _name in LAW_MODULES:
    importlib.import_module(_name)
for _fn in laws.REGISTRY:
    register_jitable(_fn)


CACHE_DIR = cache_dir()
numba.config.CACHE_DIR = str(CACHE_DIR)  # read when a cached dispatcher is created (kernel.py)
