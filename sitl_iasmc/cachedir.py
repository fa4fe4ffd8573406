"""The project's cache folder on this machine: $SITL_IASMC_CACHE_DIR, else $NUMBA_CACHE_DIR, else
$XDG_CACHE_HOME/sitl-iasmc (~/.cache/sitl-iasmc). Never next to the installed sources, so a read-only
install caches too. The fleet's compiled kernel and the firmware builds live here."""

from __future__ import annotations

import os
from pathlib import Path


def cache_root() -> Path:
    base = os.environ.get("SITL_IASMC_CACHE_DIR") or os.environ.get("NUMBA_CACHE_DIR")
    return Path(base) if base else Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "sitl-iasmc"
