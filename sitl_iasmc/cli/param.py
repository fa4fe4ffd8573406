"""`sitl-iasmc param`: the MAVLink parameter client (list, get, set on a running controller or vehicle)."""

from __future__ import annotations

import argparse
import sys

from sitl_iasmc.cli import common
from sitl_iasmc.params import ParamError


def register(sub) -> None:
    p = sub.add_parser(
        "param",
        help="list, get or set parameters of the controller and the vehicle",
        description="MAVLink parameter client. Controller gains live on component 191, autopilot settings on 1. "
        "(The parameter files' keys and ranges: sitl-iasmc params.)",
    )
    p.add_argument(
        "--connect",
        default=common.GCS_LISTEN_URL,
        metavar="URL",
        help=f"pymavlink URL (default: {common.GCS_LISTEN_URL}; when a ground station holds that port, "
        "through the ground station's client port, the listen port + 1)",
    )
    p.add_argument("--target", metavar="SYS:COMP", help="talk to this component only (e.g. 1:191)")
    p.add_argument("--signing-key", metavar="FILE")
    p.add_argument("action", choices=("list", "get", "set"))
    p.add_argument("name", nargs="?")
    p.add_argument("value", nargs="?", type=float)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from sitl_iasmc.link.endpoint import EndpointError
    from sitl_iasmc.param_client import ParamClient, ParamClientError

    target = None
    if args.target:
        try:
            sysid, compid = (int(x) for x in args.target.split(":"))
            target = (sysid, compid)
        except ValueError:
            raise ParamError(f"--target {args.target!r}: expected SYS:COMP, e.g. 1:191") from None
    if args.action in ("get", "set") and not args.name:
        raise ParamError(f"param {args.action}: name the parameter")
    if args.action == "set" and args.value is None:
        raise ParamError("param set: give NAME VALUE")
    connect = common.url(args.connect, "--connect")
    try:
        client = ParamClient(connect, target, common.signing_key(args.signing_key))
        if args.action == "list":
            for (sysid, compid), values in client.list().items():
                for name, value in values.items():
                    print(f"{sysid}:{compid}  {name:<16} {value:g}")
        elif args.action == "get":
            (sysid, compid), value = client.get(args.name)
            print(f"{sysid}:{compid}  {args.name:<16} {value:g}")
        else:
            (sysid, compid), value, reason = client.set(args.name, args.value)
            print(f"{sysid}:{compid}  {args.name:<16} {value:g}")
            if reason:
                print(f"sitl-iasmc param: error: {reason}", file=sys.stderr)
                return 1
    except (ParamClientError, EndpointError) as exc:
        print(f"sitl-iasmc param: error: {exc}", file=sys.stderr)
        return 1
    return 0
