"""`sitl-iasmc bench NAME|all`: benchmark numbers (sitl_iasmc/bench/, one module per benchmark)."""

from __future__ import annotations

import argparse
import json
import os
import sys

from sitl_iasmc.bench import BENCHES, bench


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
    load = os.getloadavg()[0]
    if load > 0.5:
        print(
            f"bench: warning: the machine is busy (1-minute load {load:.1f}); these numbers mean little",
            file=sys.stderr,
        )
    names = BENCHES if args.what == "all" else (args.what,)
    result = {name: bench(name).run(args) for name in names}
    if args.json:
        print(json.dumps(result if args.what == "all" else result[args.what], indent=2))
    else:
        print("\n".join(bench(name).describe(result[name]) for name in names))
    return 0
