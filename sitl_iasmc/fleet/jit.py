"""numba for the fleet engine: the laws registered for compilation, and where compiled code is cached.

Every law (sitl_iasmc/laws.py) is registered with numba's `register_jitable`: Python callers keep the
plain function, and the kernel compiles the same source. Compiled code is cached on disk, keyed by a
hash of every source file the kernel compiles (numba itself does not notice a change in a function
called from another file), under $SITL_IASMC_CACHE_DIR, else $NUMBA_CACHE_DIR, else
~/.cache/sitl-iasmc: never next to the installed sources, so a read-only install caches too.
"""

from __future__ import annotations

import hashlib
import importlib
import os
import sys
from pathlib import Path

# Intel's SVML would vectorise sin/cos differently from the C library the scalar engine uses.
os.environ.setdefault("NUMBA_DISABLE_INTEL_SVML", "1")

import numba  # noqa: E402
from numba.extending import register_jitable  # noqa: E402

from sitl_iasmc import laws  # noqa: E402

# Every module that defines laws (importing them fills laws.REGISTRY).
LAW_MODULES = (
    "sitl_iasmc.frames",
    "sitl_iasmc.allocation",
    "sitl_iasmc.reference",
    "sitl_iasmc.control.rate",
    "sitl_iasmc.control.outer",
    "sitl_iasmc.control.iasmc",
    "sitl_iasmc.control.esmc",
    "sitl_iasmc.control.pid",
    "sitl_iasmc.control.pipeline",
    "sitl_iasmc.divergence",
    "sitl_iasmc.estimation.model",
    "sitl_iasmc.estimation.gyro_only",
    "vehicle.plant",
    "vehicle.rotors",
    "vehicle.disturbance",
    "vehicle.sensors",
)
for _name in LAW_MODULES:
    importlib.import_module(_name)
for _fn in laws.REGISTRY:
    register_jitable(_fn)


def _source_hash() -> str:
    files = sorted({Path(fn.__code__.co_filename) for fn in laws.REGISTRY} | set(Path(__file__).parent.glob("*.py")))
    h = hashlib.sha256(f"{numba.__version__} {sys.version}".encode())
    for f in files:
        h.update(f.read_bytes())
    return h.hexdigest()[:16]


def cache_dir() -> Path:
    base = os.environ.get("SITL_IASMC_CACHE_DIR") or os.environ.get("NUMBA_CACHE_DIR")
    root = Path(base) if base else Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "sitl-iasmc"
    return root / f"fleet-{_source_hash()}"


CACHE_DIR = cache_dir()
numba.config.CACHE_DIR = str(CACHE_DIR)  # read when a cached dispatcher is created (kernel.py)


def compiled_before() -> bool:
    """Whether this machine already holds the compiled kernel (else the first call compiles it)."""
    return CACHE_DIR.is_dir() and any(CACHE_DIR.rglob("*.nbi"))
