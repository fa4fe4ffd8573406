"""`sitl-iasmc bench NAME|all`: benchmark numbers (sitl_iasmc/bench/, one module per benchmark)."""

from __future__ import annotations

import argparse
import json
import sys

from sitl_iasmc.bench import BENCHES, bench, busy, load, load_text


def register(sub) -> None:
    p = sub.add_parser(
        "bench",
        help="print benchmark numbers (not a test)",
        description="Benchmarks: wall time, steps/s and real-time factor.",
    )
    p.add_argument("what", choices=(*BENCHES, "all"), help="; ".join(f"{name}: {bench(name).HELP}" for name in BENCHES))
    for name in BENCHES:
        if hasattr(bench(name), "add_arguments"):
            bench(name).add_arguments(p)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=run, stop_on_sigterm=True)


def run(args: argparse.Namespace) -> int:
    machine = load()  # before the benches add their own
    warning = busy(machine)
    if warning:
        print(f"sitl-iasmc: warning: {warning}", file=sys.stderr, flush=True)
    names = BENCHES if args.what == "all" else (args.what,)
    result = {name: {**bench(name).run(args), **machine} for name in names}  # each result with the load
    if args.json:
        print(json.dumps(result if args.what == "all" else result[args.what], indent=2))
    else:
        print(f"machine: {load_text(machine)} (1-minute average) at the start")
        print("\n".join(bench(name).describe(result[name]) for name in names))
    return 0
