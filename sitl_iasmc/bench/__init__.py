"""Benchmarks (`sitl-iasmc bench NAME`): they print numbers; no test asserts them.

Each is a module here with
- HELP: one line for `sitl-iasmc bench --help`;
- add_arguments(parser): its flags, if any, on the bench parser;
- run(args) -> dict: measure, from the parsed flags;
- describe(result) -> str: the lines printed without --json.
Adding one is a module and its name in BENCHES (the order `bench all` runs them in).
"""

from __future__ import annotations

import importlib
import os
from types import ModuleType
from typing import Any

BENCHES = ("sim", "fleet", "sweep", "link")
# Busy: the 1-minute load above this share of the cores (other work then takes time from the numbers).
BUSY_SHARE = 0.5


def bench(name: str) -> ModuleType:
    return importlib.import_module(f"{__name__}.{name}")


def cores() -> int:
    """The cores this process may run on (a container's or a taskset's, not the host's)."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def load() -> dict[str, Any]:
    """{"load_1min", "cores"}: what the machine was doing as a bench started (load_1min None where the
    system has no load average)."""
    try:
        load_1min: float | None = round(os.getloadavg()[0], 2)
    except (AttributeError, OSError):
        load_1min = None
    return {"load_1min": load_1min, "cores": cores()}


def load_text(machine: dict[str, Any]) -> str:
    """`load 1.3 on 2 cores`."""
    n = machine["cores"]
    load_1min = "unknown" if machine["load_1min"] is None else f"{machine['load_1min']:.1f}"
    return f"load {load_1min} on {n} core{'s' * (n != 1)}"


def busy(machine: dict[str, Any]) -> str:
    """The warning for a machine whose 1-minute load is above BUSY_SHARE of its cores; "" otherwise."""
    if machine["load_1min"] is None or machine["load_1min"] <= BUSY_SHARE * machine["cores"]:
        return ""
    return f"machine busy: {load_text(machine)}; numbers may be slow"
