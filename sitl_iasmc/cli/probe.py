"""`sitl-iasmc probe`: a health check, asking a process's --health port for its heartbeat."""

from __future__ import annotations

import argparse
import sys

from sitl_iasmc.cli import common
from sitl_iasmc.params import ParamError


def register(sub) -> None:
    from sitl_iasmc.link.ports import DEFAULT_PROBE_URL, probe_default

    p = sub.add_parser(
        "probe",
        help="health check: ask a process's --health port for its heartbeat",
        description="Send a HEARTBEAT to a process's health port and wait for its own. Exit 0: it "
        "answered and is not in a CRITICAL/EMERGENCY state (the vehicle's failsafe); 1: not.",
    )
    p.add_argument(
        "--connect",
        default=probe_default(),
        metavar="URL",
        help=f"udpout: to the health port (default: from $SITL_IASMC_HEALTH, else {DEFAULT_PROBE_URL})",
    )
    p.add_argument("--timeout", type=float, default=3.0, metavar="S", help="seconds to wait (default: 3)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from sitl_iasmc.link.endpoint import EndpointError
    from sitl_iasmc.link.health import probe

    if not args.timeout > 0:
        raise ParamError(f"--timeout must be > 0 (got {args.timeout})")
    if args.connect.startswith("udpin:"):
        raise common.LinkSetupError(
            f"--connect {args.connect}: the probe sends, so it takes udpout:HOST:PORT "
            "(the process listens on the udpin: URL given to its --health)"
        )
    try:
        healthy, line = probe(common.url(args.connect, "--connect"), args.timeout)
    except EndpointError as exc:
        raise common.LinkSetupError(str(exc)) from None
    print(line, file=sys.stdout if healthy else sys.stderr)
    return 0 if healthy else 1
