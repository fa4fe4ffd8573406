"""`sitl-iasmc vehicle` (also `python -m vehicle`): the simulated quadrotor behind a PX4-like MAVLink face."""

from __future__ import annotations

import argparse

from sitl_iasmc.cli import common


def register(sub) -> None:
    p = sub.add_parser(
        "vehicle",
        help="the simulated quadrotor behind a PX4-like MAVLink face",
        description="The vehicle process: plant + sensors + PX4-like autopilot rules over MAVLink 2.",
    )
    common.add_param_args(p)
    p.add_argument(
        "--offboard",
        default=common.VEHICLE_OFFBOARD_URL,
        metavar="URL",
        help=f"where the companion controller listens (default: {common.VEHICLE_OFFBOARD_URL}, as PX4 SITL)",
    )
    p.add_argument(
        "--gcs",
        default=common.VEHICLE_GCS_URL,
        metavar="URL|none",
        help=f"ground station (default: {common.VEHICLE_GCS_URL})",
    )
    mode = p.add_mutually_exclusive_group()
    mode.add_argument(
        "--lockstep", dest="lockstep", action="store_true", default=True, help="advance only on each answer (default)"
    )
    mode.add_argument(
        "--realtime", dest="lockstep", action="store_false", help="physics on the wall clock, latest command held"
    )
    p.add_argument(
        "--output",
        default="motors",
        choices=("motors", "torques"),
        help="how SET_ACTUATOR_CONTROL_TARGET controls are read (default: motors); "
        "SET_ATTITUDE_TARGET (the controller's attitude-target) is always accepted",
    )
    p.add_argument(
        "--duration", type=float, metavar="S", help="seconds to fly (default: the scenario's; 0: until stopped)"
    )
    p.add_argument("--out", metavar="DIR", help="write vehicle_record.npz and a truth-only metrics.json here")
    common.add_signing_arg(p)
    common.add_health_arg(p)
    common.add_verbose_arg(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from sitl_iasmc.cli.outputs import out_dir
    from sitl_iasmc.link.endpoint import EndpointError
    from vehicle.runner import VehicleOptions, VehicleProcess

    common.setup_logging(args.verbose)
    params = common.load(args)
    common.nonneg(args.duration, "--duration")
    opts = VehicleOptions(
        common.url(args.offboard, "--offboard"),
        common.url(args.gcs, "--gcs", optional=True),
        args.lockstep,
        args.output,
        out_dir(args.out) if args.out else None,
        args.duration,
        signing_key=common.signing_key(args.signing_key),
        health_url=common.url(args.health, "--health", optional=True),
    )
    try:
        return VehicleProcess(params, opts).run()
    except EndpointError as exc:
        raise common.LinkSetupError(str(exc)) from None
