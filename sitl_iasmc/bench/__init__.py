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
from types import ModuleType

BENCHES = ("sim", "fleet", "sweep", "link")


def bench(name: str) -> ModuleType:
    return importlib.import_module(f"{__name__}.{name}")
