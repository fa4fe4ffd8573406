"""`sitl-iasmc gcs` (also `python -m groundstation`): the ground station (tlog, dashboard, report)."""

from __future__ import annotations

import argparse
import sys

from sitl_iasmc.cli import common


def register(sub) -> None:
    p = sub.add_parser(
        "gcs",
        help="the ground station: records a .tlog, shows a live dashboard",
        description="Ground station: listens, heartbeats as a GCS, records a .tlog, shows the flight.",
    )
    p.add_argument(
        "--listen",
        default=common.GCS_LISTEN_URL,
        metavar="URL",
        help=f"pymavlink URL (default: {common.GCS_LISTEN_URL}, QGC's port)",
    )
    p.add_argument(
        "--clients",
        default="auto",
        metavar="URL|none",
        help="where local clients (sitl-iasmc param, another tool) connect to be relayed to what it listens to; "
        "auto: on loopback at the listen port + 1, e.g. udpin:127.0.0.1:14551 (default: auto)",
    )
    p.add_argument("--tlog", metavar="FILE", help="record everything received to this .tlog")
    p.add_argument("--headless", action="store_true", help="log lines instead of the dashboard (CI, Docker)")
    p.add_argument(
        "--duration", type=float, default=0.0, metavar="S", help="stop after S seconds (default: until Ctrl-C)"
    )
    common.add_signing_arg(p)
    p.add_argument(
        "--report",
        metavar="DIR",
        help="at the end, write the report of the recorded flight here "
        "(metrics.json, figures; the tlog goes to DIR/flight.tlog unless --tlog is given)",
    )
    common.add_health_arg(p)
    common.add_verbose_arg(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from groundstation.station import GroundStation, StationOptions
    from sitl_iasmc.cli.outputs import out_dir, out_file
    from sitl_iasmc.link.endpoint import EndpointError

    common.setup_logging(args.verbose)
    common.nonneg(args.duration, "--duration")
    report_dir = out_dir(args.report, "--report") if args.report else None
    tlog = out_file(args.tlog, "--tlog") if args.tlog else (report_dir / "flight.tlog" if report_dir else None)
    opts = StationOptions(
        common.url(args.listen, "--listen"),
        tlog,
        args.headless,
        args.duration,
        common.signing_key(args.signing_key),
        common.url(args.health, "--health", optional=True),
        clients_url=args.clients if args.clients == "auto" else common.url(args.clients, "--clients", optional=True),
    )
    try:
        status = GroundStation(opts).run()
    except EndpointError as exc:
        raise common.LinkSetupError(str(exc)) from None
    if report_dir is None:
        return status
    from groundstation.report import ReportError, report

    try:
        doc = report(tlog, report_dir, True)
    except ReportError as exc:
        print(f"sitl-iasmc gcs: no report: {exc}", file=sys.stderr)
        return 1
    print(f"report: {report_dir / 'metrics.json'} ({len(doc['runs'])} run)")
    return status
