"""`sitl-iasmc faults`: a UDP relay that damages datagrams on purpose (seeded), between two endpoints."""

from __future__ import annotations

import argparse

from sitl_iasmc.cli import common
from sitl_iasmc.params import ParamError


def register(sub) -> None:
    p = sub.add_parser(
        "faults",
        help="a UDP relay with seeded loss, delay, jitter, duplication, reordering, corruption",
        description="A real UDP relay between two MAVLink endpoints (e.g. vehicle -> relay -> controller) "
        "that damages datagrams on purpose, each direction on its own seeded random stream. "
        "The flags apply both ways; --spec can set one direction with fwd.KEY (listen -> "
        "forward side) or back.KEY.",
        formatter_class=_DefaultsWhereThereAreSome,
    )
    p.add_argument(
        "--listen",
        required=True,
        metavar="URL",
        help="udpin:HOST:PORT the first side sends to (e.g. the vehicle's --offboard)",
    )
    p.add_argument(
        "--forward",
        required=True,
        metavar="URL",
        help="udpout:HOST:PORT of the other side (e.g. the controller's --connect)",
    )
    p.add_argument("--loss", type=float, default=0.0, metavar="P", help="probability a datagram is lost")
    p.add_argument("--delay-ms", type=float, default=0.0, metavar="D", help="one-way delay")
    p.add_argument("--jitter-ms", type=float, default=0.0, metavar="J", help="plus uniform -J..+J ms (may reorder)")
    p.add_argument("--dup", type=float, default=0.0, metavar="P", help="probability a datagram is sent twice")
    p.add_argument(
        "--reorder", type=float, default=0.0, metavar="P", help="probability a datagram is sent after the next one"
    )
    p.add_argument(
        "--corrupt", type=float, default=0.0, metavar="P", help="probability one byte of a datagram is changed"
    )
    p.add_argument("--seed", type=int, default=0, metavar="N", help="random seed")
    p.add_argument(
        "--spec", metavar="SPEC", default="", help="KEY=VALUE,... over the flags, e.g. fwd.loss=0.3,back.delay_ms=5"
    )
    p.add_argument("--stats", metavar="FILE", help="write what the relay did (JSON) here when it stops")
    p.add_argument("--duration", type=float, default=0.0, metavar="S", help="stop after S seconds (0: until stopped)")
    p.set_defaults(func=run)


class _DefaultsWhereThereAreSome(argparse.HelpFormatter):
    """(default: X) after a flag's help, but not for a flag without one (required, or nothing)."""

    def _get_help_string(self, action):
        text = action.help or ""
        if action.required or action.default in (None, "", argparse.SUPPRESS) or "%(default)" in text:
            return text
        return f"{text} (default: %(default)s)"


def fault_plan(spec: str, flags: dict | None = None):
    """The FaultPlan from flags (both directions) with a spec string over them; ParamError if bad."""
    from sitl_iasmc.link.faults import FaultSpecError, parse_plan

    base = ",".join(f"{k}={v}" for k, v in (flags or {}).items())
    try:
        return parse_plan(spec, parse_plan(base))
    except FaultSpecError as exc:
        raise ParamError(str(exc)) from None


def run(args: argparse.Namespace) -> int:
    from sitl_iasmc.cli.outputs import out_file
    from sitl_iasmc.link.relay import Relay, RelayError

    common.setup_logging(False)
    flags = {
        "loss": args.loss,
        "delay_ms": args.delay_ms,
        "jitter_ms": args.jitter_ms,
        "dup": args.dup,
        "reorder": args.reorder,
        "corrupt": args.corrupt,
        "seed": args.seed,
    }
    plan = fault_plan(args.spec, flags)
    common.nonneg(args.duration, "--duration")
    try:
        relay = Relay(args.listen, args.forward, plan, out_file(args.stats, "--stats") if args.stats else None)
    except RelayError as exc:
        raise common.LinkSetupError(str(exc)) from None
    return relay.run(args.duration)
