"""`sitl-iasmc report`: metrics.json and figures from a .tlog alone (ours or MAVProxy's)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from sitl_iasmc.cli import common


def register(sub) -> None:
    p = sub.add_parser(
        "report",
        help="metrics and figures from a .tlog alone (ours or MAVProxy's)",
        description="Rebuild the flight record, metrics.json and the figures from a .tlog.",
    )
    p.add_argument("tlog", metavar="TLOG")
    p.add_argument("--out", required=True, metavar="DIR")
    p.add_argument(
        "--flight",
        type=int,
        metavar="N",
        help="which flight of a tlog holding several (1 = the first; default: the last)",
    )
    p.add_argument("--no-figures", action="store_true")
    p.set_defaults(func=run, stop_on_sigterm=True)


def run(args: argparse.Namespace) -> int:
    from groundstation.report import ReportError, report
    from sitl_iasmc.cli.outputs import out_dir
    from sitl_iasmc.tables import results_table

    try:
        doc = report(args.tlog, out_dir(args.out), not args.no_figures, args.flight)
    except ReportError as exc:
        print(f"sitl-iasmc report: error: {exc}", file=sys.stderr)
        return common.EXIT_USAGE
    run = doc["runs"][0]
    common.console().print(results_table(doc["runs"], run["scenario"]))
    print(f"metrics: {Path(args.out) / 'metrics.json'} ({len(list(Path(args.out).glob('*.png')))} figures)")
    return 0
