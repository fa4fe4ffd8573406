"""Where the fleet engine's compiled kernel is cached, without importing numba.

Compiled code is cached on disk, keyed by a hash of every source file the kernel compiles (numba itself
does not notice a change in a function called from another file), under $SITL_IASMC_CACHE_DIR, else
$NUMBA_CACHE_DIR, else $XDG_CACHE_HOME/sitl-iasmc (~/.cache/sitl-iasmc): never next to the installed
sources, so a read-only install caches too.
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
import sys
from pathlib import Path

# Every module that defines laws (importing them fills laws.REGISTRY; fleet/jit.py does).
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
FROZEN = ("sitl_iasmc.layout", "sitl_iasmc.samples", "sitl_iasmc.laws")  # constants compiled into the kernel


def _file(module: str) -> Path:
    spec = importlib.util.find_spec(module)
    assert spec is not None and spec.origin, module
    return Path(spec.origin)


def source_hash() -> str:
    here = Path(__file__).parent
    files = sorted({_file(m) for m in (*LAW_MODULES, *FROZEN)} | set(here.glob("*.py")))
    h = hashlib.sha256(f"{sys.version}".encode())
    try:
        import importlib.metadata as md

        h.update(md.version("numba").encode())
    except Exception:  # noqa: BLE001 - no metadata: the hash of the sources alone
        pass
    for f in files:
        h.update(f.read_bytes())
    return h.hexdigest()[:16]


def cache_dir() -> Path:
    base = os.environ.get("SITL_IASMC_CACHE_DIR") or os.environ.get("NUMBA_CACHE_DIR")
    root = Path(base) if base else Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "sitl-iasmc"
    return root / f"fleet-{source_hash()}"


def compiled_before() -> bool:
    """Whether this machine already holds the compiled kernel (else the first fleet run compiles it)."""
    d = cache_dir()
    return d.is_dir() and any(d.rglob("*.nbi"))
