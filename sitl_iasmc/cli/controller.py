"""`sitl-iasmc controller`: the companion computer (EKF + PD + a rate loop of CONTROLLERS) over MAVLink."""

from __future__ import annotations

import argparse

from sitl_iasmc.cli import common
from sitl_iasmc.control import registry


def register(sub) -> None:
    p = sub.add_parser(
        "controller",
        help="the companion controller: EKF + PD + IASMC over MAVLink",
        description="The companion-computer process. Point --connect at our vehicle or at PX4 SITL.",
    )
    common.add_param_args(p)
    p.add_argument(
        "--connect",
        default=common.CONTROLLER_CONNECT_URL,
        metavar="URL",
        help=f"pymavlink URL (default: {common.CONTROLLER_CONNECT_URL})",
    )
    p.add_argument(
        "--gcs",
        default=common.VEHICLE_GCS_URL,
        metavar="URL|none",
        help=f"ground station (default: {common.VEHICLE_GCS_URL})",
    )
    p.add_argument(
        "--controller",
        default="iasmc",
        type=registry.argument,
        metavar="NAME",
        help=f"inner rate loop: a controller's name ({', '.join(registry.names())}) or module.path:Name "
        "for one on PYTHONPATH (default: iasmc)",
    )
    p.add_argument(
        "--output",
        default="motors",
        choices=("motors", "torques", "attitude-target"),
        help="motors | torques: SET_ACTUATOR_CONTROL_TARGET (this vehicle; torques for PX4 <= 1.13); "
        "attitude-target: SET_ATTITUDE_TARGET body rates + thrust, for PX4 >= 1.14 and ArduPilot",
    )
    p.add_argument("--out", metavar="DIR", help="write controller_record.npz here")
    p.add_argument(
        "--no-summary",
        dest="summary",
        action="store_false",
        help="do not ask the vehicle for its state each step nor print the results table at the end "
        "(`run` merges the two records itself)",
    )
    common.add_signing_arg(p)
    common.add_health_arg(p)
    common.add_verbose_arg(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from sitl_iasmc.cli.outputs import out_dir
    from sitl_iasmc.controller import ControllerOptions, ControllerProcess
    from sitl_iasmc.link.endpoint import EndpointError

    common.setup_logging(args.verbose)
    params = common.load(args)
    opts = ControllerOptions(
        common.url(args.connect, "--connect"),
        common.url(args.gcs, "--gcs", optional=True),
        args.controller,
        args.output,
        out_dir(args.out) if args.out else None,
        signing_key=common.signing_key(args.signing_key),
        health_url=common.url(args.health, "--health", optional=True),
        summary=args.summary,
    )
    try:
        return ControllerProcess(params, opts).run()
    except EndpointError as exc:
        raise common.LinkSetupError(str(exc)) from None
